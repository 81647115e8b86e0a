"""Were the stimuli shown as intended? Presentation quality per participant, from trials.csv.

Sessions with the frame-locked player (experiment/player.py) record per trial ``frames_late``
(late flips of the first viewing), ``max_flip_interval_ms`` and ``refresh_hz``. A main trial is
**on schedule** when it has no late flip and every frame was shown (``frames_shown`` =
``frames_expected``). :func:`presentation_quality` gives, per participant, the share of main
trials on schedule, the late flips in total and the worst trial, and optionally leaves out the
trials with more than N late flips (``vrc analyze --exclude-late-trials N``; default: keep all
and report). Data from older sessions (MovieStim) lack the columns: they are analysed as before
and the report says that their presentation quality is not known.

Plain pandas: no PsychoPy or OpenGL needed.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

#: The trials.csv columns this module reads (besides frames_shown / frames_expected).
COLUMNS: tuple[str, ...] = ("frames_late", "max_flip_interval_ms", "refresh_hz")


def _num(df: pd.DataFrame, col: str) -> pd.Series:
    if col not in df.columns:
        return pd.Series(np.nan, index=df.index, dtype=float)
    return pd.to_numeric(df[col].astype(str).str.strip().replace("", np.nan), errors="coerce")


def _int(x) -> int | None:
    return None if x is None or pd.isna(x) else int(x)


def presentation_quality(trials: pd.DataFrame,
                         exclude_late: int | None = None) -> tuple[dict, pd.DataFrame]:
    """Presentation quality of the main trials; return (results["presentation"], kept trials).

    Parameters
    ----------
    trials : DataFrame
        Main trials (analysis.load.TrialData.trials): ``participant``, ``trial``,
        ``sequence_id``, ``condition`` and, where recorded, the :data:`COLUMNS`.
    exclude_late : int, optional
        Leave out trials with more than this many late flips (None: keep every trial).
        Trials without the columns are always kept.

    Returns
    -------
    dict
        ``recorded`` (any participant has the columns), ``exclude_late_trials``,
        ``participants`` {id: {``recorded``, ``main_trials``, ``trials_known``,
        ``trials_on_schedule``, ``share_on_schedule``, ``frames_late_total``,
        ``max_flip_interval_ms``, ``refresh_hz``, ``worst_trial``}}, ``excluded_trials`` (list of
        {participant, trial, sequence_id, condition, frames_late}), ``n_excluded``, ``notes``.
    DataFrame
        ``trials`` without the excluded ones (the same frame when nothing is excluded).
    """
    if exclude_late is not None and exclude_late < 0:
        from analysis.errors import AnalysisError
        raise AnalysisError(f"--exclude-late-trials must be 0 or more, got {exclude_late}")
    late = _num(trials, "frames_late")
    flip = _num(trials, "max_flip_interval_ms")
    hz = _num(trials, "refresh_hz")
    shown, expected = _num(trials, "frames_shown"), _num(trials, "frames_expected")
    known = late.notna()
    on_sched = known & (late == 0) & (shown >= expected)
    parts, notes, unknown = {}, [], []
    for pid, idx in trials.groupby("participant", sort=True, observed=True).groups.items():
        k = known.loc[idx]
        n, nk = int(len(idx)), int(k.sum())
        parts[pid] = _participant_quality(trials, k[k].index, n, late, flip, hz, on_sched)
        if nk < n:
            unknown.append(pid if nk == 0 else f"{pid} ({n - nk} of {n} trials)")
    if unknown:
        notes.append("presentation quality not recorded (sessions from before the frame-locked "
                     "player, without frames_late): " + ", ".join(unknown)
                     + "; these trials are analysed as before")
    drop = known & (late > exclude_late) if exclude_late is not None else known & False
    excluded = [{"participant": str(r.participant), "trial": _int(r.trial),
                 "sequence_id": str(r.sequence_id), "condition": str(r.condition),
                 "frames_late": int(late.loc[i])}
                for i, r in trials.loc[drop].iterrows()]
    if exclude_late is not None:
        notes.append(f"trials with more than {exclude_late} late flip(s) left out "
                     f"(--exclude-late-trials): {len(excluded)}")
    res = {"recorded": bool(known.any()), "exclude_late_trials": exclude_late,
           "on_schedule": "no late flip (frames_late = 0) and every frame shown",
           "participants": parts, "excluded_trials": excluded, "n_excluded": len(excluded),
           "notes": notes}
    kept = trials.loc[~drop].copy() if drop.any() else trials
    return res, kept


def _participant_quality(trials: pd.DataFrame, kidx: pd.Index, n: int, late: pd.Series,
                         flip: pd.Series, hz: pd.Series, on_sched: pd.Series) -> dict:
    """One participant's entry: ``kidx`` are its trials with the columns recorded (of ``n``
    main trials); the worst trial is the one with the most late flips, then the longest flip."""
    entry = {"recorded": len(kidx) > 0, "main_trials": n, "trials_known": int(len(kidx)),
             "trials_on_schedule": None, "share_on_schedule": None,
             "frames_late_total": None, "max_flip_interval_ms": None, "refresh_hz": None,
             "worst_trial": None}
    if not len(kidx):
        return entry
    sub = trials.loc[kidx]
    order = pd.DataFrame({"late": late.loc[kidx], "flip": flip.loc[kidx].fillna(0.0)})
    w = order.sort_values(["late", "flip"], ascending=False, kind="stable").index[0]
    rates = sorted({float(v) for v in hz.loc[kidx].dropna()})
    entry.update(
        trials_on_schedule=int(on_sched.loc[kidx].sum()),
        share_on_schedule=float(on_sched.loc[kidx].mean()),
        frames_late_total=int(late.loc[kidx].sum()),
        max_flip_interval_ms=None if flip.loc[kidx].isna().all()
        else float(flip.loc[kidx].max()),
        refresh_hz=rates[0] if len(rates) == 1 else rates or None,
        worst_trial={"trial": _int(sub.at[w, "trial"]),
                     "sequence_id": str(sub.at[w, "sequence_id"]),
                     "condition": str(sub.at[w, "condition"]),
                     "frames_late": int(late.at[w]),
                     "max_flip_interval_ms": None if pd.isna(flip.at[w])
                     else float(flip.at[w])})
    return entry


def presentation_blocks(pres: dict) -> list[tuple]:
    """The report's section (blocks for analysis.render_report)."""
    lines, head, rows = presentation_lines(pres)
    return [("h2", "Presentation quality: were the clips shown as intended?"), ("ul", lines),
            ("table", head, rows)]


