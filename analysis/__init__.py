"""Analysis: tidy data, repeated-measures ANOVA, skill correlations, figures and report.

Modules
-------
defaults   documented settings: design, data format, the paper's values, the observer model
load       read trials.csv files and the teams' ranks (teams.csv or a stimulus set's manifest)
checks     which participants are complete enough for the ANOVA
stats      one-way RM ANOVA (pingouin, checked against statsmodels and our own), post-hoc tests
skill      correlations of grades with objective skill, rank agreement
figures    Figure 6 and the other figures (PNG + SVG)
report     the whole analysis: results.json, report.md, report.html, CSV tables
simulate   simulated observers writing sessions in the trials.csv format
power      power of the ANOVA by (vectorised) simulation

Imports neither PsychoPy nor OpenGL, nor anything from ``stimuli`` or ``experiment``.
"""
