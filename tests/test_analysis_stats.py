"""analysis.stats: the ANOVAs' own implementation (one-way over k conditions, factorial over a
crossed design), the crossing's detection, cross-checks and summaries."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.stats import (StatisticsMismatch, _agree, anova_arrays, condition_features,
                            condition_summary, conditions_of, detect_crossing, factorial_anova,
                            factorial_arrays, mauchly, orthonormal_contrasts, participant_means,
                            posthoc, rm_anova)


def _frame(y: np.ndarray) -> pd.DataFrame:
    rows = [(f"p{i:02d}", c, float(y[i, j])) for i in range(y.shape[0])
            for j, c in enumerate(defaults.CONDITIONS)]
    d = pd.DataFrame(rows, columns=["participant", "condition", "mean_grade"])
    d["condition"] = pd.Categorical(d["condition"], categories=list(defaults.CONDITIONS))
    return d


def test_contrasts_are_orthonormal():
    c = orthonormal_contrasts(4)
    assert np.allclose(c @ c.T, np.eye(3)) and np.allclose(c.sum(axis=1), 0)


def test_vectorised_anova_equals_one_at_a_time():
    rng = np.random.default_rng(5)
    y = rng.normal(size=(7, 9, 4)) + np.array([0, 0.5, 0.2, 1.0])
    res = anova_arrays(y)
    for i in range(7):
        one = rm_anova(_frame(y[i]))
        assert res["F"][i] == pytest.approx(one["F"], rel=1e-12)
        assert res["eps_gg"][i] == pytest.approx(one["eps_gg"], rel=1e-10)
        assert res["p_gg"][i] == pytest.approx(one["p_gg"], rel=1e-9)


def test_two_levels_reduce_to_paired_t():
    rng = np.random.default_rng(1)
    y = rng.normal(size=(10, 2)) + [0, 0.6]
    t = sps.ttest_rel(y[:, 0], y[:, 1])
    r = anova_arrays(y)
    assert float(r["F"]) == pytest.approx(t.statistic ** 2) and float(r["p"]) == pytest.approx(t.pvalue)
    assert float(r["eps_gg"]) == 1.0


def test_mauchly_spherical_data_rarely_rejects():
    rng = np.random.default_rng(2)
    ps = [mauchly(rng.normal(size=(12, 4)))[2] for _ in range(400)]
    assert 0.01 < np.mean(np.array(ps) < 0.05) < 0.12


def test_incomplete_or_degenerate_input_is_a_clear_error():
    y = np.random.default_rng(0).normal(size=(5, 4))
    d = _frame(y).iloc[:-1]
    with pytest.raises(AnalysisError, match="lack a condition"):
        rm_anova(d)
    with pytest.raises(AnalysisError, match="at least 2 participants"):
        rm_anova(_frame(y[:1]))
    flat = np.arange(5)[:, None] + np.array([0.0, 1.0, 2.0, 3.0])
    with pytest.raises(AnalysisError, match="error variance is zero"):
        rm_anova(_frame(flat))


def test_agree_raises_on_mismatch():
    _agree("x", 1.0, 1.0 + 1e-12)
    with pytest.raises(StatisticsMismatch, match="F pingouin vs statsmodels"):
        _agree("F pingouin vs statsmodels", 3.28, 3.29)


def test_condition_summary():
    y = np.array([[1, 2, 3, 4], [3, 2, 5, 8], [2, 2, 4, 6.0]])
    s = condition_summary(_frame(y))
    assert s["both"]["mean"] == pytest.approx(6) and s["both"]["sd"] == pytest.approx(2)
    assert s["both"]["sem"] == pytest.approx(2 / np.sqrt(3))
    half = sps.t.ppf(0.975, 2) * 2 / np.sqrt(3)
    assert s["both"]["ci_low"] == pytest.approx(6 - half) and s["both"]["ci_high"] == pytest.approx(6 + half)


def test_fewer_participants_than_levels_has_no_mauchly():
    y = np.random.default_rng(4).normal(size=(3, 4)) + [0, 1, 2, 3]
    a = rm_anova(_frame(y))
    assert np.isnan(a["mauchly_W"]) and np.isnan(a["mauchly_p"]) and "undefined" in a["sphericity_note"]
    assert a["ddof2"] == 6 and 1 / 3 <= a["eps_gg"] <= 1
    assert rm_anova(_frame(np.vstack([y, y[:1] + 0.5])))["sphericity_note"] == ""


# --- any number of conditions; the factorial design and ANOVA ---------------------------------

def _named(y: np.ndarray, names: list[str]) -> pd.DataFrame:
    rows = [(f"p{i:02d}", c, float(y[i, j])) for i in range(y.shape[0]) for j, c in enumerate(names)]
    d = pd.DataFrame(rows, columns=["participant", "condition", "mean_grade"])
    d["condition"] = pd.Categorical(d["condition"], categories=names)
    return d


@pytest.mark.parametrize("names", [["slow", "fast"], ["none", "run", "both"], list("abcdef")])
def test_one_way_takes_any_number_of_conditions(names):
    k = len(names)
    y = np.random.default_rng(k).normal(size=(6, k)) + np.linspace(0, 1, k)
    a = rm_anova(_named(y, names))
    assert (a["ddof1"], a["ddof2"], a["k"]) == (k - 1, (k - 1) * 5, k)
    assert a["F"] == pytest.approx(float(anova_arrays(y)["F"]), rel=1e-10)
    ph = posthoc(_named(y, names))
    assert len(ph) == k * (k - 1) // 2
    assert list(condition_summary(_named(y, names))) == names
    if k == 2:   # two levels: the paired t-test, sphericity trivial
        t = sps.ttest_rel(y[:, 0], y[:, 1])
        assert a["F"] == pytest.approx(t.statistic ** 2) and a["eps_gg"] == 1 and a["mauchly_p"] == 1


def test_participant_means_keep_the_designs_conditions_and_order():
    t = pd.DataFrame({"participant": ["a"] * 4 + ["b"] * 4, "grade_mean": np.arange(8.0),
                      "condition": pd.Categorical(["top", "corner"] * 4, categories=["top", "corner", "wide"])})
    m = participant_means(t)
    assert list(m["condition"].cat.categories) == ["top", "corner", "wide"]
    assert m.loc[(m["participant"] == "a") & (m["condition"] == "wide"), "n_trials"].item() == 0
    assert conditions_of(pd.Series(["run", "none"])) == ["none", "run"]


def test_paper_conditions_are_the_2x2():
    d = detect_crossing(*condition_features(list(defaults.CONDITIONS)))
    assert d.crossed and d.effects == ["run", "kick", "run:kick"]
    assert d.cells["both"] == {"run": "on", "kick": "on"} and "paper" in d.features_from


def test_three_conditions_or_one_factor_are_no_crossing():
    three = {c: defaults.CONDITION_FEATURES[c] for c in ("none", "run", "both")}
    d = detect_crossing(three)
    assert not d.crossed and "3 conditions" in d.reason and d.effects == []
    two = detect_crossing({"a": {"fps": 7}, "b": {"fps": 20}, "c": {"fps": 7}, "d": {"fps": 20}})
    assert not two.crossed and "only fps differs" in two.reason
    with pytest.raises(AnalysisError, match="no factorial analysis: 3 conditions"):
        factorial_anova(_named(np.zeros((3, 3)), ["none", "run", "both"]), d)


def test_incomplete_or_repeated_combinations_are_no_crossing():
    f = dict(defaults.CONDITION_FEATURES)
    f["both"] = {"run": True, "kick": True, "camera": "top"}
    d = detect_crossing({c: {"camera": "corner", **v} if c != "both" else v for c, v in f.items()})
    assert not d.crossed and "would need 8 conditions" in d.reason and "cover 4" in d.reason
    rep = {"a": {"run": False, "kick": False}, "b": {"run": True, "kick": False},
           "c": {"run": False, "kick": True}, "d": {"run": True, "kick": True},
           "e": {"run": True, "kick": True}}
    d = detect_crossing(rep)
    assert not d.crossed and "same combination: d, e" in d.reason
    assert not detect_crossing({}, "nothing known").crossed


def test_features_that_change_together_are_one_factor():
    st = {"conditions": [{"name": "top_none", "camera": "top", "run": False, "kick": False, "fps": 20},
                         {"name": "top_both", "camera": "top", "run": True, "kick": True, "fps": 20},
                         {"name": "corner_none", "camera": "corner", "run": False, "kick": False, "fps": 20},
                         {"name": "corner_both", "camera": "corner", "run": True, "kick": True, "fps": 20}]}
    names = [c["name"] for c in st["conditions"]]
    d = detect_crossing(*condition_features(names, st, "session.json"))
    assert d.crossed and d.factors == {"run+kick": ["off", "on"], "camera": ["top", "corner"]}
    assert d.aliases["run+kick"] == ["run", "kick"] and d.constant == {"fps": 20}
    assert d.effects == ["run+kick", "camera", "run+kick:camera"] and d.features_from == "session.json"
    y = np.random.default_rng(3).normal(size=(6, 4)) + [0, 1, 0.2, 0.5]
    eff, check = factorial_anova(_named(y, names), d)
    # the camera main effect is the paired t-test of the two cameras' means
    cam = sps.ttest_rel(y[:, :2].mean(axis=1), y[:, 2:].mean(axis=1))
    assert eff["camera"]["F"] == pytest.approx(cam.statistic ** 2) and eff["camera"]["p_unc"] == pytest.approx(cam.pvalue)
    assert check["max_rel_diff_F"] < 1e-8 and set(check["pingouin_F"]) == set(eff)


def test_study_features_must_cover_the_data():
    with pytest.raises(AnalysisError, match=r"s\.json: condition\(s\) kick of the data are not in"):
        condition_features(["none", "kick"], {"conditions": [{"name": "none", "run": False}]}, "s.json")
    with pytest.raises(AnalysisError, match="no 'conditions' list"):
        condition_features(["none"], {"name": "x"}, "s.json")
    assert condition_features(["fast", "slow"]) == ({}, "no study and not the paper's condition names")


def test_factorial_error_terms_and_ges():
    # each effect's own error term; ges over every error term plus the participants (afex's)
    y = np.random.default_rng(9).normal(size=(8, 2, 3))
    r = factorial_arrays(y)
    yf = y.reshape(8, -1)
    total = ((yf - yf.mean()) ** 2).sum()
    parts = r.pop("_subjects")["ss"] + sum(v["ss_effect"] + v["ss_error"] for v in r.values())
    assert parts == pytest.approx(total)                       # the sums of squares partition
    assert (r["0"]["df1"], r["1"]["df1"], r["0:1"]["df1"]) == (1, 2, 2) and r["1"]["df2"] == 14
    assert r["0"]["eps_gg"] == 1 and 0.5 <= r["1"]["eps_gg"] <= 1
    flat = np.arange(8.0)[:, None, None] + np.array([[0.0, 1.0], [2.0, 3.0]])
    with pytest.raises(AnalysisError, match="error variance is zero for run, kick, run:kick"):
        factorial_anova(_named(flat.reshape(8, 4), list(defaults.CONDITIONS)),
                        detect_crossing(defaults.CONDITION_FEATURES))


def test_docstring_examples():
    import doctest

    import analysis.stats

    res = doctest.testmod(analysis.stats)
    assert res.attempted >= 10 and res.failed == 0
