"""The analysis of a detection or discrimination study (``[task] kind = "2ifc"`` or ``"yesno"``).

What ``vrc analyze`` computes instead of the rating task's ANOVA when the study asks what the
observers saw (issue 23, item 6; docs/results.md):

- ``sdt`` (yesno): hits, false alarms, d′ and c per participant and condition, log-linear
  corrected (:mod:`analysis.sdt`): signal trials are those whose clip was not the reference
  (distance > 0, every reduced level pooled), an answer "reduced" (response 1) is a "yes";
  ``sdt_group``: the means over participants with t-based 95 % CIs.
- ``psychometric`` (2ifc, and yesno with two or more reduced levels): psignifit 4 fits of
  P(correct) (2ifc) or P("reduced") (yesno, the guess rate fixed to the false-alarm rate)
  against the distance |reference - level| (:mod:`analysis.psychometric`), one per
  participant and condition, priors over the procedure's distances; ``psychometric_group``:
  the mean threshold per condition; simulated participants' fits gain ``true_threshold``
  (their observer, from session.json) and ``psychometric_recovery`` counts the covered ones.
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


def design_distances(task: dict, procedure: dict | None) -> list[float] | None:
    """Every distance |reference - level| the procedure could show (None without levels)."""
    levels = (procedure or {}).get("levels")
    if not levels:
        return None
    ref = float(task.get("reference", 1.0))
    return sorted({round(abs(ref - float(x)), 10) for x in levels})


def false_alarm_rate(g: pd.DataFrame) -> float | None:
    """A yes/no cell's observed false-alarm rate (answers 'reduced' on the reference, distance
    0), the lower asymptote of P('reduced' | distance); None without reference trials."""
    noise = g.loc[~g["signal"], "response"]
    return float(noise.mean()) if len(noise) else None


def psychometric_fits(tt: pd.DataFrame, task: str, procedure: dict | None = None,
                      reference: float = 1.0, true: dict | None = None) -> tuple[dict, dict]:
    """psignifit fits per participant and condition: (fits, {participant: {condition: why
    not}}) — a cell that cannot be fitted (e.g. one level only) is named, not fatal.

    One fit per cell. yesno: the guess rate fixed to the cell's false-alarm rate
    (:func:`false_alarm_rate`; fitted where the cell has no reference trial). The priors'
    range is the procedure's distances (:func:`design_distances`), not only those shown.
    ``true``: {participant: observer parameters} of simulated participants: their fits gain
    ``true_threshold``."""
    design = design_distances({"reference": reference}, procedure)
    fits, failed = {}, {}
    for (p, c), g in tt.groupby(["participant", "condition"], sort=True):
        guess = false_alarm_rate(g) if task == "yesno" else None
        try:
            f = fit_psychometric(g["distance"], g["correct"], experiment=task, guess=guess,
                                 design=design)
        except AnalysisError as exc:
            failed.setdefault(str(p), {})[str(c)] = str(exc)
            continue
        obs = (true or {}).get(str(p))
        if obs is not None:
            f["true_threshold"] = float(obs["threshold"])
        fits.setdefault(str(p), {})[str(c)] = f
    return fits, failed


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


def task_results(tt: pd.DataFrame, task: dict, procedure: dict | None,
                 files: list[dict] | None = None) -> tuple[dict, dict]:
    """The task's keys of results.json and its tables (``task_trials``, ``sdt``); ``files``:
    the trials.csv files read (``{"participant", "path"}``), whose session.json may name a
    simulated participant's observer (:func:`true_observers`)."""
    kind = task["kind"]
    res: dict = {"task": task, "procedure": procedure}
    tables: dict = {"task_trials": tt}
    if kind == "yesno":
        res.update(_sdt(tt, tables))
    if kind == "2ifc" or tt.loc[tt["signal"], "distance"].round(9).nunique() >= 2:
        fits, failed = psychometric_fits(tt, kind, procedure, float(task.get("reference", 1.0)),
                                         true_observers(files or []))
        res["psychometric"] = fits
        res["psychometric_failed"] = failed
        res["psychometric_group"] = psychometric_group(fits)
        res["psychometric_method"] = (
            "psignifit 4 (Schuett et al. 2016), one fit per participant and condition, Weibull "
            "fitted on log distance, default priors over the procedure's distances (stimulus "
            "range and smallest step of its levels), beta-binomial overdispersion; threshold "
            "where the function is halfway between the guess rate and 1 - lapse (2ifc: guess "
            "0.5 fixed, about 75 % correct; yesno: P('reduced'), guess fixed to the cell's "
            "false-alarm rate on the reference trials, fitted where there are none: guess_from)"
            "; 95 % credible intervals; distance 0 carries no information under the Weibull "
            "(n_excluded); true_threshold: a simulated participant's observer (session.json)")
        rec = recovery(fits)
        if rec:
            res["psychometric_recovery"] = rec
    n_last = int((procedure or {}).get("estimate_reversals") or ESTIMATE_REVERSALS)
    if (tt["procedure"] == "staircase").any():
        res["staircase"] = staircase_summary(tt, n_last)
    if (tt["procedure"] == "quest_plus").any():
        res["quest_plus"] = quest_plus_summary(tt)
    return res, tables


