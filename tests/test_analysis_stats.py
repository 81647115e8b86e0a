"""analysis.stats: the ANOVA's own implementation, cross-checks and summaries."""
from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.stats import (StatisticsMismatch, _agree, anova_arrays, condition_summary, mauchly,
                            orthonormal_contrasts, rm_anova)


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
