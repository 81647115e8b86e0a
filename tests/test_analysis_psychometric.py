"""analysis.psychometric: the Weibull observer, psignifit 4 fits and their parameter recovery,
the figure. (Coverage over many seeds is measured, not asserted: see the module's note in
docs/results.md; the test asserts a seeded case per threshold.)"""
from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.errors import AnalysisError
from analysis.psychometric import (THRESHOLD_GRID_STEPS, WeibullObserver, fit_psychometric,
                                   parse_observer, psychometric_results, simulate_2ifc)

LEVELS = np.linspace(0.0, 1.0, 11)


def test_observer_spec_and_definition():
    obs = parse_observer("weibull:threshold=0.35,slope=3,lapse=0.02")
    assert obs == WeibullObserver(0.35, 3.0, 0.02, 0.5)
    # 2ifc: 50 % at distance 0; halfway between guess and 1 - lapse at the threshold
    assert obs.p_correct(0.0) == 0.5
    assert obs.p_correct(0.35) == pytest.approx(0.5 + (1 - 0.5 - 0.02) / 2, abs=1e-12)
    assert obs.p_correct(-0.35) == obs.p_correct(0.35)          # a function of |distance|
    assert obs.p_correct(100.0) == pytest.approx(0.98)
    # the slope is the Weibull's shape: log(-log2(1 - F)) rises by slope per log unit
    f = lambda x: (obs.p_correct(x) - 0.5) / 0.48                  # noqa: E731
    g = lambda x: math.log(-math.log2(1 - f(x)))                    # noqa: E731
    assert (g(0.5) - g(0.2)) / math.log(0.5 / 0.2) == pytest.approx(3.0, abs=1e-9)
    for bad in ("weibul:threshold=1,slope=2", "weibull:threshold=0.3", "weibull:threshold=x,slope=2",
                "weibull:threshold=0.3,slope=2,lapse=1.2", "weibull:threshold=0.3,slope=2,foo=1"):
        with pytest.raises(AnalysisError, match="observer"):
            parse_observer(bad)


def test_simulated_answers_follow_the_function():
    obs = WeibullObserver(0.35, 3.0, 0.02)
    d = simulate_2ifc(obs, LEVELS, 2000, reference=1.0, seed=3)
    assert len(d) == 11 * 2000 and set(d.columns) >= {"level", "distance", "correct"}
    rate = d.groupby("distance").correct.mean()
    want = obs.p_correct(rate.index.to_numpy())
    assert np.abs(rate.to_numpy() - want).max() < 0.04            # 4 sd of a binomial(2000)


@pytest.mark.parametrize("threshold", [0.2, 0.35, 0.5])
def test_parameter_recovery_seeded(threshold):
    """40 trials per level over 11 levels (reference 1.0): psignifit's 95 % interval covers
    the true threshold, the estimate is near it."""
    obs = WeibullObserver(threshold, 3.0, 0.02)
    d = simulate_2ifc(obs, LEVELS, 40, reference=1.0, seed=0)
    f = fit_psychometric(d.distance, d.correct, experiment="2ifc")
    assert f["ci_low"] <= threshold <= f["ci_high"], f
    assert abs(f["threshold"] - threshold) < 0.1, f
    assert f["ci_low"] < f["threshold"] < f["ci_high"]
    assert f["n_trials"] == 440 and f["n_excluded"] == 40        # distance 0: no information
    assert f["guess"] == 0.5 and 0.0 <= f["lapse"] < 0.2 and f["slope"] > 0


def test_results_structure():
    a = simulate_2ifc(WeibullObserver(0.3, 3.0, 0.02), LEVELS, 30, seed=1, participant="p1",
                      condition="corner")
    b = simulate_2ifc(WeibullObserver(0.5, 3.0, 0.02), LEVELS, 30, seed=2, participant="p2",
                      condition="corner")
    import pandas as pd
    res = psychometric_results(pd.concat([a, b]))
    assert set(res) == {"p1", "p2"} and set(res["p1"]) == {"corner"}
    cell = res["p2"]["corner"]
    for k in ("threshold", "ci_low", "ci_high", "slope", "lapse"):
        assert isinstance(cell[k], float) and math.isfinite(cell[k])
    assert cell["n_trials"] == 330
    assert res["p1"]["corner"]["threshold"] < cell["threshold"]
    with pytest.raises(AnalysisError, match="no column 'correct'"):
        psychometric_results(a.drop(columns="correct"))
    with pytest.raises(AnalysisError, match="experiment"):
        fit_psychometric(a.distance, a.correct, experiment="3ifc")


