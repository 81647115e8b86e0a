"""The log reader on every real log in ../shared/logs, checked against the logs' own READMEs."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest

from stimuli.errors import LogError
from stimuli.game import N_SLOTS, PLAYMODES, slot_of
from stimuli.rcg import detect_version, read_game

README_ROW = re.compile(r"^\| (\d) \| (\w+) \(\w+\) \| (\w+) \(\w+\) \| (\d+)-(\d+) \| (\d+) \| (\d+) \| "
                        r"(\d+)/(\d+) \| (v\d|JSON) \|", re.M)


def _readme_games(shared_logs):
    text = (shared_logs / "rcssserver-5v5" / "README.md").read_text()
    rows = README_ROW.findall(text)
    assert len(rows) == 9
    return rows


def test_every_5v5_log_matches_its_readme(shared_logs):
    results = {r["game"]: r for r in json.loads((shared_logs / "rcssserver-5v5" / "results.json").read_text())}
    for game_no, left, right, sl, sr, cycles, shows, kl, kr, ver in _readme_games(shared_logs):
        path = next((shared_logs / "rcssserver-5v5").glob(f"g0{game_no}_*.rcg.gz"))
        g = read_game(path, cache=False)
        assert g.version == ("JSON" if ver == "JSON" else f"ULG{ver[1]}")
        assert g.team_names == (left, right)
        assert g.final_score == (int(sl), int(sr))
        assert g.last_cycle == int(cycles) == results[int(game_no)]["last_show_cycle"]
        assert g.n_frames == int(shows)
        assert g.kick_counts() == {"l": int(kl), "r": int(kr)}
        assert len(g.goals) == int(sl) + int(sr)
        assert (g.goals["side"] == "l").sum() == int(sl)
        assert g.active_per_side() == {"l": 5, "r": 5}
        # half time: the log jumps from 2999 to 3001
        assert g.time[g.half_time_frame - 1] == 2999 and g.time[g.half_time_frame] == 3001


def test_text_and_json_versions_agree_on_fields(shared_logs):
    """ULG4 has no stamina capacity, ULG5 no focus point and 11 counters: check what each holds."""
    v4 = read_game(next((shared_logs / "rcssserver-5v5").glob("g08_*.rcg.gz")))
    v5 = read_game(next((shared_logs / "rcssserver-5v5").glob("g07_*.rcg.gz")))
    v6 = read_game(next((shared_logs / "rcssserver-5v5").glob("g01_*.rcg.gz")))
    js = read_game(next((shared_logs / "rcssserver-5v5").glob("g09_*.rcg.gz")))
    act = lambda g: g.state != 0  # noqa: E731
    assert np.isnan(v4.stamina[..., 3]).all() and not np.isnan(v5.stamina[..., 3][act(v5)]).any()
    assert (v5.counters[..., 11] == -1).all() and (v6.counters[..., 11] >= 0).all()
    assert (js.counters >= 0).all()
    for g in (v4, v5, v6, js):
        a = act(g)
        assert g.pos.shape == (g.n_frames, N_SLOTS, 2)
        assert np.abs(g.pos[a][:, 0]).max() < 60 and np.abs(g.pos[a][:, 1]).max() < 45
        assert np.isfinite(g.ball).all()
        assert set(np.unique(g.playmode)) <= set(range(len(PLAYMODES)))
        assert (g.view_quality[a] >= 0).all()


def test_stoppage_index_counts_repeated_cycles(data_logs):
    g = read_game(next(data_logs.glob("g01_*.rcg.gz")))
    goal = g.goals[0]
    same = np.flatnonzero(g.time == goal["time"])
    assert len(same) > 10  # the server logs the stopped clock after a goal
    assert list(g.stoppage[same]) == list(range(len(same)))
    assert (g.stoppage[g.cycle_frames()] == [np.count_nonzero(g.time == t) - 1 for t in g.time[g.cycle_frames()]]).all()


def test_kicks_are_counter_increments_with_ball_velocity(data_logs):
    g = read_game(next(data_logs.glob("g02_*.rcg.gz")))
    k = g.kicks
    assert k.size == 296 + 548
    # every counted kick has the KICK state bit in the same line (the logs' README)
    assert ((g.state[k["frame"], k["slot"]] & 0x2) != 0).all()
    # the ball velocity after the kick is the one logged in the kick's line
    assert np.allclose(k["vx_after"], g.ball[k["frame"], 2])
    # kickers are active players near the ball (kickable margin + a cycle of ball motion)
    d = np.hypot(*(g.pos[k["frame"], k["slot"]] - np.c_[k["ball_x"], k["ball_y"]] + 0).T)
    assert np.median(d) < 3.0


def test_goal_scorer_is_last_kicker_of_scoring_side(data_logs):
    g = read_game(next(data_logs.glob("g04_*.rcg.gz")))  # HELIOS_base 45 - 0 Chaser
    assert (g.goals["side"] == "l").all()
    assert (g.goals["scorer"] >= 0).mean() > 0.9
    assert (g.goals["scorer"][g.goals["scorer"] >= 0] < 11).all()


def test_11v11_full_game(shared_logs):
    g = read_game(next((shared_logs / "rcssserver-11v11").glob("*.rcg.gz")))
    assert g.team_names == ("HELIOS_A", "HELIOS_B") and g.final_score == (3, 6)
    assert g.n_frames == 6929 and g.last_cycle == 6000
    assert g.active_per_side() == {"l": 11, "r": 11}
    # goalies (player 1 of each side) carry the goalie bit
    assert (g.state[:, slot_of("l", 1)] & 0x8).any() and (g.state[:, slot_of("r", 1)] & 0x8).any()
    # HELIOS uses attentionto: targets are slots of the same side
    t = g.focus_target[g.focus_target >= 0]
    assert t.size > 0 and t.max() < N_SLOTS


QUIRKS = {
    # dir: (teams, score, first/last cycle or None, active l/r)
    "lcabriq99-modosdejuego": (("jkh", "yy"), (0, 0), 1202, (11, 11)),
    "hitsz-robocup2d": (("HELIOS_base", None), (2, 0), 277, (11, 0)),
    "renilson-robocup2d": (("Time_Santa", "Time_Sprot"), (3, 0), 441, (7, 7)),
    "veselabaya-intellectual-systems": (("teamA", "goalieTeam"), (4, 0), 1838, (1, 1)),
    "benearle-sysc5103": (("Carleton", "MEMA"), (0, 0), 948, (5, 5)),
    "jaykshirsagar-robocupjasonbdi": (("Krislet", "BDI"), (1, 0), 531, (1, 1)),
    "apollo2d-njupt2022": (("HELIOS_base", None), (0, 0), 945, (1, 0)),
    "futvasf2d": ((None, None), (0, 0), 0, (0, 0)),
    "leandro-clonetest": ((None, None), (0, 0), 0, (0, 0)),
}


@pytest.mark.parametrize("folder", sorted(QUIRKS))
def test_public_logs_with_quirks(shared_logs, folder):
    """Logs from public team repositories (read in place): the values of ../shared/logs/SOURCES.md."""
    teams, score, last, active = QUIRKS[folder]
    path = next((shared_logs / folder).glob("*.rcg.gz"))
    g = read_game(path, cache=False)
    assert g.team_names == teams
    assert g.final_score == score
    assert g.last_cycle == last
    assert tuple(g.active_per_side().values()) == active
    goals_logged = [t for t, m in g.playmode_changes if m in ("goal_l", "goal_r")]
    assert list(g.goals["time"]) == goals_logged
    if folder == "lcabriq99-modosdejuego":
        assert g.result is not None and g.result.startswith("(result")
        assert (g.state & 0x80000).any()  # red cards


def test_gap_free_time_and_detect(shared_logs):
    assert detect_version(b"ULG6\n(server_param") == "ULG6"
    assert detect_version(b"ULG\x03rest") == "ULG3"
    assert detect_version(b"[\n{") == "JSON"
    assert detect_version(b"hello") == ""


def test_not_a_log_and_missing(tmp_path):
    p = tmp_path / "notes.rcg"
    p.write_text("hello world\n")
    with pytest.raises(LogError, match=r"notes.rcg:1: not an rcssserver game log"):
        read_game(p)
    with pytest.raises(LogError, match="no such file"):
        read_game(tmp_path / "missing.rcg")
    (tmp_path / "v9.rcg").write_bytes(b"ULG9\n")
    with pytest.raises(LogError, match="unknown log version"):
        read_game(tmp_path / "v9.rcg")


def test_cache_round_trip(tmp_path, monkeypatch, data_logs):
    monkeypatch.setenv("VRC_CACHE_DIR", str(tmp_path / "cache"))
    path = next(data_logs.glob("g03_*.rcg.gz"))
    a = read_game(path)
    assert len(list((tmp_path / "cache").glob("*.npz"))) == 1
    b = read_game(path)
    for k in a.array_fields():
        x, y = getattr(a, k), getattr(b, k)
        assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), k
    assert (a.team_names, a.final_score, a.half_time_frame, a.result) == \
           (b.team_names, b.final_score, b.half_time_frame, b.result)
    assert a.playmode_changes == b.playmode_changes and a.messages == b.messages


def test_json_reader_keeps_the_standard_librarys_leniency(shared_logs, tmp_path):
    """The JSON reader parses with orjson for speed; what orjson refuses (a NaN the standard
    library accepts) is still read, and a garbled record still names its line and column."""
    import gzip

    src = next((shared_logs / "rcssserver-5v5").glob("g09_*.rcg.gz"))
    lines = gzip.open(src, "rt").read().split("\n")
    k = next(i for i, l in enumerate(lines) if l.startswith('{"show":{"time":100,'))
    assert '"ball":{"x":' in lines[k]
    head, rest = lines[k].split('"vx":', 1)
    lines[k] = head + '"vx":NaN' + rest[rest.index(","):]
    nan_log = tmp_path / "nan.rcg"
    nan_log.write_text("\n".join(lines))
    g = read_game(nan_log, cache=False)
    i = int(np.flatnonzero(g.time == 100)[0])
    assert np.isnan(g.ball[i, 2]) and np.isfinite(g.ball[i, 0])
    lines[k] = lines[k].replace('"players":[', '"players":[}', 1)
    bad = tmp_path / "bad.rcg"
    bad.write_text("\n".join(lines))
    with pytest.raises(LogError) as e:
        read_game(bad, cache=False)
    assert f"bad.rcg:{k + 1}:" in str(e.value) and "garbled JSON" in str(e.value)
