"""Reading and checking trials.csv files and ranks (analysis.load, analysis.checks)."""
from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from analysis.checks import check_completeness
from analysis.errors import AnalysisError
from analysis.load import load_trials, read_ranks, read_stimulus_set, read_teams_csv
from analysis.simulate import simulate_sessions

from conftest import TEAMS


@pytest.fixture()
def data(tmp_path, teams) -> Path:
    d = tmp_path / "data"
    simulate_sessions(d, 3, read_teams_csv(teams), seed=3)
    return d


def _edit(path: Path, fn) -> None:
    t = pd.read_csv(path, dtype=str, keep_default_na=False)
    fn(t)
    t.to_csv(path, index=False)


def _main_index(path: Path, k: int = 0) -> int:
    t = pd.read_csv(path)
    return int(t.index[t["phase"] == "main"][k])


def test_loads_main_trials_and_drops_practice(data, teams):
    td = load_trials(data, read_teams_csv(teams))
    assert len(td.trials) == 3 * 48
    assert td.n_practice == 3 * 10
    assert set(td.trials["phase"]) == {"main"}
    assert (td.trials["grade_mean"] == (td.trials["grade_a"] + td.trials["grade_b"]) / 2).all()
    # rank 1 = best has the largest skill
    r = td.trials.iloc[0]
    assert r["skill_a"] == 5 - r["rank_a"]
    assert len(td.files) == 3 and all(len(f["sha256"]) == 64 for f in td.files)


@pytest.mark.parametrize("column,value,expect", [
    ("condition", "slow", "unknown condition 'slow'"),
    ("team_b", "Nobody", "team_b 'Nobody' is not a team"),
    ("grade_a", "13", "grade_a = '13'; expected a whole number from 0 to 12"),
    ("grade_a", "6.5", "grade_a = '6.5'; expected a whole number from 0 to 12"),
    ("grade_b", "-1", "grade_b = '-1'"),
    ("grade_b", "x", "grade_b = 'x'"),
    ("choice", "C", "choice 'C'"),
    ("phase", "warmup", "phase 'warmup'"),
])
def test_bad_values_name_file_and_line(data, teams, column, value, expect):
    p = data / "sim02" / "trials.csv"
    i = _main_index(p, 5)

    def bad(t):
        t.loc[i, column] = value
    _edit(p, bad)
    with pytest.raises(AnalysisError) as e:
        load_trials(data, read_teams_csv(teams))
    msg = str(e.value)
    assert str(p) in msg and f"line {i + 2}" in msg and expect in msg


def test_duplicated_trial_is_an_error(data, teams):
    p = data / "sim01" / "trials.csv"
    t = pd.read_csv(p)
    i = _main_index(p, 2)
    pd.concat([t, t.iloc[[i]]], ignore_index=True).to_csv(p, index=False)
    with pytest.raises(AnalysisError, match=rf"line {len(t) + 2}: duplicated trial number .* already on line {i + 2}"):
        load_trials(data, read_teams_csv(teams))


def test_duplicated_sequence_condition_is_an_error(data, teams):
    p = data / "sim01" / "trials.csv"
    a, b = _main_index(p, 0), _main_index(p, 1)

    def dup(t):
        t.loc[b, ["sequence_id", "condition", "team_a", "team_b"]] = \
            t.loc[a, ["sequence_id", "condition", "team_a", "team_b"]].to_numpy()
    _edit(p, dup)
    with pytest.raises(AnalysisError, match="duplicated sequence and condition"):
        load_trials(data, read_teams_csv(teams))


def test_missing_column_and_empty_file(data, teams):
    p = data / "sim03" / "trials.csv"
    pd.read_csv(p).drop(columns="grade_b").to_csv(p, index=False)
    with pytest.raises(AnalysisError, match=r"sim03.*missing column\(s\) grade_b"):
        load_trials(data, read_teams_csv(teams))
    p.write_text("")
    with pytest.raises(AnalysisError, match="the file is empty"):
        load_trials(data, read_teams_csv(teams))