def test_figure(tmp_path):
    import pandas as pd
    from PIL import Image

    from analysis.psychometric_figures import psychometric_figure
    parts = [simulate_2ifc(WeibullObserver(t, 3.0, 0.02), LEVELS, 20, seed=s, participant=p,
                           condition=c)
             for s, (p, t, c) in enumerate([("p1", 0.25, "corner"), ("p2", 0.4, "corner"),
                                            ("p1", 0.3, "top"), ("p2", 0.5, "top")])]
    trials = pd.concat(parts, ignore_index=True)
    paths = psychometric_figure(trials, psychometric_results(trials), tmp_path)
    png = [p for p in paths if p.suffix == ".png"][0]
    img = np.asarray(Image.open(png).convert("RGB"))
    assert img.shape[1] > 1000 and img.std() > 10


def test_yesno_guess_fixed_to_the_false_alarm_rate_as_psignifit_fits_it():
    """yes/no: the guess rate held at the false-alarm rate measured on the reference trials
    (distance 0, left out of the Weibull fit) — psignifit's own fit with ``fixed_parameters``
    on the same counts gives the same numbers."""
    import warnings

    import psignifit
    d = simulate_2ifc(WeibullObserver(0.35, 3.0, 0.02, 0.1), [0, .25, .5, .75, 1.0], 40,
                      reference=1.0, seed=2)
    fa = float(d.correct[d.distance == 0].mean())
    f = fit_psychometric(d.distance, d.correct, experiment="yesno", guess=fa)
    assert f["guess"] == fa and f["guess_from"] == "false_alarms" and f["n_excluded"] == 40
    assert f["ci_low"] <= 0.35 <= f["ci_high"], f
    k = d[d.distance > 0].groupby("distance").correct.agg(["sum", "count"])
    data = np.c_[np.log(k.index.to_numpy()), k["sum"], k["count"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = psignifit.psignifit(data, sigmoid="weibull", experiment_type="yes/no",
                                  fixed_parameters={"gamma": fa}, verbose=False,
                                  grid_steps={"threshold": THRESHOLD_GRID_STEPS})
    assert f["threshold"] == pytest.approx(math.exp(ref.parameter_estimate["threshold"]))
    lo, hi = ref.confidence_intervals["threshold"]["0.95"]
    assert (f["ci_low"], f["ci_high"]) == pytest.approx((math.exp(lo), math.exp(hi)))
    with pytest.raises(AnalysisError, match="guess = 1.0"):
        fit_psychometric(d.distance, d.correct, experiment="yesno", guess=1.0)


def test_priors_over_the_procedures_distances():
    """The priors' range: the procedure's distances (an adaptive procedure shows only some);
    for the levels shown it is psignifit's own default (the data's range and smallest step)."""
    from analysis.psychometric import _psignifit_range
    shown = np.log(np.array([[0.2], [0.3], [0.5]]))          # the fitted (log) values
    assert _psignifit_range(shown, None, True) == {}
    same = _psignifit_range(shown, [0.0, 0.2, 0.3, 0.5], True)
    assert same["stimulus_range"] == pytest.approx((math.log(0.2), math.log(0.5)))
    assert same["width_min"] == pytest.approx(np.diff(shown[:, 0]).min())
    wide = _psignifit_range(shown, np.round(np.linspace(0, 1, 11), 10), True)
    assert wide["stimulus_range"] == pytest.approx((math.log(0.1), 0.0))
    assert wide["width_min"] == pytest.approx(math.log(1 / 0.9))


def test_the_observers_threshold_and_slope_are_psignifits():
    """Noise-free answers (the expected counts of 100 000 trials per level) of the observer:
    psignifit recovers its threshold and slope, so the observer's Weibull (halfway between
    guess and 1 - lapse at the threshold, slope = shape) is psignifit's."""
    obs = WeibullObserver(0.35, 3.0, 0.02)
    x = np.round(np.linspace(0.1, 1.0, 10), 10)
    n = 100_000
    k = np.round(obs.p_correct(x) * n).astype(int)
    xs = np.repeat(x, n)
    correct = np.concatenate([np.r_[np.ones(a), np.zeros(n - a)] for a in k])
    f = fit_psychometric(xs, correct, experiment="2ifc")
    assert f["threshold"] == pytest.approx(0.35, rel=0.01), f
    assert f["slope"] == pytest.approx(3.0, rel=0.05) and f["lapse"] == pytest.approx(0.02, abs=0.005)
    assert f["ci_low"] <= 0.35 <= f["ci_high"]
