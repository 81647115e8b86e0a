"""Do observers see the teams' objective skill? Correlations and rank agreement.

* ``correlation``: as the paper computed it, every grade paired with its team's skill
  (skill = number of teams + 1 - rank, so the best team has the largest value), Pearson r over
  all grades of all observers. These pairs are not independent (two grades per trial, 48 trials per
  observer), so its p value is optimistic; hence also:
* ``rm_corr``: the repeated-measures correlation (Bakdash & Marusich 2017, pingouin ``rm_corr``),
  the common within-observer association, with dof = N - observers - 1.
* rank agreement per main trial: the share in which the higher-ranked team got the strictly higher
  grade, the share of tied grades (reported separately), and the share in which the forced choice
  named the higher-ranked team. Trials whose two teams share a rank are left out of these shares
  and counted.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis.stats import conditions_of


def grades_long(trials: pd.DataFrame) -> pd.DataFrame:
    """Two rows per trial (team A and team B): participant, trial, sequence_id, condition, role,
    team, rank, skill, grade."""
    base = ["participant", "trial", "sequence_id", "condition"]
    a = trials[base + ["team_a", "rank_a", "skill_a", "grade_a"]].set_axis(
        base + ["team", "rank", "skill", "grade"], axis=1).assign(role="A")
    b = trials[base + ["team_b", "rank_b", "skill_b", "grade_b"]].set_axis(
        base + ["team", "rank", "skill", "grade"], axis=1).assign(role="B")
    return pd.concat([a, b], ignore_index=True)


def correlation(long: pd.DataFrame) -> dict:
    """Pearson r of grade with skill over all grades (the paper's r), with a Fisher-z 95 % CI,
    and Spearman's rho as a rank-based check."""
    x, y = long["skill"].to_numpy(float), long["grade"].to_numpy(float)
    n = len(x)
    if n < 3 or np.std(x) == 0 or np.std(y) == 0:
        return {"r": math.nan, "p": math.nan, "n": int(n), "ci_low": math.nan, "ci_high": math.nan,
                "spearman_rho": math.nan, "spearman_p": math.nan}
    res = sps.pearsonr(x, y)
    ci = res.confidence_interval(0.95)
    rho, p_rho = sps.spearmanr(x, y)
    return {"r": float(res.statistic), "p": float(res.pvalue), "n": int(n),
            "ci_low": float(ci.low), "ci_high": float(ci.high),
            "spearman_rho": float(rho), "spearman_p": float(p_rho)}


def rm_correlation(long: pd.DataFrame) -> dict:
    """Repeated-measures correlation of grade with skill within observers (pingouin rm_corr)."""
    import pingouin as pg

    if long["participant"].nunique() < 3:
        # pingouin's rm_corr (like R's rmcorr) needs at least three observers
        return {"r": math.nan, "p": math.nan, "dof": 0, "ci_low": math.nan, "ci_high": math.nan,
                "note": "not computed: the repeated-measures correlation needs at least 3 participants"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = pg.rm_corr(data=long, x="skill", y="grade", subject="participant")
    r, dof = float(res["r"].iloc[0]), int(res["dof"].iloc[0])
    # pingouin rounds its CI to 2 decimals; recompute it unrounded the same way (Fisher z with
    # n = dof + 2, as pingouin and R's rmcorr do).
    half = 1.959963984540054 / math.sqrt(dof - 1) if dof > 1 else math.inf
    z = math.atanh(max(min(r, 1 - 1e-15), -1 + 1e-15))
    return {"r": r, "p": float(res["pval"].iloc[0]), "dof": dof,
            "ci_low": math.tanh(z - half), "ci_high": math.tanh(z + half)}


def _wilson(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval of a proportion (treats the trials as independent: descriptive)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return mid - half, mid + half


def rank_agreement(trials: pd.DataFrame) -> dict:
    """Shares of main trials in which grades / choice agree with the objective ranks.

    Returns a dict with ``higher_ranked_higher_grade`` (share of the trials with two differently
    ranked teams in which the better team got the strictly higher grade; ties count in the
    denominator), ``ties`` (share with equal grades), ``lower_ranked_higher_grade``,
    ``higher_among_untied`` (the share among trials without a tie), ``choice_agrees_with_rank``,
    ``choice_agrees_with_grades`` (the choice named the team with the higher grade, untied trials),
    the counts, Wilson 95 % CIs and ``per_participant`` shares.
    """
    t = trials
    ranked = t[t["rank_a"] != t["rank_b"]]
    n_same_rank = int(len(t) - len(ranked))
    a_better = ranked["rank_a"] < ranked["rank_b"]
    g_better = np.where(a_better, ranked["grade_a"], ranked["grade_b"])
    g_worse = np.where(a_better, ranked["grade_b"], ranked["grade_a"])
    higher = g_better > g_worse
    tie = g_better == g_worse
    lower = g_better < g_worse
    choice_better = np.where(a_better, ranked["choice"] == "A", ranked["choice"] == "B")
    n = len(ranked)
    untied_all = t[t["grade_a"] != t["grade_b"]]
    choice_graded = np.where(untied_all["grade_a"] > untied_all["grade_b"],
                             untied_all["choice"] == "A", untied_all["choice"] == "B")

    def share(mask) -> float:
        return float(np.mean(mask)) if len(mask) else math.nan

    k_higher, k_tie, k_choice = int(higher.sum()), int(tie.sum()), int(choice_better.sum())
    per = []
    for pid, g in ranked.assign(_h=higher, _t=tie, _c=choice_better).groupby("participant"):
        per.append({"participant": pid, "n": len(g), "higher_ranked_higher_grade": float(g["_h"].mean()),
                    "ties": float(g["_t"].mean()), "choice_agrees_with_rank": float(g["_c"].mean())})
    return {
        "higher_ranked_higher_grade": share(higher),
        "ties": share(tie),
        "lower_ranked_higher_grade": share(lower),
        "higher_among_untied": (k_higher / (n - k_tie)) if n - k_tie else math.nan,
        "choice_agrees_with_rank": share(choice_better),
        "choice_agrees_with_grades": share(choice_graded),
        "n_trials": int(n), "n_same_rank_trials": n_same_rank,
        "n_higher": k_higher, "n_ties": k_tie, "n_lower": int(lower.sum()),
        "n_choice_agrees": k_choice, "n_untied_for_choice_vs_grades": int(len(untied_all)),
        "higher_ci95": list(_wilson(k_higher, n)), "ties_ci95": list(_wilson(k_tie, n)),
        "choice_ci95": list(_wilson(k_choice, n)),
        "per_participant": per,
    }


def team_condition_means(trials: pd.DataFrame) -> pd.DataFrame:
    """Mean grade per team and animation level: first per observer, then mean and SEM over
    observers. Columns team, rank, condition, mean, sem, n_participants."""
    long = grades_long(trials)
    per = (long.groupby(["participant", "team", "rank", "condition"], observed=True)["grade"]
           .mean().reset_index())
    g = per.groupby(["team", "rank", "condition"], observed=True)["grade"]
    out = g.agg(["mean", "std", "size"]).reset_index()
    out["sem"] = out["std"] / np.sqrt(out["size"])
    out = out.rename(columns={"size": "n_participants"}).drop(columns="std")
    out["condition"] = pd.Categorical(out["condition"].astype(str), categories=conditions_of(trials["condition"]))
    return out.sort_values(["rank", "condition"]).reset_index(drop=True)
