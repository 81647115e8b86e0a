"""Bayes factors of the RM ANOVA (analysis.bayes) against R's BayesFactor (reference values in
tests/fixtures/bayes/expected_bayes.json, made once by bayes_reference.R with BayesFactor
0.9.12-4.4 and 10^6 iterations; the tests do not need R), and against a direct two-dimensional
quadrature of the one-way model's integral."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import integrate
from scipy.special import gammaln

from analysis import defaults
from analysis.bayes import bayes_factors, bayes_sentence, evidence_words, factorial_bf, oneway_bf
from analysis.errors import AnalysisError
from analysis.stats import condition_features, detect_crossing, wide

FIX = Path(__file__).parent / "fixtures"
REF = json.loads((FIX / "bayes" / "expected_bayes.json").read_text())
KEYS = {"bf10", "bf01", "error", "rscale_fixed", "rscale_random"}


def _means(path: Path, conds=None) -> pd.DataFrame:
    d = pd.read_csv(path).rename(columns={"dv": "mean_grade"})
    d["condition"] = pd.Categorical(d["condition"], categories=conds or list(dict.fromkeys(d["condition"])))
    return d


def _agrees(ours: dict, ref: dict, what: str) -> None:
    """Within 5 % of BayesFactor's value and within 3 x its reported (Monte Carlo) error: that
    error is itself an estimate (six runs of the 'null' set with other seeds scatter by 0.2 %
    around our value while reporting errors of 0.07 % to 0.34 %)."""
    rel = abs(ours["bf10"] / ref["bf10"] - 1)
    assert rel < 0.05, f"{what}: ours {ours['bf10']}, BayesFactor {ref['bf10']}"
    assert rel < 3 * ref["error"], f"{what}: ours {ours['bf10']}, BayesFactor {ref['bf10']} ± {ref['error']}"


@pytest.mark.parametrize("name", ["clear", "null", "null3"])
def test_oneway_matches_bayesfactor(name):
    b = bayes_factors(_means(FIX / "bayes" / f"{name}.csv"))
    assert set(b) == {"condition"} and KEYS <= set(b["condition"])
    _agrees(b["condition"], REF[name]["condition"], name)
    assert b["condition"]["error"] < 1e-8
    assert b["condition"]["bf01"] == pytest.approx(1 / b["condition"]["bf10"])
    assert (b["condition"]["rscale_fixed"], b["condition"]["rscale_random"]) == (0.5, 1.0)


def test_the_datasets_span_the_evidence():
    # a clear effect, and nulls with evidence FOR no difference: the comparison covers both sides
    assert REF["clear"]["condition"]["bf10"] > 100
    assert REF["null"]["condition"]["bf10"] < 1 / 3 and REF["null3"]["condition"]["bf10"] < 1 / 3


@pytest.mark.parametrize("name", ["paper_like", "crossed_2x3", "crossed_2x2x2"])
def test_factorial_matches_bayesfactor(name):
    afex = FIX / "afex"
    if name == "paper_like":
        conds, design = list(defaults.CONDITIONS), detect_crossing(defaults.CONDITION_FEATURES)
    else:
        study = json.loads((afex / f"{name}_study.json").read_text())
        conds = [c["name"] for c in study["conditions"]]
        design = detect_crossing(*condition_features(conds, study, name))
    b = bayes_factors(_means(afex / f"{name}.csv", conds), design)
    assert set(b) == {"condition", *design.effects}
    for eff in design.effects:
        _agrees(b[eff], REF[name][eff], f"{name} {eff}")
    if name == "paper_like":
        _agrees(b["condition"], REF[name]["condition"], "paper_like one-way")


def test_oneway_equals_direct_2d_quadrature():
    """The separation over t against scipy's dblquad of the 2-g integral itself."""
    y = wide(_means(FIX / "bayes" / "null.csv")).to_numpy()
    n, k = y.shape
    g = y.mean()
    sst = ((y - g) ** 2).sum()
    rc, rp = n * ((y.mean(0) - g) ** 2).sum() / sst, k * ((y.mean(1) - g) ** 2).sum() / sst

    def f(taus, terms):
        s = lw = 0.0
        for tau, (r2, m, d, r) in zip(taus, terms):
            gg = math.exp(tau)
            s += m * gg / (1 + m * gg) * r2
            lw += -d / 2 * math.log1p(m * gg) + 0.5 * math.log(r * r / 2) - gammaln(0.5) - tau / 2 - r * r / (2 * gg)
        return math.exp(lw - (n * k - 1) / 2 * math.log(1 - s))

    full = integrate.dblquad(lambda a, b: f((b, a), [(rc, n, k - 1, .5), (rp, k, n - 1, 1.)]),
                             -15, 40, -15, 40, epsrel=1e-10)[0]
    part = integrate.quad(lambda t: f((t,), [(rp, k, n - 1, 1.)]), -15, 40, epsrel=1e-12)[0]
    assert oneway_bf(y)["bf10"] == pytest.approx(full / part, rel=1e-7)


def test_invariant_to_location_and_scale():
    y = wide(_means(FIX / "bayes" / "clear.csv")).to_numpy()
    assert oneway_bf(3 * y - 7)["bf10"] == pytest.approx(oneway_bf(y)["bf10"], rel=1e-9)


def test_factorial_keys_follow_the_factor_names():
    y = np.random.default_rng(1).normal(size=(6, 2, 2))
    assert set(factorial_bf(y, ["a", "b"])) == {"a", "b", "a:b"}


def test_no_error_variance_is_refused():
    y = np.add.outer(np.arange(5.0), np.array([0.0, 1.0, 2.0]))    # every participant the same effect
    with pytest.raises(AnalysisError, match="no error variance"):
        oneway_bf(y)


def test_wording():
    assert evidence_words(1 / 4.2) == "moderate" and evidence_words(150) == "extreme"
    s = bayes_sentence("condition", {"bf10": 1 / 4.2, "bf01": 4.2})
    assert s == "moderate evidence for no difference, BF01 = 4.20"
    assert bayes_sentence("run:kick", {"bf10": 12.0, "bf01": 1 / 12}) == \
        "strong evidence for an effect of run × kick, BF10 = 12.0"
