"""Equivalence tests (analysis.equivalence) against statsmodels' ttost_paired, the study key
[analysis] equivalence_bound (analysis.study) and their way into results.json and the report."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from statsmodels.stats.weightstats import ttost_paired

from analysis import defaults
from analysis.equivalence import equivalence_tests
from analysis.errors import AnalysisError
from analysis.load import read_teams_csv
from analysis.report import compute, equivalence_blocks, render_markdown
from analysis.simulate import simulate_sessions
from analysis.stats import detect_crossing, wide
from analysis.study import equivalence_bound, paper_study

FIX = Path(__file__).parent / "fixtures"


def _means(name: str) -> pd.DataFrame:
    d = pd.read_csv(FIX / "afex" / f"{name}.csv").rename(columns={"dv": "mean_grade"})
    d["condition"] = pd.Categorical(d["condition"], categories=list(defaults.CONDITIONS))
    return d


@pytest.mark.parametrize("bound,unit", [(0.4, "grade points"), (1.3, "dz")])
def test_pairs_match_statsmodels(bound, unit):
    m = _means("paper_like")
    w = wide(m)
    rows = equivalence_tests(m, bound, unit)
    assert [(r["a"], r["b"]) for r in rows] == [("none", "run"), ("none", "kick"), ("none", "both"),
                                                ("run", "kick"), ("run", "both"), ("kick", "both")]
    for r in rows:
        a, b = w[r["a"]].to_numpy(), w[r["b"]].to_numpy()
        raw = bound * np.std(a - b, ddof=1) if unit == "dz" else bound
        p, lo, hi = ttost_paired(a, b, -raw, raw)
        assert r["bound"] == pytest.approx(raw, rel=1e-12)
        assert r["p"] == pytest.approx(p, rel=1e-9)
        assert (r["t_lower"], r["t_upper"]) == pytest.approx((lo[0], hi[0]), rel=1e-9)
        assert r["equivalent"] == (p < defaults.ALPHA)
        # equivalent exactly when the 90 % CI lies inside the bounds
        assert r["equivalent"] == (-raw < r["ci_low"] and r["ci_high"] < raw)
        if unit == "dz":
            assert r["bound_dz"] == pytest.approx(bound)


def test_main_effects_use_marginal_means():
    m = _means("nonspherical")
    rows = equivalence_tests(m, 0.5, "grade points", detect_crossing(defaults.CONDITION_FEATURES))
    main = [r for r in rows if r["kind"] == "main effect"]
    assert [(r["effect"], r["a"], r["b"]) for r in main] == [("run", "on", "off"), ("kick", "on", "off")]
    w = wide(m)
    on, off = (w["run"] + w["both"]) / 2, (w["none"] + w["kick"]) / 2
    p, _, _ = ttost_paired(on.to_numpy(), off.to_numpy(), -0.5, 0.5)
    assert main[0]["mean_diff"] == pytest.approx(float((on - off).mean()))
    assert main[0]["p"] == pytest.approx(p, rel=1e-9)


def test_both_outcomes_occur():
    m = _means("paper_like")
    eq = {r["equivalent"] for r in equivalence_tests(m, 0.6, "grade points")}
    assert eq == {True, False}      # the fixture shows both, else the comparison proves little


def test_bound_of_the_study():
    assert equivalence_bound({"analysis": {"equivalence_bound": "0.4 dz"}}, "s.json") == (0.4, "dz", "s.json")
    assert equivalence_bound({"analysis": {"equivalence_bound": 2}})[:2] == (2.0, "grade points")
    b = equivalence_bound({"session": {"grade_min": 1, "grade_max": 7}})
    assert b[:2] == (0.5, "grade points") and "default" in b[2]
    for bad in (0, -1, "x", "dz", True):
        with pytest.raises(AnalysisError, match="s.json: \\[analysis\\] equivalence_bound"):
            equivalence_bound({"analysis": {"equivalence_bound": bad}}, "s.json")


def test_study_bound_reaches_results_and_report(tmp_path):
    teams = tmp_path / "teams.csv"
    teams.write_text("team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n")
    ranks = read_teams_csv(teams)
    study = paper_study() | {"analysis": {"equivalence_bound": "1.5 dz"}}
    simulate_sessions(tmp_path / "data", 5, ranks, effect=0.5, seed=3, study=study)
    res, _ = compute(tmp_path / "data", ranks)
    eq = res["equivalence"]
    assert (eq["bound"], eq["unit"]) == (1.5, "dz") and eq["bound_from"].endswith("session.json")
    assert len(eq["contrasts"]) == 6 + 2
    assert set(res["bayes"]) == {"condition", "run", "kick", "run:kick"}
    assert res["mixed"]["fitted"] and set(res["mixed"]["variances"]) == {"participant", "sequence", "residual"}
    json.dumps(res, allow_nan=False)
    text = render_markdown(equivalence_blocks(res))
    assert "±1.5 d_z" in text and text.count("\n- ") == 8
    assert "main effect run (on − off)" in text
