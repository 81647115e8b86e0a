"""The trial-level mixed model (analysis.mixed) against R's lme4 (reference values in
tests/fixtures/lme4/expected_lme4.json, made once by lme4_reference.R with lme4 1.1-31; the tests
do not need R)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from analysis import defaults
from analysis.mixed import mixed_model
from analysis.report import mixed_blocks, render_markdown

FIX = Path(__file__).parent / "fixtures" / "lme4"
REF = json.loads((FIX / "expected_lme4.json").read_text())
TOL = 1e-4


@pytest.mark.parametrize("name", ["sim8", "unbalanced"])
def test_matches_lme4(name):
    ref = REF[name]
    m = mixed_model(pd.read_csv(FIX / f"{name}.csv"), list(defaults.CONDITIONS))
    assert m["fitted"] and m["converged"] and not m["singular"]
    assert set(m["fixed"]) == {"Intercept", "run", "kick", "both"} == set(ref["fixed"])
    for k, e in ref["fixed"].items():
        assert m["fixed"][k]["estimate"] == pytest.approx(e["estimate"], rel=TOL), k
        assert m["fixed"][k]["se"] == pytest.approx(e["se"], rel=TOL), k
    for k, v in ref["variances"].items():
        assert m["variances"][k] == pytest.approx(v, rel=TOL), k
    assert m["reml_loglik"] == pytest.approx(ref["reml_loglik"], rel=1e-8)
    assert m["lrt"]["chi2"] == pytest.approx(ref["lrt"]["chisq"], rel=TOL)
    assert m["lrt"]["df"] == ref["lrt"]["df"]
    assert m["lrt"]["p"] == pytest.approx(ref["lrt"]["p"], rel=1e-3)
    assert m["n_trials"] == ref["n"]


def test_reference_is_the_first_condition():
    d = pd.read_csv(FIX / "unbalanced.csv")
    m = mixed_model(d, ["both", "none", "run", "kick"])
    base = mixed_model(d, list(defaults.CONDITIONS))
    assert m["reference"] == "both" and set(m["fixed"]) == {"Intercept", "none", "run", "kick"}
    # the same fit, other coding: both's mean and none - both
    b = base["fixed"]
    assert m["fixed"]["Intercept"]["estimate"] == pytest.approx(
        b["Intercept"]["estimate"] + b["both"]["estimate"], rel=1e-6)
    assert m["fixed"]["none"]["estimate"] == pytest.approx(-b["both"]["estimate"], rel=1e-5)
    assert m["variances"]["sequence"] == pytest.approx(base["variances"]["sequence"], rel=1e-5)


def test_too_few_sequences_says_so():
    d = pd.read_csv(FIX / "sim8.csv")
    d = d[d["sequence_id"] == d["sequence_id"].iloc[0]]
    m = mixed_model(d, list(defaults.CONDITIONS))
    assert not m["fitted"] and "only 1 sequence" in m["reason"]
    text = render_markdown(mixed_blocks({"mixed": m}))
    assert "No mixed model: the mixed model needs at least 2 participants, 2 sequences" in text


def test_report_section():
    m = mixed_model(pd.read_csv(FIX / "sim8.csv"), list(defaults.CONDITIONS))
    text = render_markdown(mixed_blocks({"mixed": m, "anova": {"p_unc": 0.01}}))
    for s in ("Wald z tests", "| run − none |", "| sequence |", "χ²(3) = 28.24", "Judd, Westfall & Kenny"):
        assert s in text, s
