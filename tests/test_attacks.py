"""The attack detector and selector on the six real round-robin games in data/logs.

The rules are checked against the raw game arrays (times, goals, kick-offs, ball positions),
recomputed here without the detector's code.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stimuli.attacks import (SELECTION_COLUMNS, WINDOW_COLUMNS, AttackSettings, score_windows,
                             select_sequences)
from stimuli.attacks.windows import window_frames
from stimuli.errors import StimuliError
from stimuli.rcg import read_game
from stimuli.standings import standings

CYCLES = 200


@pytest.fixture(scope="module")
def games(data_logs):
    paths = sorted(Path(data_logs).glob("g0[1-6]_*.rcg.gz"))
    assert len(paths) == 6, paths
    return [read_game(p) for p in paths]


@pytest.fixture(scope="module")
def selection(games):
    return select_sequences(games, cycles=CYCLES)


def _by_log(games):
    return {Path(g.path).name: g for g in games}


def _cycle_ball(game, start, n):
    """Ball x, y per cycle (last frame of each cycle, the goal frame for a goal cycle)."""
    out = []
    goal_frame = {int(t): int(f) for t, f in zip(game.goals["time"], game.goals["frame"])}
    for c in range(start, start + n):
        frames = np.flatnonzero(game.time == c)
        assert frames.size, f"cycle {c} missing"
        f = goal_frame.get(c, int(frames[-1]))
        out.append(game.ball[f, :2].astype(float))
    return np.array(out)


def _largest_advance(xy, sign, max_step=3.5):
    """Largest advance of a ball track along ``sign`` * x, not counting the referee's
    relocations (steps longer than the ball can travel in a cycle); a plain loop."""
    pos, low, best = 0.0, 0.0, 0.0
    for a, b in zip(xy[:-1], xy[1:]):
        if np.hypot(*(b - a)) <= max_step:
            pos += sign * (b[0] - a[0])
        low = min(low, pos)
        best = max(best, pos - low)
    return best


def test_all_twelve_ordered_pairs_found(selection):
    t = selection.table
    assert list(t.columns) == SELECTION_COLUMNS
    assert len(t) == 12
    assert selection.warnings == []
    pairs = set(zip(t["attacker"], t["defender"]))
    teams = {"HELIOS_base", "Passer", "Zoner", "Chaser"}
    assert pairs == {(a, d) for a in teams for d in teams if a != d}
    assert list(t["sequence_id"]) == [f"s{i:02d}" for i in range(1, 13)]


def test_every_window_follows_the_rules(selection, games):
    logs = _by_log(games)
    for row in selection.table.itertuples(index=False):
        g = logs[row.log]
        start, end = int(row.start_cycle), int(row.end_cycle)
        assert end - start == CYCLES
        # continuous: every cycle has a show frame; never spans half time
        times = set(int(v) for v in g.time)
        assert all(c in times for c in range(start, end)), row.sequence_id
        assert not (start <= 3000 < end)
        # no kick-off after the first cycle, no goal before the last
        ko = g.kickoffs["time"]
        assert not ((ko > start) & (ko < end)).any(), row.sequence_id
        gt, gs = g.goals["time"], g.goals["side"]
        assert not ((gt >= start) & (gt < end - 1)).any(), row.sequence_id
        # attacker and defender are the log's teams on the right sides
        names = tuple(g.team_names)
        side = row.attacker_side
        assert row.attacker == names[0 if side == "l" else 1]
        assert row.defender == names[1 if side == "l" else 0]
        # a goal, if any, by the attacker in the last cycle
        at_end = gs[gt == end - 1]
        if row.ends_in_goal:
            assert row.goal_cycle == end - 1
            assert list(at_end) == [side], row.sequence_id
        else:
            assert row.goal_cycle == -1
            assert at_end.size == 0, row.sequence_id
        # the attacker moves the ball toward the defender's goal, more than the reverse
        sign = 1.0 if side == "l" else -1.0
        xy = _cycle_ball(g, start, CYCLES)
        forward, backward = _largest_advance(xy, sign), _largest_advance(xy, -sign)
        assert forward > backward, row.sequence_id
        assert forward >= 10.0
        assert row.ball_progress_m == pytest.approx(forward, abs=0.05)


def test_no_two_windows_overlap(selection):
    for _, grp in selection.table.groupby("log"):
        spans = sorted(zip(grp["start_cycle"], grp["end_cycle"]))
        for (s1, e1), (s2, e2) in zip(spans[:-1], spans[1:]):
            assert e1 <= s2


def test_goal_windows_are_preferred(selection, games):
    """A pair without a goal sequence has no usable goal window: each of the attacker's goals
    in that game has a reset or a gap in the cycles before it (or comes too early)."""
    logs = _by_log(games)
    assert selection.table["ends_in_goal"].sum() >= 6
    for row in selection.table[~selection.table["ends_in_goal"]].itertuples(index=False):
        g = logs[row.log]
        times = set(int(v) for v in g.time)
        for goal in g.goals[g.goals["side"] == row.attacker_side]:
            gc = int(goal["time"])
            s = gc - CYCLES + 1
            gap = any(c not in times for c in range(s, gc + 1))
            ko = g.kickoffs["time"]
            reset = ((ko > s) & (ko <= gc)).any() or \
                ((g.goals["time"] >= s) & (g.goals["time"] < gc)).any()
            assert gap or reset, (row.sequence_id, gc)


def test_weak_teams_get_their_best_attempt(selection, games):
    """Pairs where the attacker never scored (e.g. Chaser against HELIOS_base) still get an
    attempt: a window without a goal in which the ball advances toward the defender's goal."""
    goals = {}
    for g in games:
        (l, r), (gl, gr) = tuple(g.team_names), g.final_score
        goals[(l, r)], goals[(r, l)] = gl, gr
    never = [p for p, n in goals.items() if n == 0]
    assert len(never) >= 5
    t = selection.table.set_index(["attacker", "defender"])
    for pair in never:
        row = t.loc[pair]
        assert not row["ends_in_goal"]
        assert row["ball_progress_m"] >= 10.0
        assert row["depth_m"] > 0.0  # the advance ends in the defender's half


