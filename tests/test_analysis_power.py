"""Power by simulation (analysis.power, vrc power)."""
from __future__ import annotations

import json

import pytest

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.power import n_for_power, paper_summary, parse_range, power_curve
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
