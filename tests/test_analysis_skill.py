"""analysis.skill: correlation, repeated-measures correlation, rank agreement (hand-made trials)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.skill import correlation, grades_long, rank_agreement, rm_correlation, team_condition_means


def _trials(rows):
    t = pd.DataFrame(rows, columns=["participant", "trial", "team_a", "team_b", "rank_a", "rank_b",
                                    "grade_a", "grade_b", "choice"])
    t["sequence_id"] = "s" + t["trial"].astype(str)
    t["condition"] = "none"
    t["skill_a"] = 5.0 - t["rank_a"]
    t["skill_b"] = 5.0 - t["rank_b"]
    return t


def test_rank_agreement_counts_ties_separately():
    t = _trials([
        ("p1", 1, "X", "Y", 1, 2, 8, 5, "A"),   # better (A) higher, choice right
        ("p1", 2, "Y", "X", 2, 1, 6, 6, "B"),   # tie, choice names the better (B)
        ("p1", 3, "Z", "X", 3, 1, 7, 4, "A"),   # worse higher, choice wrong
        ("p2", 1, "X", "Y", 1, 2, 9, 3, "A"),   # better higher
        ("p2", 2, "X", "W", 1, 1, 5, 4, "A"),   # same rank: left out of the shares
    ])
    a = rank_agreement(t)
    assert a["n_trials"] == 4 and a["n_same_rank_trials"] == 1
    assert a["higher_ranked_higher_grade"] == 0.5 and a["ties"] == 0.25
    assert a["lower_ranked_higher_grade"] == 0.25 and a["higher_among_untied"] == pytest.approx(2 / 3)
    assert a["choice_agrees_with_rank"] == 0.75
    # the choice agreed with the grades in every untied trial (4 of them, same-rank one included)
    assert a["choice_agrees_with_grades"] == 1.0 and a["n_untied_for_choice_vs_grades"] == 4
    per = {p["participant"]: p for p in a["per_participant"]}
    assert per["p1"]["n"] == 3 and per["p2"]["higher_ranked_higher_grade"] == 1.0
    lo, hi = a["higher_ci95"]
    assert lo < 0.5 < hi


def test_correlations():
    rng = np.random.default_rng(3)
    rows = []
    for p in range(6):
        off = rng.normal(0, 2)
        for k in range(12):
            ra, rb = rng.choice([1, 2, 3, 4], 2, replace=False)
            ga = np.clip(round(6 + off + (2.5 - ra) + rng.normal()), 0, 12)
            gb = np.clip(round(6 + off + (2.5 - rb) + rng.normal()), 0, 12)
            rows.append((f"p{p}", k, f"T{ra}", f"T{rb}", ra, rb, ga, gb, "A" if ga >= gb else "B"))
    t = _trials(rows)
    long = grades_long(t)
    assert len(long) == 2 * len(t)
    c = correlation(long)
    assert c["n"] == 144 and c["r"] == pytest.approx(np.corrcoef(long["skill"], long["grade"])[0, 1])
    assert c["ci_low"] < c["r"] < c["ci_high"]
    rc = rm_correlation(long)
    assert rc["dof"] == 144 - 6 - 1
    # observer offsets are large: removing them (rm_corr) must give the stronger association
    assert rc["r"] > c["r"] > 0
    # rm_corr equals the correlation of the within-observer centred values
    cx = long["skill"] - long.groupby("participant")["skill"].transform("mean")
    cy = long["grade"] - long.groupby("participant")["grade"].transform("mean")
    assert rc["r"] == pytest.approx(np.corrcoef(cx, cy)[0, 1])
    tc = team_condition_means(t)
    assert set(tc["team"]) == {"T1", "T2", "T3", "T4"} and (tc["n_participants"] == 6).all()


def test_degenerate_correlation_is_nan_not_a_crash():
    t = _trials([("p1", 1, "X", "Y", 1, 2, 5, 5, "A"), ("p1", 2, "Y", "X", 2, 1, 5, 5, "B")])
    c = correlation(grades_long(t))
    assert math.isnan(c["r"])


def test_rm_corr_ci_unrounded_matches_pingouin_and_rmcorr():
    import pingouin as pg

    df = pg.read_dataset("rm_corr").rename(columns={"pH": "skill", "PacO2": "grade", "Subject": "participant"})
    rc = rm_correlation(df)
    # the values of R's rmcorr quoted in pingouin's documentation
    assert rc["r"] == pytest.approx(-0.50677, abs=1e-5) and rc["dof"] == 38
    assert round(rc["ci_low"], 2) == -0.71 and round(rc["ci_high"], 2) == -0.23


def test_rm_corr_needs_three_observers():
    import pandas as pd

    from analysis.skill import rm_correlation

    long = pd.DataFrame({"participant": ["a"] * 4 + ["b"] * 4, "skill": [1, 2, 3, 4] * 2,
                         "grade": [2, 4, 5, 9, 1, 3, 6, 8]})
    res = rm_correlation(long)
    assert res["r"] != res["r"] and "at least 3" in res["note"]
