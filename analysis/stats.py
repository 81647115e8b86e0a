"""Repeated-measures ANOVAs of the conditions: the one-way ANOVA over the k conditions (any k >= 2;
the paper's four animation levels), post-hoc tests and condition summaries, and, where the
conditions' features cross two or more factors (the paper's running x kicking), the factorial
ANOVA (:func:`detect_crossing`, :func:`factorial_anova`).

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

The factorial ANOVA tests each effect on its own contrasts (the same formulas with S the covariance
of the effect's contrasts); it is checked against statsmodels and pingouin in the same way.
"""
from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError


class StatisticsMismatch(RuntimeError):
    """Two implementations of the same statistic disagree: a bug, not a data problem."""


# --- dependent variable ---------------------------------------------------------------------

def conditions_of(condition: pd.Series) -> list[str]:
    """The design's conditions, in order, from a ``condition`` column.

    A categorical column (as :func:`analysis.load.load_trials` makes it) gives its categories, so
    a condition nobody saw still counts; otherwise the values present, in the paper's order
    (:data:`analysis.defaults.CONDITIONS`) when every value is one of the paper's conditions,
    else in the order of first appearance.

    Examples
    --------
    >>> conditions_of(pd.Series(["kick", "none", "run", "both"]))
    ['none', 'run', 'kick', 'both']
    >>> conditions_of(pd.Series(["both", "none", "none"]))
    ['none', 'both']
    >>> conditions_of(pd.Series(["fast", "slow", "fast"]))
    ['fast', 'slow']
    """
    if isinstance(condition.dtype, pd.CategoricalDtype):
        return [str(c) for c in condition.cat.categories]
    seen = list(dict.fromkeys(condition.astype(str)))
    if set(seen) <= set(defaults.CONDITIONS):
        return [c for c in defaults.CONDITIONS if c in seen]
    return seen


def participant_means(trials: pd.DataFrame, participants=None, dv: str = "grade_mean",
                      conditions=None) -> pd.DataFrame:
    """Per participant and condition: the mean over that condition's trials of ``dv``.

    Returns a tidy frame ``participant, condition, mean_grade, n_trials``; ``condition`` is
    categorical with the design's conditions (``conditions``, else :func:`conditions_of` of the
    trials) in order.
    """
    conds = list(conditions) if conditions is not None else conditions_of(trials["condition"])
    t = trials if participants is None else trials[trials["participant"].isin(participants)]
    t = t.assign(condition=pd.Categorical(t["condition"].astype(str), categories=conds))
    g = (t.groupby(["participant", "condition"], observed=False)[dv]
         .agg(["mean", "size"]).reset_index()
         .rename(columns={"mean": "mean_grade", "size": "n_trials"}))
    g["condition"] = pd.Categorical(g["condition"].astype(str), categories=conds)
    return g.sort_values(["participant", "condition"]).reset_index(drop=True)


def wide(means: pd.DataFrame) -> pd.DataFrame:
    """participants x conditions matrix of the dependent variable (columns in design order)."""
    w = means.pivot(index="participant", columns="condition", values="mean_grade")
    w.columns = [str(c) for c in w.columns]
    return w.reindex(columns=conditions_of(means["condition"]))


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
    return mauchly_cov(anova_arrays(y)["S"], n)


