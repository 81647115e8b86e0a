"""Documented settings of the analysis: design, data format, the paper's values, simulation model.

Everything here is a plain constant so that the report, the simulator and the tests agree on one
definition. Change a value here, not in the modules that use it.
"""
from __future__ import annotations

from formats import trials as _trials
from formats.conditions import PAPER_CONDITIONS, PAPER_FEATURES, PAPER_LABELS
from formats.study import PAPER_SESSION

#: The four animation levels, in the paper's order (1 none, 2 running only, 3 kicking only, 4 both).
CONDITIONS: tuple[str, ...] = PAPER_CONDITIONS

#: Labels for tables and figures.
CONDITION_LABELS: dict[str, str] = PAPER_LABELS

#: The paper's conditions as features (the 2 x 2 running x kicking design): used by the factorial
#: ANOVA when neither session.json["study"] nor the manifest's settings.study gives the features.
CONDITION_FEATURES: dict[str, dict[str, bool]] = {
    n: {"run": run, "kick": kick} for n, (run, kick) in PAPER_FEATURES.items()}

#: Grade scale of the paper: 0 = pitifully poor skill ... 12 = exceedingly adept.
GRADE_MIN: float = float(PAPER_SESSION["grade_min"])
GRADE_MAX: float = float(PAPER_SESSION["grade_max"])

#: Columns every trials.csv must have (more are allowed and kept), the full column list of the
#: session's trials.csv in order (`vrc simulate` writes exactly these), the values of ``phase``
#: (only ``main`` trials enter the analysis) and of ``choice``: defined in formats.trials.
REQUIRED_COLUMNS: tuple[str, ...] = _trials.REQUIRED_COLUMNS
SESSION_TRIAL_COLUMNS: tuple[str, ...] = _trials.TRIAL_COLUMNS
PHASES: tuple[str, ...] = _trials.PHASES
CHOICES: tuple[str, ...] = _trials.CHOICES
#: File name of one participant's trials inside DATA_DIR/<participant>/.
TRIALS_FILE: str = _trials.TRIALS_FILE

#: Significance level for the ANOVA, the post-hoc tests and the confidence intervals.
ALPHA: float = 0.05

#: Relative tolerance of the cross-check of pingouin's F against statsmodels' AnovaRM and against
#: our own sums of squares; larger differences mean a bug and raise StatisticsMismatch.
CROSSCHECK_RTOL: float = 1e-8

#: The paper's published results (Hoffmann et al., section 5.2), shown beside ours in the report.
PAPER: dict[str, object] = {
    "n_participants": 8,
    "higher_ranked_higher_grade": 0.751,
    "correlation_r": 0.51,
    "correlation_p": "< .0001",
    "anova_F": 3.28,
    "anova_ddof1": 3,
    "anova_ddof2": 21,
    "anova_p": 0.041,
    "posthoc": "both > none and both > kick significant; none vs kick and both vs run not",
}

# --- simulated observers (vrc simulate, vrc power) -------------------------------------------
# grade(team) = GRADE_MEAN + observer offset + SKILL_SLOPE * centred skill(team)
#               + condition effect + observer x condition deviation + trial noise,
# rounded to whole grades and clipped to GRADE_MIN..GRADE_MAX. Skill = n_teams + 1 - rank.

#: Mean grade of an average team under an average condition.
SIM_GRADE_MEAN: float = 6.0
#: SD of the observers' personal offsets (some grade everything higher), grade points.
SIM_OBSERVER_SD: float = 1.0
#: Grade points per rank step of objective skill.
SIM_SKILL_SLOPE: float = 1.0
#: SD of each observer's personal deviation per condition (the ANOVA's error term), grade points.
SIM_OBSERVER_CONDITION_SD: float = 0.3
#: SD of the noise of a single grade, grade points.
SIM_TRIAL_SD: float = 1.5
#: Shape of the condition effect, scaled so that both - none = 1: the paper's ordering
#: (none ~ kick < run ~ both, "the running action tended to be most important"), centred.
SIM_CONDITION_PATTERN: dict[str, float] = {"none": -0.5, "run": 0.3, "kick": -0.3, "both": 0.5}
#: Default effect size E of `vrc simulate`: the difference both - none in grade points.
SIM_EFFECT: float = 0.6
#: Number of practice trials written before the main trials.
SIM_PRACTICE_TRIALS: int = 10
#: Seed of the simulation when none is given.
SIM_SEED: int = 20261212

# --- power (vrc power) ---------------------------------------------------------------------
#: Simulated data sets per sample size.
POWER_SIMS: int = 2000
#: Range of sample sizes (number of observers).
POWER_N: tuple[int, int] = (4, 40)
#: Target power for the "N needed" statement.
POWER_TARGET: float = 0.80
#: Sequences per observer in the planned design (12 ordered team pairs).
POWER_SEQUENCES: int = 12

# --- equivalence tests, Bayes factors (vrc analyze) -------------------------------------------
#: TOST bounds where the study file sets no ``[analysis] equivalence_bound``: this share of the
#: grade scale's range (1/12: one grade point on the paper's 0..12 scale). A bound in d_z
#: ("0.5 dz") cannot be met with few observers (with N = 8 not even by a zero difference).
EQUIVALENCE_BOUND_SHARE: float = 1.0 / 12.0
