"""Power of the animation-level ANOVA by simulation (vectorised), with the analytic check.

For each sample size N, ``sims`` data sets of N simulated observers (the model of
:mod:`analysis.simulate`: 12 sequences x 4 levels, whole grades clipped to 0-12) are analysed at
once with the vectorised RM ANOVA of :func:`analysis.stats.anova_arrays`; power is the share of
p < alpha (uncorrected and Greenhouse-Geisser corrected). The analytic power from the non-central
F distribution (lambda = N * sum(alpha_j^2) / var(DV error), sphericity assumed, no clipping) is
given beside it.
"""
from __future__ import annotations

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
