"""Power of the animation-level ANOVA by simulation (vectorised), with the analytic check.

For each sample size N, ``sims`` data sets of N simulated observers (the model of
:mod:`analysis.simulate`: 12 sequences x 4 levels, whole grades clipped to 0-12) are analysed at
once with the vectorised RM ANOVA of :func:`analysis.stats.anova_arrays`; power is the share of
p < alpha (uncorrected and Greenhouse-Geisser corrected). The analytic power from the non-central
F distribution (lambda = N * sum(alpha_j^2) / var(DV error), sphericity assumed, no clipping) is
given beside it.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.simulate import ObserverModel, latent_grades, paper_effect, resolve_effect, to_grades
from analysis.stats import anova_arrays


def parse_range(text: str) -> list[int]:
    """"4..40" or "4..40:2" or "8,12,16" -> sorted list of sample sizes (each >= 2)."""
    try:
        if ".." in text:
            lo, rest = text.split("..", 1)
            hi, _, step = rest.partition(":")
            ns = list(range(int(lo), int(hi) + 1, int(step) if step else 1))
        else:
            ns = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise AnalysisError(f"--n {text!r}: expected a range like 4..40 (or 4..40:2, or 8,12,16)") from None
    if not ns or min(ns) < 2:
        raise AnalysisError(f"--n {text!r}: sample sizes must be at least 2")
    return sorted(set(ns))


def analytic_power(n: int, effect: float, model: ObserverModel, n_sequences: int,
                   alpha: float = defaults.ALPHA) -> float:
    k = len(defaults.CONDITIONS)
    lam = n * float(((effect * model.pattern_vector()) ** 2).sum()) / model.dv_error_var(n_sequences)
    d1, d2 = k - 1, (k - 1) * (n - 1)
    return float(sps.ncf.sf(sps.f.isf(alpha, d1, d2), d1, d2, lam))


def power_curve(ns, effect="paper", sims: int = defaults.POWER_SIMS, seed: int = defaults.SIM_SEED,
                model: ObserverModel | None = None, n_sequences: int = defaults.POWER_SEQUENCES,
                alpha: float = defaults.ALPHA, chunk: int = 500) -> pd.DataFrame:
    """Power per sample size.

    Returns a frame ``n, power, power_gg, mc_se (Monte-Carlo SE of power), analytic, sims,
    effect``.
    """
    if sims < 1:
        raise AnalysisError(f"--sims {sims}: expected at least 1")
    model = model or ObserverModel()
    eff = resolve_effect(effect, model)
    rng = np.random.default_rng(seed)
    # Skill enters as in a real design (12 ordered pairs of 4 teams of skill 1..4); it cancels in
    # the ANOVA except through the clipping of grades at 0 and 12.
    teams = np.arange(1, 5, dtype=float)
    pairs = [(a, b) for a in teams for b in teams if a != b]
    reps = int(math.ceil(n_sequences / len(pairs)))
    pairs = (pairs * reps)[:n_sequences]
    sa = np.array([p[0] for p in pairs])
    sb = np.array([p[1] for p in pairs])
    rows = []
    for n in ns:
        hits = hits_gg = 0
        done = 0
        while done < sims:
            m = min(chunk, sims - done)
            g = to_grades(latent_grades(rng, n, sa, sb, eff, model, size=(m,)))
            dv = g.mean(axis=-1).mean(axis=-2)          # (m, n, k): per observer and level
            res = anova_arrays(dv)
            hits += int(np.sum(res["p"] < alpha))
            hits_gg += int(np.sum(res["p_gg"] < alpha))
            done += m
        pw = hits / sims
        rows.append({"n": int(n), "power": pw, "power_gg": hits_gg / sims,
                     "mc_se": math.sqrt(pw * (1 - pw) / sims),
                     "analytic": analytic_power(n, eff, model, n_sequences, alpha),
                     "sims": int(sims), "effect": eff})
    return pd.DataFrame(rows)


def n_for_power(curve: pd.DataFrame, column: str = "power", target: float = defaults.POWER_TARGET):
    """Smallest N of the curve whose power reaches ``target`` (None if none does)."""
    ok = curve[curve[column] >= target]
    return int(ok["n"].iloc[0]) if len(ok) else None


def paper_summary(model: ObserverModel | None = None, n_sequences: int = defaults.POWER_SEQUENCES,
                  target: float = defaults.POWER_TARGET, alpha: float = defaults.ALPHA) -> dict:
    """Analytic N for ``target`` power of the paper's effect, plug-in and bias-corrected."""
    model = model or ObserverModel()
    out = {}
    for name, bc in (("plug_in", False), ("bias_corrected", True)):
        eff = paper_effect(model, n_sequences, bias_corrected=bc)
        n_needed = None
        for n in range(2, 2001):
            if analytic_power(n, eff, model, n_sequences, alpha) >= target:
                n_needed = n
                break
        out[name] = {"effect": eff, "n_for_target": n_needed,
                     "power_at_8": analytic_power(8, eff, model, n_sequences, alpha)}
    return out