def mauchly_cov(s: np.ndarray, n: int) -> tuple[float, float, float, int]:
    """Mauchly's test from the (p, p) covariance ``s`` of n subjects' orthonormal contrasts."""
    p_ = s.shape[0]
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
    w = _complete_wide(means)
    n, k = w.shape
    y = w.to_numpy()
    own = anova_arrays(y)
    if not own["ss_error"] > 0:
        raise AnalysisError("the ANOVA's error variance is zero (every participant's condition "
                            "means differ by the same amounts); F is undefined")
    pg_, sm = _rm_anova_libraries(means, k)
    F, ddof1, ddof2, eps = pg_["F"], pg_["ddof1"], pg_["ddof2"], pg_["eps"]
    mw, mchi2, mp, mdf = mauchly(y)
    ges_own = own["ss_effect"] / (own["ss_effect"] + own["ss_subjects"] + own["ss_error"])
    # Mauchly's test needs a non-singular contrast covariance (n - 1 >= k - 1); below that, R's
    # car/afex give neither the test nor the corrections, so we say so instead of a number.
    sph_defined = k > 2 and n - 1 >= k - 1
    _rm_crosscheck(pg_, sm, own, ges_own, mw if sph_defined else None)
    eps_hf, p_hf = _huynh_feldt(F, eps, ddof1, ddof2, n, k)
    ss_eff, ss_err = pg_["ss_effect"], pg_["ss_error"]
    pes = ss_eff / (ss_eff + ss_err)
    return {
        "F": F, "ddof1": ddof1, "ddof2": ddof2, "p_unc": pg_["p_unc"],
        "eps_gg": eps, "ddof1_gg": eps * ddof1, "ddof2_gg": eps * ddof2, "p_gg": pg_["p_gg"],
        "ges": pg_["ges"], "pes": pes,
        "mauchly_W": pg_["W"] if sph_defined else (1.0 if k == 2 else math.nan),
        "mauchly_chi2": mchi2 if sph_defined else math.nan, "mauchly_df": mdf,
        "mauchly_p": pg_["p_spher"] if sph_defined else (1.0 if k == 2 else math.nan),
        "eps_hf": eps_hf, "p_hf": p_hf,
        "sphericity_note": "" if sph_defined or k == 2 else
        f"Mauchly's test is undefined with {n} participants for {k} levels (needs at least {k}); "
        f"the Greenhouse-Geisser epsilon is computed from a singular covariance matrix",
        "ss_effect": ss_eff, "ss_error": ss_err, "ss_subjects": float(own["ss_subjects"]),
        "ms_effect": ss_eff / ddof1, "ms_error": ss_err / ddof2,
        "n": int(n), "k": int(k),
        "crosscheck": {"statsmodels_F": sm["F"], "own_F": float(own["F"]),
                       "max_rel_diff_F": float(max(abs(F - sm["F"]), abs(F - own["F"])) / abs(F)),
                       "own_eps_gg": float(own["eps_gg"]), "own_ges": float(ges_own)},
    }


def _complete_wide(means: pd.DataFrame) -> pd.DataFrame:
    """participant x condition means, refused (one line) unless every participant has every
    condition and there are at least 2 of each."""
    w = wide(means)
    if w.isna().any().any():
        bad = w.index[w.isna().any(axis=1)].tolist()
        raise AnalysisError(f"participants {', '.join(map(str, bad))} lack a condition; "
                            f"leave them out before the ANOVA")
    n, k = w.shape
    if k < 2:
        raise AnalysisError(f"the ANOVA needs at least 2 conditions; got {k} ({', '.join(w.columns)})")
    if n < 2:
        raise AnalysisError(f"the ANOVA needs at least 2 participants with complete data; got {n}")
    return w


def _rm_anova_libraries(means: pd.DataFrame, k: int) -> tuple[dict, dict]:
    """The one-way RM ANOVA by pingouin (the reported numbers) and by statsmodels' AnovaRM (F
    and df, the cross-check)."""
    import pingouin as pg
    from statsmodels.stats.anova import AnovaRM

    data = means.assign(condition=means["condition"].astype(str))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        aov = pg.rm_anova(data=data, dv="mean_grade", within="condition", subject="participant",
                          correction=True, detailed=True, effsize="ng2")
        sm = AnovaRM(data, depvar="mean_grade", subject="participant", within=["condition"]).fit()
    row = aov.iloc[[0]]
    out = {"F": float(_col(row, "F")), "ddof1": float(_col(row, "DF", "ddof1")),
           "ddof2": float(aov.iloc[[1]]["DF"].iloc[0]) if "DF" in aov.columns
           else float(_col(row, "ddof2")),
           "p_unc": float(_col(row, "p_unc", "p-unc")), "eps": float(_col(row, "eps")),
           "ges": float(_col(row, "ng2"))}
    if k > 2:
        out |= {"p_gg": float(_col(row, "p_GG_corr", "p-GG-corr")),
                "W": float(_col(row, "W_spher", "W-spher")),
                "p_spher": float(_col(row, "p_spher", "p-spher"))}
    else:   # two levels: sphericity holds by definition (pingouin then gives no sphericity columns)
        out |= {"p_gg": out["p_unc"], "W": 1.0, "p_spher": 1.0}
    out |= {"ss_effect": float(_col(row, "SS")), "ss_error": float(aov.iloc[[1]]["SS"].iloc[0])}
    sm_t = sm.anova_table
    return out, {"F": float(sm_t["F Value"].iloc[0]), "ddof1": float(sm_t["Num DF"].iloc[0]),
                 "ddof2": float(sm_t["Den DF"].iloc[0])}


