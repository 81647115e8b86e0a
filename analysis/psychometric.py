"""Psychometric functions: fits with psignifit 4, and a simulated Weibull observer (issue 23).

**Threshold** (psignifit's definition, used everywhere here): the stimulus value at which the
function is halfway between the guess rate and 1 - lapse, i.e. where the unscaled sigmoid is
0.5 (``thresh_PC = 0.5``): about 75 % correct in a 2IFC task (guess 0.5). In a 2IFC task the
stimulus is the distance |reference - level| on the procedure's axis (50 % correct at 0).

**Fits** (:func:`fit_psychometric`): psignifit 4 (Schütt et al. 2016; PyPI ``psignifit``), a
Bayesian fit on a grid with its default priors (their range: the procedure's stimulus values
where given), the beta-binomial overdispersion ``eta`` and 95 % credible intervals from the
marginal posteriors, the threshold's grid :data:`THRESHOLD_GRID_STEPS` fine. In yes/no the
guess rate may be fixed (the false-alarm rate measured on the reference trials). The default sigmoid is the Weibull
(``"weibull"``: psignifit fits it as a Gumbel on the logarithm of the stimulus, which is done
here; stimulus values <= 0 carry no information under it, their function value being the
guess rate, and are left out of the fit, counted in ``n_trials`` and ``n_excluded``). Any
other psignifit sigmoid ("norm", "logistic", ...) is fitted on the linear values.
``slope`` is the Weibull's shape (β, as in the observer "weibull:...,slope=3"; for the other
sigmoids the unscaled function's slope at the threshold, per stimulus unit); ``width`` is
psignifit's (the stimulus range over which the unscaled sigmoid rises from 5 % to 95 %; in
log units for the Weibull).

**Simulated observer** (:class:`WeibullObserver`, :func:`parse_observer`): the spec
``"weibull:threshold=0.35,slope=3,lapse=0.02"`` (also ``guess=``; default 0.5 for 2IFC) gives
P(correct | x) = guess + (1 - guess - lapse) * (1 - 2 ** (-(x / threshold) ** slope)): exactly
halfway between guess and 1 - lapse at x = threshold (:mod:`formats.observer`, the session's).

Schütt, H. H., Harmeling, S., Macke, J. H., & Wichmann, F. A. (2016). Painfree and accurate
Bayesian estimation of psychometric functions for (potentially) overdispersed data.
*Vision Research*, 122, 105-123.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from analysis.errors import AnalysisError
from formats.observer import Weibull, parse_observer as _parse_observer

#: Keys of ``results.json["psychometric"][participant][condition]``.
KEYS = ("threshold", "ci_low", "ci_high", "slope", "width", "lapse", "guess", "guess_from",
        "n_trials", "n_excluded", "sigmoid", "experiment")
EXPERIMENTS = {"2ifc": ("2AFC", 0.5), "yesno": ("yes/no", None)}
#: psignifit's grid steps for the threshold (its default 40). psignifit reads the percentile
#: interval off the cumulative sum of the marginal posterior at the grid points, which puts
#: both bounds about half a step too low (2-3 % of a threshold at 40 steps over 11 levels 0.1
#: apart: the misses of a 0.2 threshold in the recovery runs were such near-misses); 160 steps
#: make that shift a quarter as large, at about 1.6 times the fit's time.
THRESHOLD_GRID_STEPS = 160


# -- the simulated observer (defined once, in formats.observer) ------------------------------
#: The observer's function (P(correct | x), or P("reduced") in yes/no): :class:`formats.observer.Weibull`.
WeibullObserver = Weibull


def parse_observer(spec: str, task: str = "2ifc") -> WeibullObserver:
    """``"weibull:threshold=0.35,slope=3,lapse=0.02[,guess=0.5]"`` -> :class:`WeibullObserver`
    (:func:`formats.observer.parse_observer`; one-line :class:`AnalysisError` otherwise)."""
    return _parse_observer(spec, task, error=AnalysisError)


def simulate_2ifc(observer: WeibullObserver, levels, repeats: int, reference: float = 1.0,
                  seed: int = 0, participant: str = "sim", condition: str = "c") -> pd.DataFrame:
    """A tidy 2IFC trial table (participant, condition, level, distance, correct) of
    ``repeats`` trials per level, answered by ``observer`` (seeded, in a shuffled order)."""
    rng = np.random.default_rng(seed)
    lv = np.repeat(np.asarray(levels, float), int(repeats))
    lv = lv[rng.permutation(lv.size)]
    dist = np.abs(reference - lv)
    return pd.DataFrame({"participant": participant, "condition": condition, "level": lv,
                         "distance": dist, "correct": observer.respond(dist, rng)})


# -- fits -------------------------------------------------------------------------------------
def _counts(x, correct) -> np.ndarray:
    """[x, n correct, n trials] per distinct x (psignifit's data format)."""
    x = np.asarray(x, float)
    k = np.asarray(correct).astype(float)
    if x.shape != k.shape or not np.isfinite(x).all() or not np.isin(k, (0.0, 1.0)).all():
        raise AnalysisError("psychometric fit: expected equally long stimulus values (finite) "
                            "and correct answers (true/false or 1/0)")
    u, inv = np.unique(x, return_inverse=True)
    return np.c_[u, np.bincount(inv, k), np.bincount(inv)]


def _psignifit_range(data_fit: np.ndarray, design, logx: bool) -> dict:
    """psignifit's ``stimulus_range`` and ``width_min`` from the values the procedure could show
    (``design``; with the data's), so that an adaptive procedure's data, bunched around the
    threshold, get the same priors as a constant design over the same levels. Without a
    design: {} (psignifit takes the data's range and smallest step, as for constant stimuli)."""
    if design is None:
        return {}
    d = np.asarray(design, float)
    d = d[np.isfinite(d) & (d > 0)] if logx else d[np.isfinite(d)]
    vals = np.unique(np.r_[np.log(d) if logx else d, data_fit[:, 0]])
    if len(vals) < 2:
        return {}
    return {"stimulus_range": (float(vals[0]), float(vals[-1])),
            "width_min": float(np.diff(vals).min())}


def fit_psychometric(x, correct, experiment: str = "2ifc", sigmoid: str = "weibull",
                     ci: float = 0.95, guess: float | None = None, design=None) -> dict:
    """Fit one participant-condition cell; returns :data:`KEYS` (plain floats and ints).

    ``x``: each trial's stimulus value (for 2IFC the distance |reference - level|);
    ``correct``: each trial's answer (correct / "yes"); ``experiment``: "2ifc" (guess rate
    0.5, fixed) or "yesno" (guess rate ``guess`` fixed, e.g. the false-alarm rate measured on
    the noise trials; None: fitted, psignifit's yes/no prior); ``design``: every stimulus
    value the procedure could show (the priors' range; :func:`_psignifit_range`)."""
    import psignifit

    if experiment not in EXPERIMENTS:
        raise AnalysisError(f"psychometric fit: experiment {experiment!r}; expected "
                            f"{' or '.join(EXPERIMENTS)}")
    data = _counts(x, correct)
    n_trials = int(data[:, 2].sum())
    logx = sigmoid.lower() == "weibull"
    excluded = data[:, 0] <= 0 if logx else np.zeros(len(data), bool)
    data_fit = data[~excluded].copy()
    if logx:
        data_fit[:, 0] = np.log(data_fit[:, 0])
    if len(data_fit) < 2:
        raise AnalysisError(f"psychometric fit: {len(data_fit)} stimulus value(s) to fit "
                            "(above 0 for the Weibull); expected at least 2")
    kind, fixed_guess = EXPERIMENTS[experiment]
    opts = _psignifit_range(data_fit, design, logx)
    opts["grid_steps"] = {"threshold": THRESHOLD_GRID_STEPS}
    if kind == "yes/no" and guess is not None:
        if not 0 <= guess < 1:
            raise AnalysisError(f"psychometric fit: guess = {guess!r}; expected 0 <= guess < 1")
        opts["fixed_parameters"] = {"gamma": float(guess)}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")         # psignifit's advice on the design, not errors
        res = psignifit.psignifit(data_fit, sigmoid=sigmoid, experiment_type=kind,
                                  confP=(ci, 0.9, 0.68), verbose=False, **opts)
    est = res.parameter_estimate
    lo, hi = res.confidence_intervals["threshold"][str(ci)]
    back = math.exp if logx else float
    _, scale = res.standard_parameter_estimate()
    return {"threshold": float(back(est["threshold"])), "ci_low": float(back(lo)),
            "ci_high": float(back(hi)), "slope": float(1.0 / scale) if logx else
            float(res.slope_at_proportion_correct(np.array(0.5), unscaled=True)),
            "width": float(est["width"]), "lapse": float(est["lambda"]),
            "guess": float(est["gamma"]), "guess_from": "task" if fixed_guess is not None else
            "false_alarms" if guess is not None else "fitted", "n_trials": n_trials,
            "n_excluded": int(data[excluded, 2].sum()), "sigmoid": sigmoid,
            "experiment": experiment}


def psychometric_results(trials: pd.DataFrame, x: str = "distance", correct: str = "correct",
                         participant: str = "participant", condition: str = "condition",
                         **fit_kw) -> dict:
    """``results.json["psychometric"]``: {participant: {condition: :func:`fit_psychometric`}}
    from a tidy trial table."""
    missing = [c for c in (participant, condition, x, correct) if c not in trials.columns]
    if missing:
        raise AnalysisError(f"psychometric fit: no column {missing[0]!r}; expected "
                            f"{participant}, {condition}, {x}, {correct}")
    out: dict = {}
    for (p, c), g in trials.groupby([participant, condition], sort=True):
        try:
            out.setdefault(str(p), {})[str(c)] = fit_psychometric(g[x], g[correct], **fit_kw)
        except AnalysisError as exc:
            raise AnalysisError(f"participant {p}, condition {c}: {exc}") from None
    return out