# --- factorial power by the exact-data method (Superpower's ANOVA_exact) ---------------------

def exact_dataset(mu: np.ndarray, sigma: np.ndarray, n: int, seed: int = defaults.SIM_SEED) -> np.ndarray:
    """(n, K) data whose sample means are exactly ``mu`` and whose sample covariance is exactly
    ``sigma`` (as ``MASS::mvrnorm(n, mu, Sigma, empirical = TRUE)``); needs n > K."""
    k = len(mu)
    if n <= k:
        raise AnalysisError(f"an exact data set of {k} cells needs more than {k} observers; got {n}")
    z = np.random.default_rng(seed).standard_normal((n, k))
    z -= z.mean(axis=0)
    z = z @ np.linalg.inv(np.linalg.cholesky(np.cov(z, rowvar=False))).T      # sample cov = I
    return np.asarray(mu, float) + z @ np.linalg.cholesky(sigma).T


def cell_covariance(sd, r: float, k: int) -> np.ndarray:
    """Compound symmetry: SDs ``sd`` (one value or one per cell), correlation ``r`` between cells."""
    s = np.broadcast_to(np.asarray(sd, dtype=float), (k,))
    if not (np.all(s > 0) and -1.0 / (k - 1) < r < 1):
        raise AnalysisError(f"--sd must be positive and --r between {-1 / (k - 1):.3g} and 1 "
                            f"(exclusive) for {k} cells; got sd {sd}, r {r}")
    return np.outer(s, s) * (r + (1 - r) * np.eye(k))


def _effect_power(ss_e: float, ss_r: float, df1: float, df2: float, alpha: float) -> tuple[float, float, float]:
    """(f^2, lambda = f^2 df2, power) of one effect from its sums of squares (ANOVA_exact)."""
    f2 = ss_e / ss_r
    lam = f2 * df2
    return f2, lam, ncf_power(lam, df1, df2, alpha)


def ncf_power(lam: float, df1: float, df2: float, alpha: float = defaults.ALPHA) -> float:
    """P(F' > F_crit(alpha)) for the non-central F with non-centrality ``lam`` (R's
    1 - pf(qf(1 - alpha, df1, df2), df1, df2, lam)); alpha itself at lam = 0, where scipy's ncf
    is not defined."""
    crit = sps.f.isf(alpha, df1, df2)
    if not lam > 1e-12:
        return float(sps.f.sf(crit, df1, df2))
    return float(sps.ncf.sf(crit, df1, df2, lam))


def factorial_power(design, mu: dict, sd, r: float, ns, alpha: float = defaults.ALPHA,
                    seed: int = defaults.SIM_SEED) -> pd.DataFrame:
    """Power of each effect of the repeated-measures ANOVA, by Superpower's exact-data method.

    For each N an exact data set (:func:`exact_dataset`: cell means ``mu``, SDs ``sd``,
    correlation ``r``) is analysed with the same ANOVA as the data (:func:`analysis.stats.
    factorial_arrays` for each effect of a crossed ``design``, :func:`analysis.stats.anova_arrays`
    for the one-way ``condition``); f^2 = SS_effect / SS_error, lambda = f^2 df_error and power =
    P(F' > F_crit) under the non-central F (sphericity assumed, as ANOVA_exact's default). For
    N <= K, where no exact data set exists, the same quantities come from their closed form
    (lambda = N df1 |C mu|^2 / tr(C Sigma C'), C the effect's orthonormal contrasts), which the
    exact data reproduce for larger N (checked).

    Returns a frame ``effect, n, df1, df2, f2, lambda, power, exact_data``.
    """
    from analysis.stats import anova_arrays, factorial_arrays, orthonormal_contrasts

    conds = list(mu)
    m = np.array([mu[c] for c in conds], dtype=float)
    k = len(conds)
    sigma = cell_covariance(sd, r, k)
    crossed = design is not None and design.crossed
    if crossed:
        names = list(design.factors)
        shape = [len(v) for v in design.factors.values()]
        # position of each condition in the (l1, ..., lm) cell array, flattened C-order
        pos = [int(np.ravel_multi_index([design.factors[f].index(design.cells[c][f]) for f in names], shape))
               for c in conds]
        perm = np.argsort(pos)                     # column order of the flattened cell array
    rows = []
    for n in ns:
        n = int(n)
        exact = n > k
        effects: dict[str, tuple[float, float, float, float]] = {}
        if exact:
            y = exact_dataset(m, sigma, n, seed)
            a = anova_arrays(y)
            effects["condition"] = (float(a["ss_effect"]), float(a["ss_error"]), a["df1"], a["df2"])
            if crossed:
                res = factorial_arrays(y[:, perm].reshape(n, *shape))
                res.pop("_subjects")
                for key, e in res.items():
                    effects[":".join(names[int(i)] for i in key.split(":"))] = (
                        e["ss_effect"], e["ss_error"], e["df1"], e["df2"])
        closed = _closed_form(m[perm] if crossed else m, sigma[np.ix_(perm, perm)] if crossed else sigma,
                              n, shape if crossed else None, names if crossed else None,
                              orthonormal_contrasts)
        if exact:   # the exact data must give the closed form's noncentrality
            from analysis.stats import _agree
            for eff, (se, sr, d1, d2) in effects.items():
                _agree(f"power {eff} N={n}: exact data vs closed form", se / sr * d2, closed[eff][0], 1e-7)
        for eff, (lam, d1, d2) in closed.items():
            f2 = lam / d2
            if exact:
                f2, lam, pw = _effect_power(*effects[eff][:2], d1, d2, alpha)
            else:
                pw = ncf_power(lam, d1, d2, alpha)
            rows.append({"effect": eff, "n": n, "df1": float(d1), "df2": float(d2), "f2": f2,
                         "lambda": lam, "power": pw, "exact_data": exact})
    return pd.DataFrame(rows)


