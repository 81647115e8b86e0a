"""analysis.psychometric: the Weibull observer, psignifit 4 fits and their parameter recovery,
the figure. (Coverage over many seeds is measured, not asserted: see the module's note in
docs/results.md; the test asserts a seeded case per threshold.)"""
from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.errors import AnalysisError
from analysis.psychometric import (WeibullObserver, fit_psychometric, parse_observer,
                                   psychometric_results, simulate_2ifc)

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
