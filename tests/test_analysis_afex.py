"""Our statistics against R's afex (reference values in tests/fixtures/afex/, made once by
afex_reference.R (one-way) and afex_factorial.R (factorial) with R 4.2.2 / afex 1.2.1; the tests
do not need R)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from analysis import defaults
from analysis.load import read_teams_csv
from analysis.report import compute
from analysis.stats import condition_features, detect_crossing, factorial_anova, posthoc, rm_anova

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


# --- the factorial ANOVA (expected_factorial_*.json, made by afex_factorial.R) ----------------

FACTORIAL_KEYS = ("F", "ddof1", "ddof2", "p_unc", "ges", "pes", "eps_gg", "ddof1_gg", "ddof2_gg", "p_gg")


def _crossed(name: str):
    """A factorial fixture's means and design; the features from <name>_study.json when it exists
    (as from session.json["study"]), else the paper's default mapping."""
    sp = FIX / f"{name}_study.json"
    study = json.loads(sp.read_text()) if sp.exists() else None
    conds = [c["name"] for c in study["conditions"]] if study else list(defaults.CONDITIONS)
    d = pd.read_csv(FIX / f"{name}.csv").rename(columns={"dv": "mean_grade"})
    d["condition"] = pd.Categorical(d["condition"], categories=conds)
    feats, src = condition_features(conds, study, str(sp))
    return d, detect_crossing(feats, src)


@pytest.mark.parametrize("name", ["paper_like", "nonspherical", "small_n4", "crossed_2x3", "crossed_2x2x2"])
def test_factorial_anova_matches_afex(name):
    ref = _expected(f"factorial_{name}")
    means, design = _crossed(name)
    assert design.crossed and list(design.factors) == ref["factors"]
    ours, check = factorial_anova(means, design)
    assert list(ours) == list(ref["effects"])          # afex's order: main effects, then interactions
    for eff, r in ref["effects"].items():
        for k in FACTORIAL_KEYS + tuple(k for k in ("mauchly_W", "mauchly_p") if k in r):
            _close(ours[eff][k], r[k], f"{name} {eff} {k}")
        assert ("mauchly_W" in ours[eff]) == (r["ddof1"] > 1)
    assert check["max_rel_diff_F"] < 1e-8


def test_factorial_fixtures_exercise_the_corrections():
    # The 2 x 3 set must make the GG correction matter, and the 2 x 2 sets have epsilon 1.
    e = _expected("factorial_crossed_2x3")["effects"]
    assert e["fps"]["eps_gg"] < 0.6 and e["run:fps"]["eps_gg"] < 0.8 and e["fps"]["mauchly_p"] < 0.01
    assert all(r["eps_gg"] == 1 for r in _expected("factorial_paper_like")["effects"].values())
    assert len(_expected("factorial_crossed_2x2x2")["effects"]) == 7


def test_trial_level_pipeline_factorial_matches_afex():
    ref = _expected("factorial_trials_missing")
    res, _ = compute(FIX / "trials_missing", read_teams_csv(FIX / "teams.csv"))
    assert res["participants_anova"] == ref["participants"]
    assert res["factorial_design"]["crossed"] and list(res["factorial"]) == ["run", "kick", "run:kick"]
    for eff, r in ref["effects"].items():
        for k in FACTORIAL_KEYS:
            _close(res["factorial"][eff][k], r[k], f"trials_missing {eff} {k}")
