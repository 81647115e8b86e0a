"""One-way repeated-measures ANOVA over the animation levels, post-hoc tests, condition summaries.

The ANOVA is computed three ways and the results must agree (else :class:`StatisticsMismatch`):
pingouin's ``rm_anova`` (the numbers we report), statsmodels' ``AnovaRM`` (F and df) and our own
sums of squares / sphericity matrices (F, p, Greenhouse-Geisser epsilon, Mauchly's W, eta squared).
The definitions follow R's afex (``aov_ez``), whose outputs are the test fixtures:

* ges (generalised eta squared, Olejnik & Algina 2003; Bakeman 2005) for one within factor:
  SS_effect / (SS_effect + SS_subjects + SS_error).
* pes (partial eta squared): SS_effect / (SS_effect + SS_error).
* Greenhouse-Geisser epsilon from the covariance matrix S of orthonormal contrasts of the levels:
  tr(S)^2 / ((k - 1) tr(S^2)); corrected df = epsilon * df.
* Mauchly's W = det(S) / (tr(S) / (k - 1))^(k - 1) with the usual chi-square approximation.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError


class StatisticsMismatch(RuntimeError):
    """Two implementations of the same statistic disagree: a bug, not a data problem."""


# --- dependent variable ---------------------------------------------------------------------

def participant_means(trials: pd.DataFrame, participants=None, dv: str = "grade_mean") -> pd.DataFrame:
    """Per participant and animation level: the mean over that level's trials of ``dv``.

    Returns a tidy frame ``participant, condition, mean_grade, n_trials`` (conditions in the
    order of :data:`analysis.defaults.CONDITIONS`).
    """
    t = trials if participants is None else trials[trials["participant"].isin(participants)]
    g = (t.groupby(["participant", "condition"], observed=False)[dv]
         .agg(["mean", "size"]).reset_index()
         .rename(columns={"mean": "mean_grade", "size": "n_trials"}))
    g["condition"] = pd.Categorical(g["condition"].astype(str), categories=list(defaults.CONDITIONS))
    return g.sort_values(["participant", "condition"]).reset_index(drop=True)


def wide(means: pd.DataFrame) -> pd.DataFrame:
    """participants x conditions matrix of the dependent variable."""
    w = means.pivot(index="participant", columns="condition", values="mean_grade")
    return w.reindex(columns=list(defaults.CONDITIONS))


# --- our own implementation (also used, vectorised, by analysis.power) ------------------------

def orthonormal_contrasts(k: int) -> np.ndarray:
    """(k-1, k) orthonormal contrasts (Helmert, normalised): rows orthogonal to the 1 vector."""
    c = np.zeros((k - 1, k))
    for i in range(1, k):
        c[i - 1, :i] = 1.0
        c[i - 1, i] = -float(i)
        c[i - 1] /= np.linalg.norm(c[i - 1])
    return c


def anova_arrays(y: np.ndarray) -> dict[str, np.ndarray]:
    """Vectorised one-way RM ANOVA on ``y`` of shape (..., n subjects, k levels).

    Returns F, df1, df2, p, ss_effect, ss_subjects, ss_error, eps_gg, p_gg (arrays over the
    leading axes).
    """
    y = np.asarray(y, dtype=float)
    n, k = y.shape[-2], y.shape[-1]
    grand = y.mean(axis=(-2, -1), keepdims=True)
    subj = y.mean(axis=-1, keepdims=True)
    lev = y.mean(axis=-2, keepdims=True)
    ss_effect = n * ((lev - grand) ** 2).sum(axis=(-2, -1))
    ss_subjects = k * ((subj - grand) ** 2).sum(axis=(-2, -1))
    ss_error = ((y - subj - lev + grand) ** 2).sum(axis=(-2, -1))
    df1, df2 = k - 1, (k - 1) * (n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = (ss_effect / df1) / (ss_error / df2)
    p = sps.f.sf(f, df1, df2)
    c = orthonormal_contrasts(k)
    z = y @ c.T                                  # (..., n, k-1)
    zc = z - z.mean(axis=-2, keepdims=True)
    s = np.swapaxes(zc, -1, -2) @ zc / (n - 1)   # (..., k-1, k-1)
    tr = np.trace(s, axis1=-2, axis2=-1)
    tr2 = np.einsum("...ij,...ji->...", s, s)
    with np.errstate(divide="ignore", invalid="ignore"):
        eps = tr ** 2 / ((k - 1) * tr2)
    eps = np.clip(eps, 1.0 / (k - 1), 1.0)
    p_gg = sps.f.sf(f, eps * df1, eps * df2)
    return {"F": f, "df1": df1, "df2": df2, "p": p, "ss_effect": ss_effect,
            "ss_subjects": ss_subjects, "ss_error": ss_error, "eps_gg": eps, "p_gg": p_gg, "S": s}


def mauchly(y: np.ndarray) -> tuple[float, float, float, int]:
    """Mauchly's test of sphericity on (n, k) data: W, chi-square, p, df (as R's mauchly.test)."""
    n, k = y.shape
    s = anova_arrays(y)["S"]
    p_ = k - 1
    w = float(np.linalg.det(s) / (np.trace(s) / p_) ** p_)
    d = 1.0 - (2 * p_ ** 2 + p_ + 2) / (6.0 * p_ * (n - 1))
    df = p_ * (p_ + 1) // 2 - 1
    chi2 = -(n - 1) * d * math.log(w) if w > 0 else math.inf
    return w, chi2, float(sps.chi2.sf(chi2, df)), df


# --- the reported ANOVA ---------------------------------------------------------------------

def _col(frame: pd.DataFrame, *names: str):
    """First of ``names`` present in a pingouin table (its column names changed between versions)."""
    for n in names:
        if n in frame.columns:
            return frame[n].iloc[0]
    raise KeyError(f"none of {names} in pingouin output columns {list(frame.columns)}")


def _agree(what: str, a: float, b: float, rtol: float = defaults.CROSSCHECK_RTOL) -> None:
    if not (np.isclose(a, b, rtol=rtol, atol=1e-12) or (np.isnan(a) and np.isnan(b))):
        raise StatisticsMismatch(f"{what}: {a!r} vs {b!r} (relative tolerance {rtol})")


def rm_anova(means: pd.DataFrame) -> dict:
    """Repeated-measures ANOVA of ``mean_grade`` by ``condition`` within ``participant``.

    ``means`` must be complete (every participant in every condition; see
    :mod:`analysis.checks`). Returns the keys of results.json's ``anova`` object, plus the sums
    of squares, Mauchly's chi-square and df, and the cross-check results.
    """
    import pingouin as pg
    from statsmodels.stats.anova import AnovaRM

    w = wide(means)
    if w.isna().any().any():
        bad = w.index[w.isna().any(axis=1)].tolist()
        raise AnalysisError(f"participants {', '.join(map(str, bad))} lack a condition; "
                            f"leave them out before the ANOVA")
    n, k = w.shape
    if n < 2:
        raise AnalysisError(f"the ANOVA needs at least 2 participants with complete data; got {n}")
    y = w.to_numpy()
    own = anova_arrays(y)
    if not own["ss_error"] > 0:
        raise AnalysisError("the ANOVA's error variance is zero (every participant's condition "
                            "means differ by the same amounts); F is undefined")
    data = means.assign(condition=means["condition"].astype(str))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        aov = pg.rm_anova(data=data, dv="mean_grade", within="condition", subject="participant",
                          correction=True, detailed=True, effsize="ng2")
        sm = AnovaRM(data, depvar="mean_grade", subject="participant", within=["condition"]).fit()
    row = aov.iloc[[0]]
    F = float(_col(row, "F"))
    ddof1 = float(_col(row, "DF", "ddof1"))
    ddof2 = float(aov.iloc[[1]]["DF"].iloc[0]) if "DF" in aov.columns else float(_col(row, "ddof2"))
    p_unc = float(_col(row, "p_unc", "p-unc"))
    eps = float(_col(row, "eps"))
    p_gg = float(_col(row, "p_GG_corr", "p-GG-corr"))
    ges = float(_col(row, "ng2"))
    W = float(_col(row, "W_spher", "W-spher"))
    p_spher = float(_col(row, "p_spher", "p-spher"))
    ss_eff = float(_col(row, "SS"))
    ss_err = float(aov.iloc[[1]]["SS"].iloc[0])
    sm_t = sm.anova_table
    sm_F = float(sm_t["F Value"].iloc[0])
    sm_df1, sm_df2 = float(sm_t["Num DF"].iloc[0]), float(sm_t["Den DF"].iloc[0])
    mw, mchi2, mp, mdf = mauchly(y)
    ges_own = own["ss_effect"] / (own["ss_effect"] + own["ss_subjects"] + own["ss_error"])
    # The cross-checks: a disagreement is a bug in one of the implementations.
    _agree("F pingouin vs statsmodels AnovaRM", F, sm_F)
    _agree("F pingouin vs own sums of squares", F, float(own["F"]))
    _agree("df1 pingouin vs statsmodels", ddof1, sm_df1)
    _agree("df2 pingouin vs statsmodels", ddof2, sm_df2)
    _agree("p pingouin vs own", p_unc, float(own["p"]), 1e-6)
    _agree("GG epsilon pingouin vs own", eps, float(own["eps_gg"]), 1e-6)
    _agree("GG p pingouin vs own", p_gg, float(own["p_gg"]), 1e-6)
    _agree("ges pingouin vs own", ges, float(ges_own), 1e-6)
    # Mauchly's test needs a non-singular contrast covariance (n - 1 >= k - 1); below that, R's
    # car/afex give neither the test nor the corrections, so we say so instead of a number.
    sph_defined = k > 2 and n - 1 >= k - 1
    if sph_defined:
        _agree("Mauchly W pingouin vs own", W, mw, 1e-6)
    # Huynh-Feldt epsilon as in R's car (summary.Anova.mlm): raw value, capped at 1 for the p value.
    p_ = k - 1
    eps_hf = (n * p_ * eps - 2) / (p_ * (n - 1 - p_ * eps)) if (n - 1 - p_ * eps) != 0 else math.nan
    p_hf = float(sps.f.sf(F, min(eps_hf, 1.0) * ddof1, min(eps_hf, 1.0) * ddof2)) \
        if np.isfinite(eps_hf) and eps_hf > 0 else math.nan
    pes = ss_eff / (ss_eff + ss_err)
    return {
        "F": F, "ddof1": ddof1, "ddof2": ddof2, "p_unc": p_unc,
        "eps_gg": eps, "ddof1_gg": eps * ddof1, "ddof2_gg": eps * ddof2, "p_gg": p_gg,
        "ges": ges, "pes": pes,
        "mauchly_W": W if sph_defined else (1.0 if k == 2 else math.nan),
        "mauchly_chi2": mchi2 if sph_defined else math.nan, "mauchly_df": mdf,
        "mauchly_p": p_spher if sph_defined else (1.0 if k == 2 else math.nan),
        "eps_hf": eps_hf, "p_hf": p_hf,
        "sphericity_note": "" if sph_defined or k == 2 else
        f"Mauchly's test is undefined with {n} participants for {k} levels (needs at least {k}); "
        f"the Greenhouse-Geisser epsilon is computed from a singular covariance matrix",
        "ss_effect": ss_eff, "ss_error": ss_err, "ss_subjects": float(own["ss_subjects"]),
        "ms_effect": ss_eff / ddof1, "ms_error": ss_err / ddof2,
        "n": int(n), "k": int(k),
        "crosscheck": {"statsmodels_F": sm_F, "own_F": float(own["F"]),
                       "max_rel_diff_F": float(max(abs(F - sm_F), abs(F - own["F"])) / abs(F)),
                       "own_eps_gg": float(own["eps_gg"]), "own_ges": float(ges_own)},
    }


def posthoc(means: pd.DataFrame, alpha: float = defaults.ALPHA) -> list[dict]:
    """Paired t-tests of every pair of levels, Holm-corrected (pingouin ``pairwise_tests``).

    Each item: ``a``, ``b``, ``mean_a``, ``mean_b``, ``mean_diff`` (a - b), ``ci_low``,
    ``ci_high`` (95 % CI of the difference), ``t``, ``dof``, ``p_unc``, ``p_holm``, ``d_z`` (mean
    difference / SD of the differences), ``hedges_g`` (pingouin's paired Hedges' g, on the
    average SD of the two levels), ``significant`` (p_holm < alpha).
    """
    import pingouin as pg

    w = wide(means)
    data = means.assign(condition=pd.Categorical(means["condition"].astype(str),
                                                 categories=list(defaults.CONDITIONS)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pt = pg.pairwise_tests(data=data, dv="mean_grade", within="condition", subject="participant",
                               padjust="holm", effsize="hedges")
    out = []
    for r in pt.itertuples(index=False):
        rd = r._asdict()
        a, b = str(rd["A"]), str(rd["B"])
        diff = (w[a] - w[b]).to_numpy()
        n = len(diff)
        md, sd = float(diff.mean()), float(diff.std(ddof=1))
        half = float(sps.t.ppf(1 - alpha / 2, n - 1)) * sd / math.sqrt(n)
        t_own = md / (sd / math.sqrt(n)) if sd > 0 else math.nan
        t = float(rd["T"])
        _agree(f"post-hoc t {a}-{b} pingouin vs own", t, t_own, 1e-6)
        p_unc = float(rd.get("p_unc", rd.get("p-unc")))
        p_holm = float(rd.get("p_corr", rd.get("p-corr")))
        out.append({"a": a, "b": b, "mean_a": float(w[a].mean()), "mean_b": float(w[b].mean()),
                    "mean_diff": md, "ci_low": md - half, "ci_high": md + half,
                    "t": t, "dof": float(rd["dof"]), "p_unc": p_unc, "p_holm": p_holm,
                    "d_z": md / sd if sd > 0 else math.nan, "hedges_g": float(rd["hedges"]),
                    "significant": bool(p_holm < alpha)})
    _check_holm(out)
    return out


def _check_holm(rows: list[dict]) -> None:
    """Recompute Holm's step-down adjustment and compare with pingouin's."""
    p = np.array([r["p_unc"] for r in rows])
    m = len(p)
    order = np.argsort(p)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adj[i] = running
    for r, a in zip(rows, adj):
        _agree(f"Holm p {r['a']}-{r['b']}", r["p_holm"], float(a), 1e-9)


def condition_summary(means: pd.DataFrame, alpha: float = defaults.ALPHA) -> dict[str, dict]:
    """Per level over participants: n, mean, sd, sem, t-based (1 - alpha) CI of the mean."""
    w = wide(means)
    out = {}
    for c in defaults.CONDITIONS:
        v = w[c].dropna().to_numpy()
        n = len(v)
        m = float(v.mean())
        sd = float(v.std(ddof=1)) if n > 1 else math.nan
        sem = sd / math.sqrt(n) if n > 1 else math.nan
        half = float(sps.t.ppf(1 - alpha / 2, n - 1)) * sem if n > 1 else math.nan
        out[c] = {"n": n, "mean": m, "sd": sd, "sem": sem, "ci_low": m - half, "ci_high": m + half}
    return out
