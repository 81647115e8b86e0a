"""Equivalence tests (two one-sided tests, TOST) of the condition contrasts.

A non-significant F does not show that the conditions do not differ; TOST does, for a chosen
smallest difference of interest: the difference is shown to lie within (-bound, +bound) when
both one-sided tests reject at alpha, i.e. when the (1 - 2 alpha) confidence interval lies inside
the bounds (Schuirmann 1987; Lakens 2017). The bound comes from the study file's
``[analysis] equivalence_bound``: grade points, or "D dz" (D times the SD of the contrast's
paired differences, so each contrast gets its own bound in grade points).

The contrasts: every pair of conditions and, for a factorial design, each main effect (the
participants' marginal means of one factor's levels, each pair of levels). The tests are
pingouin's ``tost`` (paired), cross-checked against statsmodels' ``ttost_paired``.
"""
from __future__ import annotations

import itertools
import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError


def _tost(a: np.ndarray, b: np.ndarray, bound: float, alpha: float) -> dict:
    """Paired TOST of a - b within (-bound, bound), pingouin's, checked against statsmodels'."""
    import pingouin as pg
    from statsmodels.stats.weightstats import ttost_paired

    from analysis.stats import _agree

    diff = a - b
    n = len(diff)
    md, sd = float(diff.mean()), float(diff.std(ddof=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = pg.tost(a, b, bound=bound, paired=True)
        p_sm, (t_lo, p_lo, _), (t_hi, p_hi, _) = ttost_paired(a, b, -bound, bound)
    p = float(res["pval"].iloc[0])
    _agree("TOST p pingouin vs statsmodels", p, float(p_sm), 1e-6)
    half = float(sps.t.ppf(1 - alpha, n - 1)) * sd / math.sqrt(n)
    return {"mean_diff": md, "sd_diff": sd, "bound": bound, "dof": n - 1,
            "t_lower": float(t_lo), "p_lower": float(p_lo), "t_upper": float(t_hi), "p_upper": float(p_hi),
            "p": p, "ci_low": md - half, "ci_high": md + half, "ci_level": 1 - 2 * alpha,
            "equivalent": bool(p < alpha)}


def equivalence_tests(means: pd.DataFrame, bound: float, unit: str, design=None,
                      alpha: float = defaults.ALPHA) -> list[dict]:
    """TOST of every pair of conditions and of each factorial main effect.

    Parameters
    ----------
    means : pandas.DataFrame
        The ANOVA's data (``participant, condition, mean_grade``, complete).
    bound, unit : float, str
        The equivalence bound and its unit, ``"grade points"`` or ``"dz"``.
    design : FactorialDesign, optional
        A crossed design gives the main-effect contrasts too.

    Returns
    -------
    list of dict
        Per contrast: ``kind`` ("pair" or "main effect"), ``effect`` (the factor; "condition"
        for pairs), ``a``, ``b``, ``mean_diff`` (a - b), ``sd_diff``, ``bound`` (grade points),
        ``bound_dz``, ``dof``, ``t_lower``, ``p_lower``, ``t_upper``, ``p_upper``, ``p`` (the
        larger one-sided p), ``ci_low``, ``ci_high`` (the 90 % CI), ``ci_level``, ``equivalent``.
    """
    from analysis.stats import wide

    w = wide(means)
    if w.isna().any().any() or len(w) < 2:
        raise AnalysisError("the equivalence tests need at least 2 participants with complete data")
    pairs = [("pair", "condition", a, b, w[a].to_numpy(float), w[b].to_numpy(float))
             for a, b in itertools.combinations(w.columns, 2)]
    if design is not None and design.crossed:
        for f, levels in design.factors.items():
            marg = {lv: w[[c for c, cell in design.cells.items() if cell[f] == lv]].mean(axis=1).to_numpy(float)
                    for lv in levels}
            # the last level against the first ("on - off"), then the other pairs
            for a, b in sorted(itertools.combinations(levels, 2), key=lambda p: (p[0] != levels[0],)):
                pairs.append(("main effect", f, b, a, marg[b], marg[a]))
    out = []
    for kind, eff, a, b, xa, xb in pairs:
        sd = float((xa - xb).std(ddof=1))
        raw = bound * sd if unit == "dz" else bound
        if not raw > 0:
            out.append({"kind": kind, "effect": eff, "a": a, "b": b, "mean_diff": float((xa - xb).mean()),
                        "sd_diff": sd, "bound": raw, "bound_dz": math.nan, "equivalent": False,
                        "p": math.nan, "note": "no variance of the differences: the test is undefined"})
            continue
        r = _tost(xa, xb, raw, alpha)
        out.append({"kind": kind, "effect": eff, "a": a, "b": b, **r,
                    "bound_dz": raw / sd if sd > 0 else math.nan})
    return out