def test_ranks_come_from_the_standings(selection, games):
    table = standings(games)
    rank = dict(zip(table["team"], table["rank"]))
    pd.testing.assert_frame_equal(selection.standings, table)
    for row in selection.table.itertuples(index=False):
        assert row.attacker_rank == rank[row.attacker]
        assert row.defender_rank == rank[row.defender]
    assert rank["HELIOS_base"] == 1 and rank["Chaser"] == 4


def test_deterministic_and_order_independent(selection, games):
    again = select_sequences(list(reversed(games)), cycles=CYCLES)
    pd.testing.assert_frame_equal(again.table, selection.table)


def test_score_windows_validity(games):
    g = games[0]   # g01 Chaser-Zoner
    w = score_windows(g, CYCLES)
    assert list(w.columns) == WINDOW_COLUMNS
    starts = w["start_cycle"].to_numpy()
    # every window that would include the half-time jump is invalid
    crossing = (starts <= 2999) & (starts + CYCLES > 3000)
    assert crossing.any() and not w.loc[crossing, "valid"].any()
    # every window with a goal before its last cycle is invalid
    for gc in g.goals["time"]:
        inside = (starts <= gc) & (starts + CYCLES - 1 > gc)
        assert not w.loc[inside, "valid"].any()
    # exactly the windows ending in a goal cycle are goal windows (when valid)
    goal_rows = w[w["ends_in_goal"]]
    assert len(goal_rows) > 0
    for r in goal_rows.itertuples(index=False):
        assert r.goal_cycle == r.end_cycle - 1
        assert g.goals["side"][g.goals["time"] == r.goal_cycle][0] == r.attacker_side
    # candidates are valid and their progress is the larger one
    c = w[w["candidate"] & ~w["ends_in_goal"]]
    assert c["valid"].all()
    assert (c["ball_progress_m"] > c["counter_progress_m"]).all()
    assert (c["ball_progress_m"] >= AttackSettings().min_progress_m).all()


def test_other_window_lengths(games):
    sel = select_sequences(games[:2], cycles=100)
    assert len(sel.table) == 2 * 2  # 2 games, 4 teams, only the pairs that met
    assert (sel.table["end_cycle"] - sel.table["start_cycle"] == 100).all()
    for bad in (5, 0, -3, "abc", 12.5):
        with pytest.raises(StimuliError):
            select_sequences(games[:1], cycles=bad)