def _rm_crosscheck(pg_: dict, sm: dict, own: dict, ges_own: float, mauchly_w: float | None) -> None:
    """pingouin against statsmodels and our own sums of squares (and Mauchly's W where it is
    defined, ``mauchly_w`` not None): a disagreement is a bug in one of the implementations."""
    _agree("F pingouin vs statsmodels AnovaRM", pg_["F"], sm["F"])
    _agree("F pingouin vs own sums of squares", pg_["F"], float(own["F"]))
    _agree("df1 pingouin vs statsmodels", pg_["ddof1"], sm["ddof1"])
    _agree("df2 pingouin vs statsmodels", pg_["ddof2"], sm["ddof2"])
    _agree("p pingouin vs own", pg_["p_unc"], float(own["p"]), 1e-6)
    _agree("GG epsilon pingouin vs own", pg_["eps"], float(own["eps_gg"]), 1e-6)
    _agree("GG p pingouin vs own", pg_["p_gg"], float(own["p_gg"]), 1e-6)
    _agree("ges pingouin vs own", pg_["ges"], float(ges_own), 1e-6)
    if mauchly_w is not None:
        _agree("Mauchly W pingouin vs own", pg_["W"], mauchly_w, 1e-6)


def _huynh_feldt(F: float, eps: float, ddof1: float, ddof2: float, n: int, k: int
                 ) -> tuple[float, float]:
    """Huynh-Feldt epsilon as in R's car (summary.Anova.mlm): raw value, and the p value with
    it capped at 1."""
    p_ = k - 1
    eps_hf = (n * p_ * eps - 2) / (p_ * (n - 1 - p_ * eps)) if (n - 1 - p_ * eps) != 0 else math.nan
    p_hf = float(sps.f.sf(F, min(eps_hf, 1.0) * ddof1, min(eps_hf, 1.0) * ddof2)) \
        if np.isfinite(eps_hf) and eps_hf > 0 else math.nan
    return eps_hf, p_hf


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
                                                 categories=list(w.columns)))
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
        # Zero variance of the differences (possible with very few observers): t is infinite
        # when the means differ, undefined when they do not (pingouin's conventions too).
        t_own = (md / (sd / math.sqrt(n)) if sd > 0
                 else math.copysign(math.inf, md) if md != 0 else math.nan)
        t = float(rd["T"])
        _agree(f"post-hoc t {a}-{b} pingouin vs own", t, t_own, 1e-6)
        p_unc = float(rd.get("p_unc", rd.get("p-unc")))
        p_holm = rd.get("p_corr", rd.get("p-corr"))
        p_holm = p_unc if p_holm is None else float(p_holm)   # one pair (k = 2): nothing to correct
        out.append({"a": a, "b": b, "mean_a": float(w[a].mean()), "mean_b": float(w[b].mean()),
                    "mean_diff": md, "ci_low": md - half, "ci_high": md + half,
                    "t": t, "dof": float(rd["dof"]), "p_unc": p_unc, "p_holm": p_holm,
                    "d_z": md / sd if sd > 0 else math.nan, "hedges_g": float(rd["hedges"]),
                    "significant": bool(p_holm < alpha)})
    _check_holm(out)
    return out


def _check_holm(rows: list[dict]) -> None:
    """Recompute Holm's step-down adjustment and compare with pingouin's."""
    p = np.array([r["p_unc"] for r in rows], dtype=float)
    # pingouin leaves undefined p values (a pair with zero variance of differences, e.g. with two
    # observers) out of the family: m counts the defined ones only.
    order = [i for i in np.argsort(p) if not np.isnan(p[i])]
    m = len(order)
    adj = np.full(len(p), np.nan)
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
    for c in w.columns:
        v = w[c].dropna().to_numpy()
        n = len(v)
        m = float(v.mean())
        sd = float(v.std(ddof=1)) if n > 1 else math.nan
        sem = sd / math.sqrt(n) if n > 1 else math.nan
        half = float(sps.t.ppf(1 - alpha / 2, n - 1)) * sem if n > 1 else math.nan
        out[c] = {"n": n, "mean": m, "sd": sd, "sem": sem, "ci_low": m - half, "ci_high": m + half}
    return out


# --- the factorial design: conditions as combinations of features ------------------------------