def _closed_form(m, sigma, n, shape, names, contrasts) -> dict[str, tuple[float, float, float]]:
    """effect -> (lambda, df1, df2) from the cell means and covariance (cells in array order)."""
    k = len(m)
    out = {}
    c = contrasts(k)
    out["condition"] = (n * (k - 1) * float((c @ m) @ (c @ m)) / float(np.trace(c @ sigma @ c.T)),
                        k - 1, (k - 1) * (n - 1))
    if shape is None:
        return out
    for rr in range(1, len(shape) + 1):
        for eff in itertools.combinations(range(len(shape)), rr):
            ce = np.ones((1, 1))
            for f, lv in enumerate(shape):
                ce = np.kron(ce, contrasts(lv) if f in eff else np.full((1, lv), 1 / math.sqrt(lv)))
            d1 = ce.shape[0]
            lam = n * d1 * float((ce @ m) @ (ce @ m)) / float(np.trace(ce @ sigma @ ce.T))
            out[":".join(names[i] for i in eff)] = (lam, d1, d1 * (n - 1))
    return out


def n_needed(design, mu: dict, sd, r: float, targets=(defaults.POWER_TARGET, 0.90),
             alpha: float = defaults.ALPHA, n_max: int = 2000) -> dict[str, dict[str, int | None]]:
    """effect -> {"80%": N, "90%": N}: the smallest N (2..n_max; None beyond) whose power reaches
    each target, from the closed form of :func:`factorial_power` (lambda grows linearly in N)."""
    from analysis.stats import orthonormal_contrasts

    conds = list(mu)
    m = np.array([mu[c] for c in conds], dtype=float)
    sigma = cell_covariance(sd, r, len(conds))
    crossed = design is not None and design.crossed
    shape = names = None
    if crossed:
        names = list(design.factors)
        shape = [len(v) for v in design.factors.values()]
        perm = np.argsort([int(np.ravel_multi_index([design.factors[f].index(design.cells[c][f])
                                                     for f in names], shape)) for c in conds])
        m, sigma = m[perm], sigma[np.ix_(perm, perm)]
    per_obs = _closed_form(m, sigma, 1, shape, names, orthonormal_contrasts)
    out = {}
    for eff, (lam1, d1, _) in per_obs.items():
        out[eff] = {}
        for t in targets:
            out[eff][f"{t:.0%}"] = next((n for n in range(2, n_max + 1)
                                         if ncf_power(lam1 * n, d1, d1 * (n - 1), alpha) >= t), None) \
                if lam1 > 1e-12 else None
    return out


def model_cells(conditions: list[dict], effect="paper", model: ObserverModel | None = None,
                n_sequences: int = defaults.POWER_SEQUENCES) -> tuple[dict, float, float]:
    """Cell means, SD and correlation of the observer model (:mod:`analysis.simulate`) for a
    study's conditions: means grade_mean + E x the paper's pattern (by each condition's run/kick
    features), SD^2 = observer SD^2 + the DV's error variance, r = observer SD^2 / SD^2."""
    model = model or ObserverModel()
    eff = resolve_effect(effect, model)
    p = model.pattern_vector(conditions)
    mu = {c["name"]: model.grade_mean + eff * float(v) for c, v in zip(conditions, p)}
    var = model.observer_sd ** 2 + model.dv_error_var(n_sequences)
    return mu, math.sqrt(var), model.observer_sd ** 2 / var


def factorial_power_figure(curve: pd.DataFrame, target: float, out_dir, stem: str = "power_factorial"):
    """Power of each effect against N (the exact-data method)."""
    from pathlib import Path

    from matplotlib.figure import Figure

    from analysis.figures import _save

    fig = Figure(figsize=(6.0, 4.0))
    ax = fig.add_subplot()
    for eff, c in curve.groupby("effect", sort=False):
        ax.plot(c["n"], c["power"], "o-", ms=3, label=eff.replace(":", " × "))
    for t in sorted({target, 0.9}):
        ax.axhline(t, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("number of observers N")
    ax.set_ylabel(f"power (alpha = {defaults.ALPHA})")
    ax.set_title("Power per effect (exact-data method, non-central F)")
    ax.set_ylim(0, 1.02)
    ax.grid(color="0.92")
    ax.legend(fontsize=8, loc="lower right")
    return _save(fig, Path(out_dir), stem)
