"""Signal detection on yes/no trials: hits, false alarms, d' and criterion c (issue 23, item 6).

Every participant-condition cell gets the log-linear correction of Hautus (1995): 0.5 is added
to the number of hits and of false alarms and 1 to the number of signal and of noise trials
before the rates are turned into z scores, in every cell (not only in those with a rate of 0
or 1, so that no cell is treated differently)::

    H = (hits + 0.5) / (signal trials + 1)      F = (false alarms + 0.5) / (noise trials + 1)
    d' = z(H) - z(F)                            c = -(z(H) + z(F)) / 2

``hits`` and ``false_alarms`` in the results are the observed (uncorrected) rates; the counts
and the corrected rates are given beside them. Group means over participants per condition
come with t-based 95 % confidence intervals.

Hautus, M. J. (1995). Corrections for extreme proportions and their biasing effects on
estimated values of d'. *Behavior Research Methods, Instruments, & Computers*, 27, 46-51.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy import stats

from analysis.errors import AnalysisError

#: The per-cell columns of :func:`sdt_table` (and keys of ``results.json["sdt"][p][c]``).
COLUMNS = ("hits", "false_alarms", "d_prime", "c", "n_hits", "n_signal", "n_false_alarms",
           "n_noise", "hit_rate_corrected", "false_alarm_rate_corrected")


def log_linear(n_hits, n_signal, n_false_alarms, n_noise) -> dict:
    """d', c and the corrected rates of one cell (or of arrays of cells) of counts."""
    n_hits, n_signal = np.asarray(n_hits, float), np.asarray(n_signal, float)
    n_fa, n_noise = np.asarray(n_false_alarms, float), np.asarray(n_noise, float)
    h = (n_hits + 0.5) / (n_signal + 1.0)
    f = (n_fa + 0.5) / (n_noise + 1.0)
    zh, zf = stats.norm.ppf(h), stats.norm.ppf(f)
    return {"hit_rate_corrected": h, "false_alarm_rate_corrected": f,
            "d_prime": zh - zf, "c": -(zh + zf) / 2.0}


def _as_bool(col: pd.Series, name: str) -> pd.Series:
    ok = col.isin([True, False, 0, 1, "0", "1", "true", "false", "True", "False"])
    if not ok.all():
        bad = col[~ok].iloc[0]
        raise AnalysisError(f"sdt: column {name!r} has {bad!r} (row {col[~ok].index[0]}); "
                            "expected true/false or 1/0")
    return col.astype(str).str.lower().isin(["1", "true"])


def sdt_table(trials: pd.DataFrame, *, signal: str = "signal", response: str = "response",
              by=("participant", "condition")) -> pd.DataFrame:
    """One row per participant and condition (``by``) of a tidy yes/no trial table.

    ``signal``: the column that is true on signal trials (e.g. reduced detail shown);
    ``response``: true where the observer answered "signal". Returns ``by`` + :data:`COLUMNS`.
    A cell without signal trials or without noise trials is an error (d' is undefined)."""
    missing = [c for c in (*by, signal, response) if c not in trials.columns]
    if missing:
        raise AnalysisError(f"sdt: no column {missing[0]!r}; expected columns "
                            f"{', '.join((*by, signal, response))}")
    t = trials[list(by)].copy()
    s = _as_bool(trials[signal], signal)
    r = _as_bool(trials[response], response)
    t["n_signal"], t["n_noise"] = s.astype(int), (~s).astype(int)
    t["n_hits"], t["n_false_alarms"] = (s & r).astype(int), (~s & r).astype(int)
    g = t.groupby(list(by), sort=True)[["n_hits", "n_signal", "n_false_alarms", "n_noise"]].sum()
    empty = g[(g.n_signal == 0) | (g.n_noise == 0)]
    if len(empty):
        key = dict(zip(by, np.atleast_1d(empty.index[0])))
        raise AnalysisError(f"sdt: {key} has {int(empty.n_signal.iloc[0])} signal and "
                            f"{int(empty.n_noise.iloc[0])} noise trials; expected both")
    g["hits"] = g.n_hits / g.n_signal
    g["false_alarms"] = g.n_false_alarms / g.n_noise
    for k, v in log_linear(g.n_hits, g.n_signal, g.n_false_alarms, g.n_noise).items():
        g[k] = v
    return g.reset_index()[[*by, *COLUMNS]]


def mean_ci(values, level: float = 0.95) -> dict:
    """Mean with a t-based confidence interval (None bounds with fewer than 2 values)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return {"mean": None, "ci_low": None, "ci_high": None, "n": 0}
    m = float(v.mean())
    if v.size < 2:
        return {"mean": m, "ci_low": None, "ci_high": None, "n": int(v.size)}
    half = float(stats.t.ppf(0.5 + level / 2, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return {"mean": m, "ci_low": m - half, "ci_high": m + half, "n": int(v.size)}


def sdt_group(table: pd.DataFrame, condition: str = "condition") -> dict:
    """{condition: {"d_prime": mean_ci, "c": mean_ci, "hits": ..., "false_alarms": ...}}."""
    return {str(cond): {k: mean_ci(g[k]) for k in ("d_prime", "c", "hits", "false_alarms")}
            for cond, g in table.groupby(condition, sort=True)}


def sdt_results(table: pd.DataFrame, participant: str = "participant",
                condition: str = "condition") -> dict:
    """``results.json["sdt"]``: {participant: {condition: {hits, false_alarms, d_prime, c, ...}}}
    (plain floats and ints)."""
    out: dict = {}
    for row in table.to_dict("records"):
        cell = {k: (int(row[k]) if k.startswith("n_") else float(row[k])) for k in COLUMNS}
        out.setdefault(str(row[participant]), {})[str(row[condition])] = cell
    return out
