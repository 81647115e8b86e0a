"""Default (JZS) Bayes factors of the repeated-measures ANOVA, as R's ``BayesFactor`` defines them.

The model is that of ``BayesFactor::anovaBF(dv ~ condition + participant, whichRandom =
"participant")`` (Rouder, Morey, Speckman & Province 2012): the participants' condition means
y = mu + sum_j X_j theta_j + e, e ~ N(0, sigma^2), a flat prior on mu, Jeffreys' on sigma^2, and per
effect j theta_j ~ N(0, g_j sigma^2 I) with g_j ~ inverse-gamma(1/2, r_j^2 / 2). A fixed effect's
X_j is its indicator matrix projected onto the orthonormal contrasts of its levels (an
interaction's the row-wise Kronecker product of its factors'), with r = 1/2 (``rscaleFixed =
"medium"``); the participant is a random effect with its own g and r = 1 (``rscaleRandom =
"nuisance"``). A Bayes factor compares a model with the participant-only model: BF10 of the
one-way ANOVA is (condition + participant) / participant; a factorial effect's BF10 is the full
model's over the full model without that effect.

The data are complete and balanced (one mean per participant and condition), so the effects'
columns are orthogonal with X_j'X_j = m_j I (m_j = observations per level of effect j) and, with
the mean and sigma integrated out analytically,

    BF(g) = prod_j (1 + m_j g_j)^(-d_j / 2) * (1 - sum_j u_j R_j)^(-(N - 1) / 2),
    u_j = m_j g_j / (1 + m_j g_j),  R_j = SS_j / SS_total,

with d_j the effect's df (n - 1 for the participants) and N the number of observations. The power
is separated with a^(-s) = Gamma(s)^(-1) int t^(s-1) e^(-a t) dt, which turns the multiple integral
over the g's into one integral over t of a product of one-dimensional integrals,

    BF = Gamma(s)^(-1) int_0^inf t^(s-1) e^(-t) prod_j F_j(t) dt,
    F_j(t) = E_prior[(1 + m_j g)^(-d_j / 2) exp(t R_j u_j(g))],   s = (N - 1) / 2,

each computed by the trapezoidal rule in log g and in log t (both integrands are smooth and decay
exponentially or faster, where the rule converges geometrically). The result is deterministic.
Accuracy: the reported ``error`` is the relative difference from the same computation with twice
the steps, a bound on the error of the coarser rule; it is below 1e-8 on the test data sets
(tests/test_analysis_bayes.py checks the values against BayesFactor's Monte Carlo estimates).
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from scipy.special import gammaln, logsumexp

from analysis.errors import AnalysisError

#: rscaleFixed "medium" and rscaleRandom "nuisance" of BayesFactor.
RSCALE_FIXED: float = 0.5
RSCALE_RANDOM: float = 1.0


def _log_f(log_t: np.ndarray, r2: float, m: float, d: float, scale: float, h: float) -> np.ndarray:
    """log F_j(t) on ``log_t`` by the trapezoidal rule in tau = log g with step ``h``."""
    t = np.exp(log_t)
    # The prior's mass lies near g = scale^2 and falls off doubly exponentially below it; above it
    # the integrand falls like g^(-(d + 1) / 2), its peak at most at g = 2 t R / (m (d + 1)).
    lo = 2 * math.log(scale) - 8.0
    hi = max(2 * math.log(scale), math.log(max(2 * t.max() * r2 / (m * (d + 1)), 1e-300))) + 140.0 / (d + 1)
    tau = np.arange(lo, hi + h, h)
    g = np.exp(tau)
    log_prior = (0.5 * math.log(scale ** 2 / 2) - gammaln(0.5) - 0.5 * tau - scale ** 2 / (2 * g))
    u = m * g / (1 + m * g)
    out = np.empty(len(t))
    base = log_prior - 0.5 * d * np.log1p(m * g)
    for i0 in range(0, len(t), 64):          # in chunks: (chunk, len(tau)) at a time
        tt = t[i0:i0 + 64, None]
        out[i0:i0 + 64] = logsumexp(base[None, :] + tt * r2 * u[None, :], axis=1)
    return out + math.log(h)


def _log_bf_models(terms: dict[str, tuple[float, float, float, float]], n_obs: int,
                   models: dict[str, list[str]], resid: float, h: float) -> dict[str, float]:
    """log BF against the intercept-only model of each model (a list of term names).

    ``terms``: name -> (R_j, m_j, d_j, r_j); ``resid``: the full model's residual share of SS.
    """
    s = (n_obs - 1) / 2.0
    # t's weight t^s e^(-t (1 - sum u R)) peaks between s and s / resid.
    lo = math.log(s) - max(8.0, 60.0 / s)
    hi = math.log(s / max(resid, 1e-12)) + 6.0 + 20.0 / math.sqrt(s)
    hv = h / 2.5
    log_t = np.arange(lo, hi + hv, hv)
    logf = {k: _log_f(log_t, r2, m, d, sc, h) for k, (r2, m, d, sc) in terms.items()}
    base = s * log_t - np.exp(log_t)
    out = {}
    for name, tt in models.items():
        w = base + sum((logf[k] for k in tt), np.zeros_like(log_t))
        if w[-1] > w.max() - 40 or w[0] > w.max() - 40:
            raise AnalysisError(f"Bayes factor of {name}: the integral over t is not contained in "
                                f"its grid (a bug)")
        out[name] = float(logsumexp(w) + math.log(hv) - gammaln(s))
    return out


def _bf_ratios(terms, n_obs, models, pairs, resid, h=0.1) -> dict[str, tuple[float, float]]:
    """For each ``pairs`` item name -> (numerator model, denominator model): (log BF10, error)."""
    fine = _log_bf_models(terms, n_obs, models, resid, h)
    coarse = _log_bf_models(terms, n_obs, models, resid, 2 * h)
    out = {}
    for name, (num, den) in pairs.items():
        lf = fine[num] - fine[den]
        lc = coarse[num] - coarse[den]
        out[name] = (lf, abs(math.expm1(lc - lf)))
    return out


def _entry(log_bf: float, err: float) -> dict:
    bf10 = math.exp(log_bf)
    return {"bf10": bf10, "bf01": 1.0 / bf10, "log_bf10": log_bf, "error": err,
            "rscale_fixed": RSCALE_FIXED, "rscale_random": RSCALE_RANDOM}


def oneway_bf(y: np.ndarray) -> dict:
    """BF of the one-way RM ANOVA on a complete (n participants, k conditions) array.

    Returns ``{"bf10", "bf01", "log_bf10", "error", "rscale_fixed", "rscale_random"}``.

    Examples
    --------
    >>> y = np.array([[5.1, 5.9, 5.2, 6.4], [4.0, 4.3, 4.1, 5.2], [6.2, 6.8, 6.1, 7.5],
    ...               [5.5, 5.6, 5.3, 6.6], [4.9, 5.8, 5.0, 6.1]])
    >>> r = oneway_bf(y)
    >>> r["bf10"] > 10, r["error"] < 1e-6
    (True, True)
    """
    y = np.asarray(y, dtype=float)
    n, k = y.shape
    if n < 2 or k < 2:
        raise AnalysisError(f"the Bayes factor needs at least 2 participants and 2 conditions; got {n} x {k}")
    grand = y.mean()
    sst = float(((y - grand) ** 2).sum())
    ss_c = n * float(((y.mean(axis=0) - grand) ** 2).sum())
    ss_p = k * float(((y.mean(axis=1) - grand) ** 2).sum())
    resid = (sst - ss_c - ss_p) / sst if sst > 0 else 0.0
    if not resid > 1e-12:
        raise AnalysisError("the Bayes factor is undefined: no error variance")
    terms = {"condition": (ss_c / sst, n, k - 1, RSCALE_FIXED),
             "participant": (ss_p / sst, k, n - 1, RSCALE_RANDOM)}
    models = {"full": ["condition", "participant"], "participant": ["participant"]}
    (lb, err), = _bf_ratios(terms, n * k, models, {"condition": ("full", "participant")}, resid).values()
    return _entry(lb, err)


def factorial_bf(y: np.ndarray, names: list[str]) -> dict[str, dict]:
    """BF of every effect of the factorial RM ANOVA on a complete (n, l1, ..., lm) array.

    Effect E's BF10 = BF(full model) / BF(full model without E), each model with the participant
    as a random effect. ``names``: the factors' names, in the array's axis order; the keys are
    the effects as results.json["factorial"] names them (``"run"``, ``"run:kick"``).
    """
    from analysis.stats import factorial_arrays

    y = np.asarray(y, dtype=float)
    n, shape = y.shape[0], y.shape[1:]
    cells = int(np.prod(shape))
    yf = y.reshape(n, -1)
    sst = float(((yf - yf.mean()) ** 2).sum())
    arr = factorial_arrays(y)
    ss_p = arr.pop("_subjects")["ss"]
    terms = {"participant": (ss_p / sst, cells, n - 1, RSCALE_RANDOM)}
    label = {}
    for key, r in arr.items():
        idx = [int(i) for i in key.split(":")]
        name = ":".join(names[i] for i in idx)
        label[key] = name
        m = n * cells / int(np.prod([shape[i] for i in idx]))     # observations per level of E
        terms[name] = (r["ss_effect"] / sst, m, r["df1"], RSCALE_FIXED)
    resid = 1.0 - sum(v[0] for v in terms.values())
    if not resid > 1e-12:
        raise AnalysisError("the Bayes factors are undefined: no error variance")
    effects = [label[k] for k in arr]
    models = {"full": effects + ["participant"]}
    models |= {f"-{e}": [x for x in effects if x != e] + ["participant"] for e in effects}
    pairs = {e: ("full", f"-{e}") for e in effects}
    return {e: _entry(*v) for e, v in _bf_ratios(terms, n * cells, models, pairs, resid).items()}


def evidence_words(bf10: float) -> str:
    """Jeffreys' (1961) categories as Lee & Wagenmakers (2013) word them, for BF10 or BF01."""
    b = bf10 if bf10 >= 1 else 1.0 / bf10
    for lim, word in ((3, "anecdotal"), (10, "moderate"), (30, "strong"), (100, "very strong")):
        if b < lim:
            return word
    return "extreme"


