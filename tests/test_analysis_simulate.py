"""Simulated observers (analysis.simulate, vrc simulate)."""
from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from analysis import defaults
from analysis.errors import AnalysisError
from analysis.load import read_teams_csv
from analysis.simulate import ObserverModel, design, paper_effect, resolve_effect, simulate_sessions
from vrc.cli import main

TEAMS = "team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n"


@pytest.fixture()
def teams(tmp_path):
    p = tmp_path / "teams.csv"
    p.write_text(TEAMS)
    return p


def test_writes_the_trials_format(tmp_path, teams):
    rc = main(["simulate", str(tmp_path / "d"), "--participants", "3", "--teams", str(teams), "--seed", "5"])
    assert rc == 0
    files = sorted((tmp_path / "d").glob("*/trials.csv"))
    assert [f.parent.name for f in files] == ["sim01", "sim02", "sim03"]
    t = pd.read_csv(files[0])
    assert set(defaults.REQUIRED_COLUMNS) <= set(t.columns)
    assert (t["phase"] == "practice").sum() == 10 and (t["phase"] == "main").sum() == 48
    assert list(t["phase"][:10]) == ["practice"] * 10          # practice first
    assert list(t["trial"]) == list(range(1, 59))
    main_t = t[t["phase"] == "main"]
    assert not main_t.duplicated(["sequence_id", "condition"]).any()
    assert main_t.groupby("sequence_id").size().eq(4).all() and main_t["sequence_id"].nunique() == 12
    assert set(main_t["condition"]) == set(defaults.CONDITIONS)
    assert t["grade_a"].between(0, 12).all() and t["grade_b"].between(0, 12).all()
    assert (t["grade_a"] == t["grade_a"].round()).all()
    # the forced choice is consistent with the grades
    untied = t[t["grade_a"] != t["grade_b"]]
    assert ((untied["grade_a"] > untied["grade_b"]) == (untied["choice"] == "A")).all()
    # 12 ordered pairs: every team attacks every other once
    pairs = set(zip(main_t["team_a"], main_t["team_b"]))
    assert len(pairs) == 12 and all(a != b for a, b in pairs)
    meta = json.loads((files[0].parent / "session.json").read_text())
    assert meta["simulated"] and meta["seed"] == 5


def test_same_seed_same_data_and_never_overwrites(tmp_path, teams):
    r = read_teams_csv(teams)
    simulate_sessions(tmp_path / "a", 2, r, seed=9)
    simulate_sessions(tmp_path / "b", 2, r, seed=9)
    assert (tmp_path / "a/sim02/trials.csv").read_text() == (tmp_path / "b/sim02/trials.csv").read_text()
    with pytest.raises(AnalysisError, match="already exists"):
        simulate_sessions(tmp_path / "a", 2, r, seed=9)


def test_the_model_shows_its_effects(tmp_path, teams):
    r = read_teams_csv(teams)
    simulate_sessions(tmp_path / "d", 30, r, effect=2.0, seed=1)
    t = pd.concat(pd.read_csv(p) for p in (tmp_path / "d").glob("*/trials.csv"))
    t = t[t["phase"] == "main"]
    m = ((t["grade_a"] + t["grade_b"]) / 2).groupby(t["condition"]).mean()
    assert m["both"] - m["none"] == pytest.approx(2.0, abs=0.3)
    rank = r.rank_of()
    g = pd.concat([t[["team_a", "grade_a"]].set_axis(["team", "g"], axis=1),
                   t[["team_b", "grade_b"]].set_axis(["team", "g"], axis=1)]).groupby("team")["g"].mean()
    assert list(g.sort_values(ascending=False).index) == sorted(rank, key=rank.get)


def test_paper_effect_and_design(teams):
    m = ObserverModel()
    e = paper_effect(m)
    # lambda at N = 8 equals the paper's plug-in F * df1
    lam = 8 * float(((e * m.pattern_vector()) ** 2).sum()) / m.dv_error_var(12)
    assert lam == pytest.approx(3.28 * 3)
    assert resolve_effect("paper") == pytest.approx(e) and resolve_effect("0.4") == 0.4
    with pytest.raises(AnalysisError, match="--effect 'big'"):
        resolve_effect("big")
    d = design(read_teams_csv(teams))
    assert len(d) == 12 and list(d["sequence_id"][:2]) == ["s01", "s02"]
    assert np.isclose(m.pattern_vector().sum(), 0) and m.pattern_vector()[3] - m.pattern_vector()[0] == pytest.approx(1)


def test_columns_are_the_sessions(tmp_path, teams):
    from experiment.store import TRIAL_COLUMNS

    assert defaults.SESSION_TRIAL_COLUMNS == TRIAL_COLUMNS
    simulate_sessions(tmp_path / "d", 1, read_teams_csv(teams), seed=2)
    t = pd.read_csv(tmp_path / "d" / "sim01" / "trials.csv")
    assert tuple(t.columns) == TRIAL_COLUMNS
    assert list(t["phase_trial"]) == list(range(1, 11)) + list(range(1, 49))
    rank = read_teams_csv(teams).rank_of()
    assert (t["rank_a"] == t["team_a"].map(rank)).all() and (t["rank_b"] == t["team_b"].map(rank)).all()
    assert (pd.to_datetime(t["trial_end_utc"]) > pd.to_datetime(t["trial_start_utc"])).all()