def test_sequence_with_inconsistent_teams(data, teams):
    p = data / "sim03" / "trials.csv"
    i = _main_index(p, 0)

    def swap(t):
        t.loc[i, ["team_a", "team_b"]] = t.loc[i, ["team_b", "team_a"]].to_numpy()
    _edit(p, swap)
    with pytest.raises(AnalysisError, match=f"line {i + 2}: sequence .* shows"):
        load_trials(data, read_teams_csv(teams))


def test_exclude(data, teams):
    td = load_trials(data, read_teams_csv(teams), exclude=["sim02"])
    assert sorted(td.trials["participant"].unique()) == ["sim01", "sim03"]
    assert "sim02" in td.excluded
    with pytest.raises(AnalysisError, match="--exclude nobody: no such participant"):
        load_trials(data, read_teams_csv(teams), exclude=["nobody"])


def test_no_data(tmp_path, teams):
    with pytest.raises(AnalysisError, match="no participant data found"):
        load_trials(tmp_path, read_teams_csv(teams))
    with pytest.raises(AnalysisError, match="data directory not found"):
        load_trials(tmp_path / "nope", read_teams_csv(teams))


def test_completeness_lists_missing_trials_and_cells(data, teams):
    p = data / "sim02" / "trials.csv"
    t = pd.read_csv(p)
    t = t[~((t["phase"] == "main") & (t["condition"] == "run"))]
    t.to_csv(p, index=False)
    td = load_trials(data, read_teams_csv(teams))
    comp = check_completeness(td.trials)
    assert comp.complete == ["sim01", "sim03"]
    why = comp.incomplete["sim02"]
    assert "36 of 48" in why and "no trial in condition(s) run" in why


def test_ranks_from_teams_csv(teams, tmp_path):
    r = read_teams_csv(teams)
    assert r.rank_of() == {"Sopra1": 1, "Sopra3": 2, "Sopra4": 3, "Krislet": 4}
    assert r.skill_of()["Sopra1"] == 4.0
    bad = tmp_path / "bad.csv"
    bad.write_text("team,rank\nA,1\nB,zwei\n")
    with pytest.raises(AnalysisError, match="team 'B' has rank 'zwei'"):
        read_teams_csv(bad)
    bad.write_text("name,rank\nA,1\n")
    with pytest.raises(AnalysisError, match="missing column"):
        read_teams_csv(bad)
    with pytest.raises(AnalysisError, match="exactly one of"):
        read_ranks()


def _manifest(d: Path) -> Path:
    d.mkdir()
    teams = [{"team": t, "rank": r, "games": 3, "wins": 3 - r + 1, "draws": 0, "losses": r - 1,
              "goals_for": gf, "goals_against": ga, "points": 3 * (4 - r)}
             for t, r, gf, ga in [("Alpha", 1, 9, 1), ("Beta", 2, 5, 3), ("Gamma", 3, 2, 6)]]
    seqs = []
    k = 0
    for att in ("Alpha", "Beta", "Gamma"):
        for dfd in ("Alpha", "Beta", "Gamma"):
            if att != dfd:
                k += 1
                seqs.append({"sequence_id": f"s{k:02d}", "log": "g.rcg.gz", "start_cycle": 100 * k,
                             "end_cycle": 100 * k + 200, "attacker": att, "defender": dfd,
                             "attacker_side": "l", "attacker_rank": 0, "defender_rank": 0,
                             "ends_in_goal": False, "goal_cycle": -1, "ball_progress_m": 20.0})
    (d / "manifest.json").write_text(json.dumps({"format": "vrc-stimulus-set", "format_version": 1,
                                                 "teams": teams, "sequences": seqs, "clips": []}))
    return d


def test_ranks_and_sequences_from_manifest(tmp_path):
    d = _manifest(tmp_path / "set")
    r = read_stimulus_set(d)
    assert r.rank_of() == {"Alpha": 1, "Beta": 2, "Gamma": 3}
    assert len(r.sequences) == 6
    data = tmp_path / "data"
    simulate_sessions(data, 2, r, seed=1)
    t = pd.read_csv(data / "sim01" / "trials.csv")
    # team A = the defender, team B = the attacker, as in the manifest
    s = r.sequences.set_index("sequence_id")
    for row in t.itertuples():
        assert (row.team_a, row.team_b) == (s.loc[row.sequence_id, "defender"], s.loc[row.sequence_id, "attacker"])
    td = load_trials(data, r)
    assert len(td.trials) == 2 * 24
    # a data row whose teams disagree with the manifest is an error naming both
    p = data / "sim02" / "trials.csv"
    i = _main_index(p, 0)

    def swap(t):
        t.loc[i, ["team_a", "team_b"]] = t.loc[i, ["team_b", "team_a"]].to_numpy()
    _edit(p, swap)
    with pytest.raises(AnalysisError, match=f"line {i + 2}: sequence .* says defender"):
        load_trials(data, r)