# -- simulated participants: the true thresholds beside the recovered ones --------------------
def _observer_of(info: dict) -> dict | None:
    """The observer parameters a session.json records for a simulated participant: `vrc
    simulate`'s ``observer_model``, else the last run's (`vrc session run --simulate`), else
    the last run's ``--observer`` spec; None for a person's session."""
    from analysis.psychometric import parse_observer
    runs = [r for r in info.get("runs") or [] if isinstance(r, dict)]
    if not (info.get("simulated") or any(r.get("simulated") for r in runs)):
        return None
    for cand in [info] + runs[::-1]:
        m = cand.get("observer_model")
        if isinstance(m, dict) and isinstance(m.get("threshold"), (int, float)):
            return {k: float(m[k]) for k in ("threshold", "slope", "lapse", "guess") if k in m}
        spec = cand.get("observer")
        if isinstance(spec, str) and spec.strip():
            try:
                o = parse_observer(spec)
            except AnalysisError:
                continue
            return {"threshold": o.threshold, "slope": o.slope, "lapse": o.lapse}
    return None


def true_observers(files: list[dict]) -> dict:
    """{participant: observer parameters} of the simulated participants among ``files``
    (the session.json beside each trials.csv; unreadable or a person's: left out)."""
    import json
    from pathlib import Path
    out = {}
    for f in files:
        try:
            info = json.loads((Path(f["path"]).parent / "session.json").read_text("utf-8"))
        except (OSError, ValueError, KeyError, TypeError):
            continue
        obs = _observer_of(info) if isinstance(info, dict) else None
        if obs is not None:
            out[str(f["participant"])] = obs
    return out


def recovery(fits: dict) -> dict:
    """``psychometric_recovery``: of the fits with a ``true_threshold``, how many 95 %
    intervals cover it ({n, covered})."""
    cells = [f for cc in fits.values() for f in cc.values() if "true_threshold" in f]
    return {"n": len(cells), "covered": sum(f["ci_low"] <= f["true_threshold"] <= f["ci_high"]
                                            for f in cells)} if cells else {}


def recovery_sentence(p: str, c: str, f: dict, fmt=lambda v: f"{v:.2f}") -> str:
    """'sim02, condition corner: true 0.35, recovered 0.34 (95 % CI 0.28-0.41): covered.'"""
    t = f["true_threshold"]
    hit = "covered" if f["ci_low"] <= t <= f["ci_high"] else "NOT covered"
    return (f"{p}, condition {c}: true {fmt(t)}, recovered {fmt(f['threshold'])} (95 % CI "
            f"{fmt(f['ci_low'])}-{fmt(f['ci_high'])}): {hit}.")


def recovery_blocks(res: dict) -> list[tuple]:
    """The report's section on simulated participants: each true threshold beside the
    recovered one (the report's blocks: h2, p, ul, table)."""
    fits = res.get("psychometric") or {}
    rec = res.get("psychometric_recovery")
    if not rec:
        return []
    cells = [(p, c, f) for p, cc in fits.items() for c, f in cc.items() if "true_threshold" in f]
    rows = [[p, c, f"{f['true_threshold']:.2f}", f"{f['threshold']:.2f}",
             f"{f['ci_low']:.2f}-{f['ci_high']:.2f}",
             "yes" if f["ci_low"] <= f["true_threshold"] <= f["ci_high"] else "no"]
            for p, c, f in cells]
    return [("h2", "Simulated observers: true and recovered thresholds"),
            ("p", f"{rec['covered']} of {rec['n']} fitted 95 % intervals cover the threshold "
                  "of the simulated observer (its psychometric function, from session.json)."),
            ("ul", [recovery_sentence(p, c, f) for p, c, f in cells]),
            ("table", ["participant", "condition", "true", "recovered", "95 % CI", "covered"],
             rows)]