def presentation_lines(pres: dict) -> tuple[list[str], list[str], list[list[str]]]:
    """The report section: (paragraph lines, table head, table rows)."""
    lines = []
    if not pres["recorded"]:
        lines.append("Presentation quality was not recorded in these sessions (no frames_late "
                     "column: sessions from before the frame-locked player). The data are "
                     "analysed as before.")
    else:
        lines.append("A main trial is on schedule when every frame of its first viewing was on "
                     "screen for its scheduled flips (no late flip, every frame shown).")
    lines += pres["notes"]
    head = ["participant", "main trials", "on schedule", "late flips", "worst trial",
            "longest flip (ms)", "refresh (Hz)"]
    rows = []
    for pid, e in pres["participants"].items():
        if not e["recorded"]:
            rows.append([pid, str(e["main_trials"]), "not recorded", "", "", "", ""])
            continue
        w = e["worst_trial"]
        worst = (f"{w['trial']} ({w['sequence_id']}/{w['condition']}, {w['frames_late']} late)"
                 if w and w["frames_late"] else "none late")
        hz = e["refresh_hz"]
        rows.append([pid, str(e["main_trials"]),
                     f"{e['trials_on_schedule']} of {e['trials_known']} "
                     f"({100 * e['share_on_schedule']:.0f} %)",
                     str(e["frames_late_total"]), worst,
                     "" if e["max_flip_interval_ms"] is None else f"{e['max_flip_interval_ms']:.1f}",
                     "" if hz is None else (f"{hz:g}" if not isinstance(hz, list)
                                            else ", ".join(f"{v:g}" for v in hz))])
    if pres["excluded_trials"]:
        lines.append("Left out (more than " + str(pres["exclude_late_trials"]) + " late flips): "
                     + "; ".join(f"{x['participant']} trial {x['trial']} ({x['sequence_id']}/"
                                 f"{x['condition']}, {x['frames_late']} late)"
                                 for x in pres["excluded_trials"]) + ".")
    return lines, head, rows


def presentation_summary(pres: dict) -> str:
    """One line for the terminal."""
    rec = {p: e for p, e in pres["participants"].items() if e["recorded"]}
    if not rec:
        return "presentation: not recorded (sessions from before the frame-locked player)"
    known = sum(e["trials_known"] for e in rec.values())
    ok = sum(e["trials_on_schedule"] for e in rec.values())
    late = sum(e["frames_late_total"] for e in rec.values())
    text = (f"presentation: {ok} of {known} main trials on schedule "
            f"({100 * ok / known:.1f} %), {late} late flip(s)")
    if pres["exclude_late_trials"] is not None:
        text += (f"; {pres['n_excluded']} trial(s) with more than {pres['exclude_late_trials']} "
                 f"late flip(s) left out")
    missing = [p for p, e in pres["participants"].items() if not e["recorded"]]
    if missing:
        text += f"; not recorded for {', '.join(missing)}"
    return text
