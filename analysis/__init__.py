"""Analysis: tidy data, repeated-measures ANOVA, skill correlations, figures and report."""