def test_pairs_that_never_met_are_warned(games):
    g01, g04 = games[0], games[3]   # Chaser-Zoner, HELIOS_base-Chaser
    sel = select_sequences([g01, g04], cycles=CYCLES)
    assert len(sel.table) == 4
    never = [w for w in sel.warnings if "never met" in w]
    assert len(never) == 2
    assert any(w.startswith("HELIOS_base -> Zoner") for w in never)
    assert any(w.startswith("Zoner -> HELIOS_base") for w in never)


def test_window_frames_use_the_goal_frame(games):
    g = games[0]
    goal = g.goals[0]
    gc = int(goal["time"])
    frames = window_frames(g, gc - 9, 10)
    assert frames[-1] == goal["frame"]
    assert list(g.time[frames]) == list(range(gc - 9, gc + 1))
    with pytest.raises(StimuliError, match="cycle 3000"):
        window_frames(g, 2990, 20)


def test_cli_select(tmp_path, data_logs, capsys):
    from vrc.cli import main

    logs = [str(p) for p in sorted(Path(data_logs).glob("g0[1-6]_*.rcg.gz"))]
    out = tmp_path / "sel.csv"
    assert main(["stimuli", "select", *logs, "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["sequences"]) == 12 and d["warnings"] == []
    csv = pd.read_csv(out)
    assert list(csv.columns) == SELECTION_COLUMNS and len(csv) == 12
    # two games of four teams: the pairs that never met are warned, exit status 1
    assert main(["stimuli", "select", logs[0], logs[3], "--out", str(tmp_path / "b.csv")]) == 1
    err = capsys.readouterr().err
    assert "never met" in err
    assert main(["stimuli", "select", logs[0], "--cycles", "3"]) == 2
    assert "cycles" in capsys.readouterr().err


def test_paths_are_read(games, data_logs):
    paths = [Path(g.path) for g in games[:2]]
    from_paths = select_sequences(paths, cycles=CYCLES)
    from_games = select_sequences(games[:2], cycles=CYCLES)
    pd.testing.assert_frame_equal(from_paths.table, from_games.table)
    with pytest.raises(StimuliError, match="twice"):
        select_sequences([games[0], games[0]])
    with pytest.raises(StimuliError, match="no games"):
        select_sequences([])


def test_windows_where_players_leave_the_field_come_last(shared_logs):
    """A public log whose players disconnect near the end (state 0 from about cycle 830): windows that
    span a disconnect count the changes; the selector takes one without any where it can and
    says so in roster_changes (and a warning) where it cannot."""
    import dataclasses

    g = read_game(shared_logs / "benearle-sysc5103/incomplete.rcg.gz")
    w = score_windows(g, 200)
    assert (w.loc[w["start_cycle"] + 200 > 900, "roster_changes"] > 0).all()
    assert (w.loc[(w["start_cycle"] > 50) & (w["end_cycle"] < 800), "roster_changes"] == 0).all()
    first = select_sequences([g])
    assert list(first.table.columns) == SELECTION_COLUMNS
    assert (first.table["roster_changes"] == 0).all() and not first.warnings
    # a player leaving (and coming back) inside the chosen window: another window is chosen
    row = first.table.iloc[0]
    cf = g.cycle_frames()
    state = g.state.copy()
    mid = cf[(g.time[cf] > row.start_cycle + 50) & (g.time[cf] < row.start_cycle + 70)]
    slot = int(np.flatnonzero(state[mid[0]] != 0)[0])
    state[mid, slot] = 0
    again = select_sequences([dataclasses.replace(g, state=state)])
    pick = again.table[again.table["attacker"] == row.attacker].iloc[0]
    assert pick.roster_changes == 0 and pick.start_cycle != row.start_cycle
    # ... and where every window has one, it says so
    every = g.state.copy()
    every[cf[(g.time[cf] % 100) == 50], slot] = 0
    forced = select_sequences([dataclasses.replace(g, state=every)])
    assert (forced.table["roster_changes"] > 0).all()
    assert any("players leave or join" in x for x in forced.warnings)
