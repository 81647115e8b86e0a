"""Our statistics against R's afex (reference values in tests/fixtures/afex/, made once by
afex_reference.R with R 4.2.2 / afex 1.2.1; the tests do not need R)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from analysis import defaults
from analysis.load import read_teams_csv
from analysis.report import compute
from analysis.stats import posthoc, rm_anova

FIX = Path(__file__).parent / "fixtures" / "afex"
TOL = 1e-6
ANOVA_KEYS = ("F", "ddof1", "ddof2", "p_unc", "eps_gg", "ddof1_gg", "ddof2_gg", "p_gg", "ges", "pes",
              "mauchly_W", "mauchly_p", "eps_hf", "p_hf")


def _expected(name: str) -> dict:
    return json.loads((FIX / f"expected_{name}.json").read_text())


def _means(name: str) -> pd.DataFrame:
    d = pd.read_csv(FIX / f"{name}.csv").rename(columns={"dv": "mean_grade"})
    d["condition"] = pd.Categorical(d["condition"], categories=list(defaults.CONDITIONS))
    return d


def _close(ours: float, ref: float, what: str) -> None:
    assert ours == pytest.approx(ref, rel=TOL, abs=TOL), f"{what}: ours {ours!r}, afex {ref!r}"


@pytest.mark.parametrize("name", ["paper_like", "nonspherical", "small_n4"])
def test_anova_matches_afex(name):
    ref = _expected(name)
    ours = rm_anova(_means(name))
    for k in ANOVA_KEYS:
        _close(ours[k], ref[k], f"{name} {k}")


def test_nonspherical_fixture_really_is():
    # The GG correction must matter in at least one fixture, else the comparison proves little.
    ref = _expected("nonspherical")
    assert ref["eps_gg"] < 0.6 and ref["mauchly_p"] < 0.05


@pytest.mark.parametrize("name", ["paper_like", "nonspherical", "small_n4"])
def test_posthoc_matches_r(name):
    ref = {(r["a"], r["b"]): r for r in _expected(name)["posthoc"]}
    ours = posthoc(_means(name))
    assert len(ours) == len(ref) == 6
    for r in ours:
        e = ref[(r["a"], r["b"])]
        for k in ("t", "dof", "p_unc", "p_holm", "mean_diff", "ci_low", "ci_high"):
            _close(r[k], e[k], f"{name} {r['a']}-{r['b']} {k}")


def test_trial_level_pipeline_with_missing_participants_matches_r():
    ref = _expected("trials_missing")
    res, _ = compute(FIX / "trials_missing", read_teams_csv(FIX / "teams.csv"))
    assert sorted(res["participants_left_out"]) == ref["left_out"] == ["sim02", "sim05"]
    assert "43 of 48" in res["participants_left_out"]["sim02"]
    assert "kick" in res["participants_left_out"]["sim05"]
    assert res["participants_anova"] == ref["participants"]
    assert res["n_participants"] == ref["n"] == 5
    assert res["n_main_trials"] == ref["n_main_trials"]
    for k in ANOVA_KEYS:
        _close(res["anova"][k], ref[k], f"trials_missing {k}")
    for c in defaults.CONDITIONS:
        _close(res["condition_means"][c], ref["condition_means"][c], f"mean {c}")
        _close(res["condition_summary"][c]["sem"], ref["condition_sem"][c], f"sem {c}")
    for k in ("r", "p", "n", "ci_low", "ci_high"):
        _close(res["correlation"][k], ref["correlation"][k], f"correlation {k}")
    for k in ("r", "p", "dof"):
        _close(res["rm_corr"][k], ref["rm_corr"][k], f"rm_corr {k}")
    for k in ("higher_ranked_higher_grade", "ties", "choice_agrees_with_rank"):
        _close(res[k], ref[k], k)
    assert any("left out of the ANOVA" in n for n in res["notes"])