#: Features of a study's condition tables, in the order their factors are listed (then any
#: other keys, alphabetically); ``name`` is the condition's name, not a feature.
FEATURE_ORDER: tuple[str, ...] = ("run", "kick", "camera", "fps", "view_span")


def features_from_study(study: dict) -> dict[str, dict]:
    """``{condition name: {feature: value}}`` from a study dict's ``conditions`` list.

    ``study`` is the study as session.json["study"] and the manifest's ``settings.study`` hold it
    (``{"conditions": [{"name": ..., "run": ..., "kick": ..., ...}, ...], ...}``).

    Examples
    --------
    >>> features_from_study({"conditions": [{"name": "a", "run": False, "fps": 7},
    ...                                     {"name": "b", "run": True, "fps": 7}]})
    {'a': {'run': False, 'fps': 7}, 'b': {'run': True, 'fps': 7}}
    """
    conds = study.get("conditions") if isinstance(study, dict) else None
    if not isinstance(conds, list):
        raise AnalysisError("the study has no 'conditions' list (expected [{name, run, kick, ...}, ...])")
    out = {}
    for i, c in enumerate(conds):
        if not isinstance(c, dict) or not isinstance(c.get("name"), str):
            raise AnalysisError(f"the study's conditions[{i}] has no name")
        out[c["name"]] = {k: v for k, v in c.items() if k != "name"}
    return out


def condition_features(conditions, study: dict | None = None,
                       study_source: str = "") -> tuple[dict[str, dict], str]:
    """The features of ``conditions`` and where they came from.

    From ``study`` when it is given (session.json["study"] or the manifest's settings.study),
    else the paper's mapping :data:`analysis.defaults.CONDITION_FEATURES` when every condition
    is one of the paper's, else none (``{}``; the factorial analysis then says why it is absent).

    Examples
    --------
    >>> f, src = condition_features(["none", "run", "kick", "both"])
    >>> f["both"], src
    ({'run': True, 'kick': True}, "the paper's default mapping (analysis/defaults.py)")
    """
    conditions = list(conditions)
    if study is not None:
        feats = features_from_study(study)
        missing = [c for c in conditions if c not in feats]
        if missing:
            raise AnalysisError(f"{study_source or 'the study'}: condition(s) {', '.join(missing)} "
                                f"of the data are not in the study's conditions "
                                f"({', '.join(feats) or 'none'})")
        return {c: feats[c] for c in conditions}, study_source or "the study"
    if set(conditions) <= set(defaults.CONDITION_FEATURES):
        return ({c: dict(defaults.CONDITION_FEATURES[c]) for c in conditions},
                "the paper's default mapping (analysis/defaults.py)")
    return {}, "no study and not the paper's condition names"