def bayes_factors(means: pd.DataFrame, design=None) -> dict[str, dict]:
    """results.json["bayes"]: ``"condition"`` (the one-way ANOVA) and, for a crossed design, each
    factorial effect (keyed as results.json["factorial"])."""
    from analysis.stats import _cell_array, wide

    w = wide(means)
    out = {"condition": oneway_bf(w.to_numpy(float))}
    if design is not None and design.crossed:
        out |= factorial_bf(_cell_array(means, design), list(design.factors))
    return out


def bayes_sentence(effect: str, b: dict) -> str:
    """'moderate evidence for no difference, BF01 = 4.2' (or for a difference, BF10 = ...)."""
    what = "a difference between the conditions" if effect == "condition" else \
        f"an effect of {effect.replace(':', ' × ')}"
    if b["bf10"] >= 1:
        return f"{evidence_words(b['bf10'])} evidence for {what}, BF10 = {_num(b['bf10'])}"
    nothing = "no difference" if effect == "condition" else f"no effect of {effect.replace(':', ' × ')}"
    return f"{evidence_words(b['bf10'])} evidence for {nothing}, BF01 = {_num(b['bf01'])}"


def _num(x: float) -> str:
    return f"{x:.2f}" if x < 10 else f"{x:.1f}" if x < 1000 else f"{x:.3g}"


__all__ = ["bayes_factors", "oneway_bf", "factorial_bf", "bayes_sentence", "evidence_words",
           "RSCALE_FIXED", "RSCALE_RANDOM"]
