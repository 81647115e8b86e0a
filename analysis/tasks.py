"""The analysis of a detection or discrimination study (``[task] kind = "2ifc"`` or ``"yesno"``).

What ``vrc analyze`` computes instead of the rating task's ANOVA when the study asks what the
observers saw (issue 23, item 6; docs/results.md):

- ``sdt`` (yesno): hits, false alarms, d′ and c per participant and condition, log-linear
  corrected (:mod:`analysis.sdt`): signal trials are those whose clip was not the reference
  (distance > 0, every reduced level pooled), an answer "reduced" (response 1) is a "yes";
  ``sdt_group``: the means over participants with t-based 95 % CIs.
- ``psychometric`` (2ifc, and yesno with two or more reduced levels): psignifit 4 fits of
  P(correct) (2ifc) or P("reduced") (yesno) against the distance |reference - level|
  (:mod:`analysis.psychometric`); ``psychometric_group``: the mean threshold per condition.
- ``staircase``: per staircase (``stair_id``) the reversals of its sequence of distances and
  the mean of the last ``estimate_reversals`` of them; ``quest_plus``: per condition the
  posterior estimate the session wrote on its last row (``estimate``).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from analysis.errors import AnalysisError
from analysis.psychometric import fit_psychometric
from analysis.sdt import mean_ci, sdt_group, sdt_results, sdt_table

#: Reversals averaged for a staircase's estimate where the study does not say (docs/study.md).
ESTIMATE_REVERSALS = 6


def reversals(distances) -> list[int]:
    """Indices of the trials at which a staircase's sequence of distances reversed.

    A reversal is a trial after which the sequence moves the other way than it last moved
    (steps of 0, at a bound, do not count as a direction); its value is the distance of that
    trial, as PsychoPy's StairHandler records ``reversalIntensities``. The last trial's answer
    cannot show in the rows (no trial follows it)."""
    d = np.asarray(distances, float)
    out, last = [], 0
    for i in range(len(d) - 1):
        step = np.sign(round(d[i + 1] - d[i], 9))
        if step == 0:
            continue
        if last and step != last:
            out.append(i)
        last = step
    return out


def staircase_summary(tt: pd.DataFrame, n_last: int) -> dict:
    """{participant: {stair_id: {n_trials, reversals, n_reversals, n_used, reversal_mean,
    estimate_recorded}}} of the staircase rows of a :func:`analysis.load.task_trials` table."""
    out: dict = {}
    for (p, sid), g in tt[tt["procedure"] == "staircase"].groupby(["participant", "stair_id"],
                                                                   sort=True):
        d = g.sort_values("trial")["distance"].to_numpy(float)
        vals = [float(d[i]) for i in reversals(d)]
        used = vals[-n_last:]
        rec = g.sort_values("trial")["estimate"].iloc[-1]
        out.setdefault(str(p), {})[str(sid)] = {
            "condition": str(g["condition"].iloc[0]), "n_trials": int(len(g)),
            "reversals": vals, "n_reversals": len(vals), "n_used": len(used),
            "reversal_mean": float(np.mean(used)) if used else None,
            "estimate_recorded": None if pd.isna(rec) else float(rec)}
    return out


def quest_plus_summary(tt: pd.DataFrame) -> dict:
    """{participant: {stair_id: {condition, n_trials, estimate}}}: QUEST+'s posterior estimate
    (a distance, at psignifit's threshold) as the session wrote it after the last trial."""
    out: dict = {}
    for (p, sid), g in tt[tt["procedure"] == "quest_plus"].groupby(["participant", "stair_id"],
                                                                    sort=True):
        last = g.sort_values("trial")["estimate"].iloc[-1]
        out.setdefault(str(p), {})[str(sid)] = {
            "condition": str(g["condition"].iloc[0]), "n_trials": int(len(g)),
            "estimate": None if pd.isna(last) else float(last)}
    return out


def psychometric_fits(tt: pd.DataFrame, task: str) -> tuple[dict, dict]:
    """psignifit fits per participant and condition: (fits, {participant: {condition: why
    not}}) — a cell that cannot be fitted (e.g. one level only) is named, not fatal."""
    fits, failed = {}, {}
    for (p, c), g in tt.groupby(["participant", "condition"], sort=True):
        try:
            fits.setdefault(str(p), {})[str(c)] = fit_psychometric(
                g["distance"], g["correct"], experiment=task)
        except AnalysisError as exc:
            failed.setdefault(str(p), {})[str(c)] = str(exc)
    return {p: v for p, v in fits.items() if v}, failed


def psychometric_group(fits: dict) -> dict:
    """{condition: mean_ci of the participants' thresholds}."""
    by: dict = {}
    for cells in fits.values():
        for c, f in cells.items():
            by.setdefault(c, []).append(f["threshold"])
    return {c: mean_ci(v) for c, v in sorted(by.items())}


def _sdt(tt: pd.DataFrame, tables: dict) -> dict:
    """The yes/no keys: signal detection of every participant-condition cell that has both
    reduced and complete clips (an adaptive procedure may never show the reference: such a
    cell is named in ``sdt_failed``)."""
    both = tt.groupby(["participant", "condition"])["signal"].transform(
        lambda s: bool(s.any() and not s.all()))
    failed: dict = {}
    for (p, c), g in tt[~both].groupby(["participant", "condition"], sort=True):
        failed.setdefault(str(p), {})[str(c)] = (
            f"{int(g['signal'].sum())} reduced and {int((~g['signal']).sum())} complete clips "
            f"(the reference); signal detection needs both")
    out = {"sdt_failed": failed,
           "sdt_method": "signal = a reduced clip (distance > 0, all reduced levels pooled), "
                         "yes = the answer 'reduced'; log-linear correction (Hautus 1995): "
                         "(count + 0.5) / (trials + 1) in every cell; group means with "
                         "t-based 95 % CIs"}
    if both.any():
        table = sdt_table(tt[both], signal="signal", response="response")
        tables["sdt"] = table
        out.update(sdt=sdt_results(table), sdt_group=sdt_group(table))
    return out


def task_results(tt: pd.DataFrame, task: dict, procedure: dict | None) -> tuple[dict, dict]:
    """The task's keys of results.json and its tables (``task_trials``, ``sdt``)."""
    kind = task["kind"]
    res: dict = {"task": task, "procedure": procedure}
    tables: dict = {"task_trials": tt}
    if kind == "yesno":
        res.update(_sdt(tt, tables))
    if kind == "2ifc" or tt.loc[tt["signal"], "distance"].round(9).nunique() >= 2:
        fits, failed = psychometric_fits(tt, kind)
        res["psychometric"] = fits
        res["psychometric_failed"] = failed
        res["psychometric_group"] = psychometric_group(fits)
        res["psychometric_method"] = (
            "psignifit 4 (Schuett et al. 2016), Weibull fitted on log distance, default priors, "
            "beta-binomial overdispersion; threshold where the function is halfway between the "
            "guess rate and 1 - lapse (2ifc: guess 0.5 fixed, about 75 % correct; yesno: P("
            "'reduced'), guess = false-alarm rate fitted); 95 % credible intervals; distance 0 "
            "carries no information under the Weibull (n_excluded)")
    n_last = int((procedure or {}).get("estimate_reversals") or ESTIMATE_REVERSALS)
    if (tt["procedure"] == "staircase").any():
        res["staircase"] = staircase_summary(tt, n_last)
    if (tt["procedure"] == "quest_plus").any():
        res["quest_plus"] = quest_plus_summary(tt)
    return res, tables