def _level_label(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "on" if v else "off"
    if v is None:
        return "default"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _level_key(v):
    """Sort key of a feature's values: off before on, numbers ascending; strings keep first-seen order."""
    if isinstance(v, (bool, np.bool_)):
        return (0, int(v))
    if isinstance(v, (int, float, np.integer, np.floating)):
        return (1, float(v))
    return (2, 0.0)


@dataclass
class FactorialDesign:
    """The conditions as a crossing of factors, or why they are not one.

    Attributes
    ----------
    crossed : bool
        True when the conditions are a full crossing of two or more factors (every
        combination of levels exactly once).
    reason : str
        Why not (empty when crossed).
    factors : dict
        factor -> its levels (labels, in order). A factor named ``a+b`` stands for features that
        always change together in this study (aliased: their effects cannot be told apart).
    cells : dict
        condition -> {factor: level}.
    aliases : dict
        factor -> the features it stands for.
    constant : dict
        features with the same value in every condition.
    features_from : str
        Where the conditions' features came from.
    """

    crossed: bool
    reason: str = ""
    factors: dict[str, list[str]] = field(default_factory=dict)
    cells: dict[str, dict[str, str]] = field(default_factory=dict)
    aliases: dict[str, list[str]] = field(default_factory=dict)
    constant: dict[str, object] = field(default_factory=dict)
    features_from: str = ""

    @property
    def effects(self) -> list[str]:
        """Main effects, then two-way interactions, ... (names joined by ':'), factors in order."""
        names = list(self.factors)
        return [":".join(c) for r in range(1, len(names) + 1) for c in itertools.combinations(names, r)]

    def to_dict(self) -> dict:
        """The results.json ``factorial_design`` object."""
        return {"crossed": self.crossed, "reason": self.reason, "features_from": self.features_from,
                "factors": self.factors, "aliases": self.aliases, "cells": self.cells,
                "constant": self.constant, "effects": self.effects if self.crossed else []}


def detect_crossing(features: dict[str, dict], features_from: str = "") -> FactorialDesign:
    """Do the conditions' features form a full crossing of two or more factors?

    The factors are the features whose value differs between conditions; features that always
    change together (the same partition of the conditions, e.g. ``run`` and ``kick`` in a
    "none vs both" study) are one factor named ``run+kick``. The conditions are a full crossing
    when there are at least two factors and every combination of their levels is exactly one
    condition (so k = product of the numbers of levels).

    Parameters
    ----------
    features : dict
        condition -> {feature: value}, in the design's condition order (see
        :func:`condition_features`). A feature a condition lacks counts as the value None.
    features_from : str
        Where the features came from (kept in the result for the report).

    Returns
    -------
    FactorialDesign

    Examples
    --------
    >>> d = detect_crossing(defaults.CONDITION_FEATURES)
    >>> d.crossed, d.factors, d.effects
    (True, {'run': ['off', 'on'], 'kick': ['off', 'on']}, ['run', 'kick', 'run:kick'])
    >>> d.cells["kick"]
    {'run': 'off', 'kick': 'on'}
    >>> d = detect_crossing({c: defaults.CONDITION_FEATURES[c] for c in ("none", "run", "both")})
    >>> d.crossed, d.reason
    (False, '3 conditions cannot cross two or more factors (that needs at least 4)')
    >>> detect_crossing({"top_none": {"camera": "top", "run": False, "kick": False},
    ...                  "top_both": {"camera": "top", "run": True, "kick": True},
    ...                  "corner_none": {"camera": "corner", "run": False, "kick": False},
    ...                  "corner_both": {"camera": "corner", "run": True, "kick": True}}).effects
    ['run+kick', 'camera', 'run+kick:camera']
    """
    conds = list(features)
    if not features:
        return FactorialDesign(False, f"the conditions' features are unknown ({features_from})",
                               features_from=features_from)
    constant, groups = _feature_groups(features)
    names = ["+".join(g) for g in groups]
    base = FactorialDesign(False, constant=constant, features_from=features_from,
                           aliases={n: g for n, g in zip(names, groups)})
    if len(conds) < 4:
        base.reason = (f"{len(conds)} conditions cannot cross two or more factors (that needs at "
                       f"least 4)")
        return base
    if len(groups) < 2:
        base.reason = ("no feature differs between the conditions" if not groups else
                       f"only {names[0]} differs between the conditions: one factor, which the "
                       f"one-way ANOVA already is")
        return base
    levels, labels, combos = _factor_levels(features, names, groups)
    need = int(np.prod([len(lv) for lv in levels.values()]))
    shape = " x ".join(f"{n} ({len(lv)})" for n, lv in levels.items())
    if need != len(conds) or len(set(combos)) != len(conds):
        dup = [c for c, t in zip(conds, combos) if combos.count(t) > 1]
        base.reason = (f"the features {shape} would need {need} conditions, one per combination; "
                       f"the {len(conds)} conditions cover {len(set(combos))}"
                       + (f" (same combination: {', '.join(dup)})" if dup else ""))
        return base
    cells = {c: {n: labels[n][i] for n, i in zip(names, t)} for c, t in zip(conds, combos)}
    return FactorialDesign(True, "", labels, cells, base.aliases, constant, features_from)


def _feature_groups(features: dict[str, dict]) -> tuple[dict, list[list[str]]]:
    """(the features every condition has alike -> their value, the varying features grouped):
    features that split the conditions the same way are one group (aliased)."""
    conds = list(features)
    keys = sorted({k for f in features.values() for k in f},
                  key=lambda k: (FEATURE_ORDER.index(k) if k in FEATURE_ORDER else len(FEATURE_ORDER), k))
    values = {k: [features[c].get(k) for c in conds] for k in keys}
    constant = {k: v[0] for k, v in values.items() if len(set(map(repr, v))) == 1}
    varying = [k for k in keys if k not in constant]
    groups: list[list[str]] = []
    partition: dict[str, tuple] = {}
    for k in varying:
        first: dict[str, int] = {}
        part = tuple(first.setdefault(repr(v), len(first)) for v in values[k])
        partition[k] = part
        for g in groups:
            if partition[g[0]] == part:
                g.append(k)
                break
        else:
            groups.append([k])
    return constant, groups


def _factor_levels(features: dict[str, dict], names: list[str], groups: list[list[str]]
                   ) -> tuple[dict[str, list], dict[str, list[str]], list[tuple]]:
    """(factor -> its levels as tuples of the group's values, sorted; factor -> the levels'
    labels; per condition the index of its level of each factor)."""
    conds = list(features)
    levels: dict[str, list] = {}
    for n, g in zip(names, groups):
        uniq = list(dict.fromkeys(tuple(features[c].get(k) for k in g) for c in conds))
        uniq.sort(key=lambda t: _level_key(t[0]))
        levels[n] = uniq
    labels = {n: [_level_label(t[0]) if len({repr(x) for x in t}) == 1 else "/".join(map(_level_label, t))
                  for t in lv] for n, lv in levels.items()}
    combos = [tuple(levels[n].index(tuple(features[c].get(k) for k in g)) for n, g in zip(names, groups))
              for c in conds]
    return levels, labels, combos


# --- the factorial repeated-measures ANOVA ---------------------------------------------------

def _cell_array(means: pd.DataFrame, design: FactorialDesign) -> np.ndarray:
    """(n, l1, ..., lm) array of the DV: participants x the factors' levels."""
    w = wide(means)
    if w.isna().any().any():
        bad = w.index[w.isna().any(axis=1)].tolist()
        raise AnalysisError(f"participants {', '.join(map(str, bad))} lack a condition; "
                            f"leave them out before the ANOVA")
    shape = [len(lv) for lv in design.factors.values()]
    y = np.full((len(w), *shape), np.nan)
    for c, lv in design.cells.items():
        idx = tuple(design.factors[f].index(lv[f]) for f in design.factors)
        y[(slice(None), *idx)] = w[c].to_numpy(float)
    return y


def factorial_arrays(y: np.ndarray) -> dict[str, dict]:
    """Own factorial RM ANOVA of ``y`` (n, l1, ..., lm) by orthonormal contrasts.

    Each effect E (a set of factors) is tested on the n x df_E scores z = y_flat C_E^T, where C_E is
    the Kronecker product of the Helmert contrasts of E's factors and the normalised mean vector
    of the others: SS_E = n |mean z|^2, SS_error(E) = sum |z - mean z|^2, and the
    Greenhouse-Geisser epsilon comes from the covariance of z (as R's car/afex compute them).

    Returns effect name ('0', '1', '0:1', ... by factor index) -> F, df1, df2, p, ss_effect,
    ss_error, eps_gg, p_gg, mauchly_W, mauchly_p (NaN for one df or n - 1 < df), plus
    '_subjects' -> {'ss': SS_participants}.
    """
    n, shape = y.shape[0], y.shape[1:]
    m = len(shape)
    yf = y.reshape(n, -1)
    out: dict[str, dict] = {}
    ss_subj = float(((yf.mean(axis=1) - yf.mean()) ** 2).sum() * yf.shape[1])
    for r in range(1, m + 1):
        for eff in itertools.combinations(range(m), r):
            c = np.ones((1, 1))
            for f, lv in enumerate(shape):
                c = np.kron(c, orthonormal_contrasts(lv) if f in eff else np.full((1, lv), 1 / math.sqrt(lv)))
            z = yf @ c.T
            zbar = z.mean(axis=0)
            ss_e = float(n * (zbar ** 2).sum())
            ss_r = float(((z - zbar) ** 2).sum())
            df1 = c.shape[0]
            df2 = df1 * (n - 1)
            f_ = (ss_e / df1) / (ss_r / df2) if ss_r > 0 else math.nan
            s = np.atleast_2d(np.cov(z, rowvar=False))
            eps = float(np.trace(s) ** 2 / (df1 * np.trace(s @ s))) if np.trace(s) > 0 else 1.0
            eps = min(max(eps, 1.0 / df1), 1.0)
            # Mauchly's test only where it is defined: more than one df, n - 1 >= df (as car).
            mw = mauchly_cov(s, n) if 1 < df1 <= n - 1 else (math.nan, math.nan, math.nan, 0)
            out[":".join(map(str, eff))] = {
                "F": f_, "df1": float(df1), "df2": float(df2), "p": float(sps.f.sf(f_, df1, df2)),
                "ss_effect": ss_e, "ss_error": ss_r, "eps_gg": eps,
                "p_gg": float(sps.f.sf(f_, eps * df1, eps * df2)),
                "mauchly_W": mw[0], "mauchly_p": mw[2]}
    out["_subjects"] = {"ss": ss_subj}
    return out


def factorial_anova(means: pd.DataFrame, design: FactorialDesign) -> tuple[dict[str, dict], dict]:
    """The factorial repeated-measures ANOVA of ``mean_grade`` over a crossed design.

    Computed from orthonormal contrasts (:func:`factorial_arrays`) and cross-checked against
    statsmodels' ``AnovaRM`` (F and df, any number of factors) and, for two factors, pingouin's
    ``rm_anova`` (F, p, generalised eta squared, GG epsilon and p); a disagreement raises
    :class:`StatisticsMismatch`. The definitions are afex's (``aov_ez(..., within = factors)``):

    * ges = SS_effect / (SS_effect + SS_participants + the sum of every effect's error SS)
      (Olejnik & Algina 2003, all factors manipulated);
    * pes = SS_effect / (SS_effect + SS_error of the effect);
    * Greenhouse-Geisser epsilon per effect (1 for an effect with one df), and for an effect with
      more than one df Mauchly's test of its contrasts (``mauchly_W``, ``mauchly_p``; NaN when
      n - 1 < df, where it is undefined).

    Parameters
    ----------
    means : pandas.DataFrame
        Tidy ``participant, condition, mean_grade`` (complete: every participant in every
        condition), as :func:`participant_means` makes it.
    design : FactorialDesign
        A crossed design from :func:`detect_crossing`.

    Returns
    -------
    (effects, crosscheck)
        effects: effect name (``"run"``, ``"kick"``, ``"run:kick"``) -> ``F, ddof1, ddof2,
        p_unc, ges, pes, eps_gg, ddof1_gg, ddof2_gg, p_gg, ss_effect, ss_error, ms_effect,
        ms_error`` (+ ``mauchly_W, mauchly_p`` for effects with more than one df); crosscheck: the other implementations' F per effect (``statsmodels_F``,
        ``pingouin_F``) and ``max_rel_diff_F``, the largest difference from ours relative to
        max(F, 1).

    Examples
    --------
    >>> rows = [{"participant": f"p{i}", "condition": c, "mean_grade": v + (i * 7 + j * 3) % 5 / 10}
    ...         for i in range(6) for j, (c, v) in enumerate(zip(["none", "run", "kick", "both"],
    ...                                                          [5.0, 6.0, 5.0, 6.5]))]
    >>> eff, _ = factorial_anova(pd.DataFrame(rows), detect_crossing(defaults.CONDITION_FEATURES))
    >>> sorted(eff), eff["run"]["ddof1"], eff["run"]["ddof2"]
    (['kick', 'run', 'run:kick'], 1.0, 5.0)
    """
    if not design.crossed:
        raise AnalysisError(f"no factorial analysis: {design.reason}")
    y = _cell_array(means, design)
    n = y.shape[0]
    if n < 2:
        raise AnalysisError(f"the factorial ANOVA needs at least 2 participants with complete data; got {n}")
    names = list(design.factors)
    own = factorial_arrays(y)
    ss_subj = own.pop("_subjects")["ss"]
    yf = y.reshape(n, -1)
    tiny = 1e-12 * float(((yf - yf.mean()) ** 2).sum())   # rounding noise of an exact zero
    flat = [":".join(names[int(i)] for i in k.split(":")) for k, r in own.items() if not r["ss_error"] > tiny]
    if flat:
        raise AnalysisError(f"the factorial ANOVA's error variance is zero for {', '.join(flat)} (every "
                            f"participant shows the same effect); F is undefined")
    effects = _factorial_effects(own, names, ss_subj)
    return effects, _factorial_crosscheck(means, design, effects)


def _factorial_effects(own: dict[str, dict], names: list[str], ss_subj: float) -> dict[str, dict]:
    """:func:`factorial_arrays`' effects under the factors' names, with the effect sizes, the
    mean squares and the corrected df (afex's definitions, see :func:`factorial_anova`)."""
    err_total = ss_subj + sum(r["ss_error"] for r in own.values())
    effects: dict[str, dict] = {}
    for key, r in own.items():
        name = ":".join(names[int(i)] for i in key.split(":"))
        effects[name] = {
            "F": r["F"], "ddof1": r["df1"], "ddof2": r["df2"], "p_unc": r["p"],
            "ges": r["ss_effect"] / (r["ss_effect"] + err_total),
            "pes": r["ss_effect"] / (r["ss_effect"] + r["ss_error"]),
            "eps_gg": r["eps_gg"], "ddof1_gg": r["eps_gg"] * r["df1"], "ddof2_gg": r["eps_gg"] * r["df2"],
            "p_gg": r["p_gg"], "ss_effect": r["ss_effect"], "ss_error": r["ss_error"],
            "ms_effect": r["ss_effect"] / r["df1"], "ms_error": r["ss_error"] / r["df2"]}
        if r["df1"] > 1:
            effects[name] |= {"mauchly_W": r["mauchly_W"], "mauchly_p": r["mauchly_p"]}
    return effects


def _factorial_crosscheck(means: pd.DataFrame, design: FactorialDesign,
                          effects: dict[str, dict]) -> dict:
    """Our effects against statsmodels' AnovaRM (F, df) and, with two factors, pingouin's
    rm_anova: the other F per effect and the largest relative difference; a disagreement
    raises :class:`StatisticsMismatch`."""
    import pingouin as pg
    from statsmodels.stats.anova import AnovaRM

    # a tidy frame with one column per factor (names must be identifiers there)
    names = list(design.factors)
    col = {f: f"f{i}" for i, f in enumerate(names)}
    tidy = means.assign(condition=means["condition"].astype(str))
    for f in names:
        tidy[col[f]] = tidy["condition"].map({c: lv[f] for c, lv in design.cells.items()})
    check = {"statsmodels_F": {}, "pingouin_F": {}}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sm = AnovaRM(tidy, depvar="mean_grade", subject="participant", within=[col[f] for f in names]).fit()
        pgt = (pg.rm_anova(data=tidy, dv="mean_grade", within=[col[f] for f in names], subject="participant",
                           correction=True, detailed=True, effsize="ng2") if len(names) == 2 else None)
    sm_t = sm.anova_table
    worst = 0.0
    for name, e in effects.items():
        sm_row = sm_t.loc[":".join(col[f] for f in name.split(":"))]
        check["statsmodels_F"][name] = float(sm_row["F Value"])
        _agree(f"factorial {name}: F own vs statsmodels", e["F"], float(sm_row["F Value"]))
        _agree(f"factorial {name}: df1 own vs statsmodels", e["ddof1"], float(sm_row["Num DF"]))
        _agree(f"factorial {name}: df2 own vs statsmodels", e["ddof2"], float(sm_row["Den DF"]))
        # relative difference, absolute below F = 1 (an F of ~0 makes relative noise huge)
        worst = max(worst, abs(e["F"] - float(sm_row["F Value"])) / max(abs(e["F"]), 1.0))
        if pgt is not None:
            row = pgt[pgt["Source"] == " * ".join(col[f] for f in name.split(":"))].iloc[[0]]
            check["pingouin_F"][name] = _agree_pingouin(name, e, row)
            worst = max(worst, abs(e["F"] - check["pingouin_F"][name]) / max(abs(e["F"]), 1.0))
    check["max_rel_diff_F"] = worst
    return check


def _agree_pingouin(name: str, e: dict, row: pd.DataFrame) -> float:
    """One effect against pingouin's row (F, p, ges, GG epsilon and p, Mauchly's W); its F."""
    pf = float(_col(row, "F"))
    _agree(f"factorial {name}: F own vs pingouin", e["F"], pf)
    _agree(f"factorial {name}: p own vs pingouin", e["p_unc"], float(_col(row, "p_unc", "p-unc")), 1e-6)
    _agree(f"factorial {name}: ges own vs pingouin", e["ges"], float(_col(row, "ng2")), 1e-6)
    _agree(f"factorial {name}: GG epsilon own vs pingouin", e["eps_gg"], float(_col(row, "eps")), 1e-6)
    _agree(f"factorial {name}: GG p own vs pingouin", e["p_gg"],
           float(_col(row, "p_GG_corr", "p-GG-corr")), 1e-6)
    if np.isfinite(e.get("mauchly_W", math.nan)):
        _agree(f"factorial {name}: Mauchly W own vs pingouin", e["mauchly_W"],
               float(_col(row, "W_spher", "W-spher")), 1e-6)
    return pf
