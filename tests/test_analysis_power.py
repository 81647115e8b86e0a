"""Power by simulation (analysis.power, vrc power) and per effect by the exact-data method."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.power import (cell_covariance, exact_dataset, factorial_power, n_for_power, n_needed,
                            paper_summary, parse_range, power_curve)
from analysis.stats import detect_crossing, features_from_study
from vrc.cli import main


def test_null_effect_gives_alpha():
    c = power_curve([8], effect=0.0, sims=4000, seed=2)
    assert c["power"].iloc[0] == pytest.approx(defaults.ALPHA, abs=4 * c["mc_se"].iloc[0] + 0.005)
    assert c["power_gg"].iloc[0] <= c["power"].iloc[0]


def test_simulation_agrees_with_noncentral_f():
    c = power_curve([6, 10, 16], effect="paper", sims=3000, seed=3)
    for r in c.itertuples():
        assert abs(r.power - r.analytic) < 4 * r.mc_se + 0.01, r
    assert list(c["power"]) == sorted(c["power"])


def test_paper_summary():
    s = paper_summary()
    n = s["plug_in"]["n_for_target"]
    assert 8 < n < s["bias_corrected"]["n_for_target"]
    assert 0.3 < s["plug_in"]["power_at_8"] < 0.9


def test_parse_range():
    assert parse_range("4..8") == [4, 5, 6, 7, 8]
    assert parse_range("4..12:4") == [4, 8, 12]
    assert parse_range("10,8") == [8, 10]
    with pytest.raises(AnalysisError):
        parse_range("1..5")
    with pytest.raises(AnalysisError):
        parse_range("a..b")


def test_cli_writes_curve_and_plot(tmp_path, capsys):
    assert main(["power", "--n", "4..20:4", "--sims", "300", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "N for 80% power" in out and "paper's effect, analytic: N =" in out
    j = json.loads((tmp_path / "power.json").read_text())
    assert [r["n"] for r in j["curve"]] == [4, 8, 12, 16, 20]
    assert j["n_for_target"] == n_for_power(__import__("pandas").DataFrame(j["curve"]))
    assert (tmp_path / "power.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (tmp_path / "power.svg").read_bytes()[:500]


# --- factorial power, exact-data method (reference: tests/fixtures/power/, made once by
# power_reference.R with MASS::mvrnorm(empirical = TRUE), afex 1.2.1 and pf(); no R needed) ------

POWER_FIX = Path(__file__).parent / "fixtures" / "power"


def _case(cs):
    design = detect_crossing(features_from_study({"conditions": cs["conditions"]}))
    return design, dict(zip([c["name"] for c in cs["conditions"]], cs["mu"]))


@pytest.mark.parametrize("name", ["paper_model", "paper_interaction", "crossed_2x3"])
def test_factorial_power_matches_r(name):
    cs = next(c for c in json.loads((POWER_FIX / "cases.json").read_text()) if c["name"] == name)
    ref = json.loads((POWER_FIX / "expected_power.json").read_text())[name]
    design, mu = _case(cs)
    curve = factorial_power(design, mu, cs["sd"], cs["r"], cs["ns"])
    assert len(curve) == len(ref) and curve["exact_data"].all()
    for e in ref:
        row = curve[(curve["effect"] == e["effect"]) & (curve["n"] == e["n"])].iloc[0]
        for k in ("df1", "df2", "f2", "lambda", "power"):
            assert row[k] == pytest.approx(e[k], rel=1e-6, abs=1e-12), (name, e["effect"], e["n"], k)


def test_exact_dataset_is_exact():
    mu = np.array([1.0, 2.0, 4.0])
    sigma = cell_covariance(1.5, 0.4, 3)
    y = exact_dataset(mu, sigma, 5, seed=1)
    assert y.mean(axis=0) == pytest.approx(mu, abs=1e-12)
    assert np.cov(y, rowvar=False) == pytest.approx(sigma, abs=1e-12)
    with pytest.raises(AnalysisError, match="more than 3 observers"):
        exact_dataset(mu, sigma, 3)


def test_small_n_uses_the_closed_form_and_n_needed_is_consistent():
    cs = json.loads((POWER_FIX / "cases.json").read_text())[1]
    design, mu = _case(cs)
    curve = factorial_power(design, mu, cs["sd"], cs["r"], range(2, 41))
    assert not curve[curve["n"] <= 4]["exact_data"].any() and curve[curve["n"] > 4]["exact_data"].all()
    need = n_needed(design, mu, cs["sd"], cs["r"])
    for eff, by in need.items():
        c = curve[curve["effect"] == eff].set_index("n")["power"]
        for t, n in by.items():
            target = float(t.rstrip("%")) / 100
            if n is not None and n <= 40:
                assert c[n] >= target and (n == 2 or c[n - 1] < target), (eff, t)
    null = factorial_power(design, {c: 6.0 for c in mu}, 1.0, 0.5, [10])
    assert null["power"].to_numpy() == pytest.approx(defaults.ALPHA)


def test_cli_study_mode(tmp_path, capsys):
    study = Path(__file__).parents[1] / "studies" / "paper.toml"
    assert main(["power", "--study", str(study), "--n", "6..12:2", "--means",
                 "none=6,run=6.5,kick=6.1,both=7.3", "--sd", "1.2", "--r", "0.6", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "run (2) x kick (2)" in out and "N for run:kick: 80% power" in out
    j = json.loads((tmp_path / "power_factorial.json").read_text())
    assert {r["effect"] for r in j["curve"]} == {"condition", "run", "kick", "run:kick"}
    assert set(j["n_for_power"]["run"]) == {"80%", "90%"}
    assert (tmp_path / "power_factorial.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["power", "--study", str(study), "--means", "none=6"]) == 2
    assert "--means: expected a mean for each" in capsys.readouterr().err