def test_manifest_errors(tmp_path):
    with pytest.raises(AnalysisError, match="manifest.json: not found"):
        read_stimulus_set(tmp_path)
    (tmp_path / "manifest.json").write_text("{nope")
    with pytest.raises(AnalysisError, match="not valid JSON"):
        read_stimulus_set(tmp_path)
    (tmp_path / "manifest.json").write_text('{"teams": []}')
    with pytest.raises(AnalysisError, match="no 'teams' list"):
        read_stimulus_set(tmp_path)


def test_recorded_ranks_that_differ_are_noted(data, teams, tmp_path):
    other = tmp_path / "other.csv"
    other.write_text("team,rank\nSopra1,4\nSopra3,2\nSopra4,3\nKrislet,1\n")
    td = load_trials(data, read_teams_csv(other))
    assert any("differ from" in n and str(other) in n for n in td.notes)
    notes = load_trials(data, read_teams_csv(teams)).notes
    assert not any("differ from" in n for n in notes)
    assert "simulated observers (column simulated = 1), not people: sim01, sim02, sim03" in notes


def test_row_cut_short_is_named(data, teams):
    p = data / "sim01" / "trials.csv"
    text = p.read_text()
    p.write_text(text + "sim01,1,59,main,s03,ki")     # a crash in the middle of writing a row
    n = text.count("\n") + 1
    with pytest.raises(AnalysisError, match=rf"line {n}: 6 fields, the header has \d+ .*cut short"):
        load_trials(data, read_teams_csv(teams))


def test_utf8_bom_is_accepted(data, teams):
    p = data / "sim01" / "trials.csv"
    p.write_bytes(b"\xef\xbb\xbf" + p.read_bytes())
    assert len(load_trials(data, read_teams_csv(teams)).trials) == 3 * 48


def test_participant_with_practice_only_is_listed(data, teams):
    p = data / "sim03" / "trials.csv"
    t = pd.read_csv(p)
    t[t["phase"] == "practice"].to_csv(p, index=False)    # aborted after the practice
    td = load_trials(data, read_teams_csv(teams))
    assert td.participants == ["sim01", "sim02", "sim03"]
    comp = check_completeness(td.trials, participants=td.participants)
    assert comp.complete == ["sim01", "sim02"]
    assert comp.incomplete["sim03"].startswith("0 of 48 main trials")


def test_escaped_text_cells_read_back(data, teams, tmp_path):
    """Text cells escaped against formula injection ('=..., issue 27) read back as written;
    an older, unescaped file loads as before; the analysis' CSV tables escape them again."""
    p = data / "sim01" / "trials.csv"
    t = pd.read_csv(p, dtype=str, keep_default_na=False)
    t["session"] = "'=1+2"                              # as experiment.store writes "=1+2"
    t["device_choice"] = "'@mouse"
    t.to_csv(p, index=False)
    q = data / "sim02" / "trials.csv"
    t2 = pd.read_csv(q, dtype=str, keep_default_na=False)
    t2["session"] = "-old"                               # an older file: unescaped
    t2.to_csv(q, index=False)
    td = load_trials(data, read_teams_csv(teams))
    by = td.trials.groupby("participant")
    assert set(by.get_group("sim01")["session"]) == {"=1+2"}
    assert set(by.get_group("sim01")["device_choice"]) == {"@mouse"}
    assert set(by.get_group("sim02")["session"]) == {"-old"}
    from analysis.load import escape_text
    out = escape_text(pd.DataFrame({"s": ["=1+2", "-old", "-0.5", "plain"], "x": [-1.5, 2, 3, 4]}))
    assert out["s"].tolist() == ["'=1+2", "'-old", "-0.5", "plain"]
    assert out["x"].tolist() == [-1.5, 2, 3, 4]
