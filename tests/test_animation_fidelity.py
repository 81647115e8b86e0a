"""The measured fidelity limits of issue 4 on real sequences: the attack sequences selected from
the bundled logs, from a 1-vs-1 log and from the 11-vs-11 log, in all four conditions."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import DATA_LOGS
from stimuli.animation import CONDITIONS, animate, fidelity
from stimuli.attacks import select_sequences
from stimuli.rcg import read_game, read_games

ONE_VS_ONE = "veselabaya-intellectual-systems/20210401162330-teamA_4-vs-goalieTeam_0.rcg.gz"
ELEVEN = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"


def _selected(games):
    sel = select_sequences(games)
    by = {g.path.split("/")[-1]: g for g in games}
    return [(by[r["log"]], int(r["start_cycle"]), r["sequence_id"]) for _, r in sel.table.iterrows()]


def _assert_limits(cases):
    worst = {}
    for g, start, sid in cases:
        for cond in CONDITIONS:
            m = animate(g, start, 200, cond)
            fig = fidelity.measure(m, g)
            assert fidelity.check(fig) == [], (g.path, sid, start, cond, fig)
            for k in fidelity.LIMITS:
                worst[k] = max(worst.get(k, 0.0), fig.get(k, 0.0))
            if cond in ("run", "both"):
                # planted feet: the tail of the sliding too, not only its median
                assert fig["slide_cm_p95"] <= 3.0 and fig["slide_cm_p99"] <= 8.0, (sid, cond, fig)
            if cond in ("kick", "both"):
                assert fig["kicks"] > 0
            if cond == "both":
                assert fig["root_cycle_frames_checked"] > 0.5 * 100 * m.n_players
    return worst


def test_bundled_logs_selected_sequences(data_logs):
    games = read_games(sorted(data_logs.glob("*.rcg.gz")))
    cases = _selected(games)
    assert len(cases) == 12
    worst = _assert_limits(cases)
    assert worst["toe_ball_cm_max"] <= 3.0 and worst["root_error_cm_max"] <= 1e-3


def test_one_vs_one_log(shared_logs):
    g = read_game(shared_logs / ONE_VS_ONE)
    cases = _selected([g]) + [(g, 1200, "late")]
    _assert_limits(cases)
    assert animate(g, 1200, 50).n_players == 2


def test_eleven_vs_eleven_log(shared_logs):
    g = read_game(shared_logs / ELEVEN)
    cases = _selected([g])
    assert len(cases) == 2
    _assert_limits(cases)
    assert animate(g, cases[0][1], 20).n_players == 22


def test_the_checks_catch_violations(data_logs):
    g = read_game(data_logs / "g01_Chaser_6-vs-Zoner_32.rcg.gz")
    m = animate(g, 1000, 100, "both")
    assert fidelity.check(fidelity.measure(m, g)) == []
    # a foot through the floor, a flung hand, a toe off the ball, a root off the log
    bad = animate(g, 1000, 100, "both")
    names = list(bad.joint_names)
    bad.joints[40, 0, names.index("l_fingers")] += (1.0, 0, 0)
    bad.joints[41, 1, names.index("l_heel"), 2] -= 0.2
    fr, p, foot, _ = bad.kicks[0]
    bad.joints[fr, p, names.index("lr"[foot] + "_toe")] += (0.1, 0, 0)
    bad.root[20, 2] += (0.3, 0.0)
    msgs = " ".join(fidelity.check(fidelity.measure(bad, g)))
    for key in ("joint_jump_m_max", "below_ground_cm_max", "toe_ball_cm_max", "root_error_cm_max"):
        assert key in msgs
    # 'none' must not change its pose, 'run' must not kick
    none = animate(g, 1000, 100, "none")
    assert fidelity.check(fidelity.measure(none, g)) == []
    none.joints[50, 3, names.index("head_top")] += (0, 0, 0.05)
    assert any(s.startswith("none:") for s in fidelity.check(fidelity.measure(none, g)))
    run = animate(g, 1000, 100, "run")
    run.kicks = m.kicks
    assert any(s.startswith("run:") for s in fidelity.check(fidelity.measure(run, g)))
    # the stance feet of the running conditions are planted (the neutral pose glides)
    assert fidelity.measure(m, g)["slide_cm_median"] < 2.0 < fidelity.measure(none, g)["slide_cm_median"]


@pytest.mark.parametrize("log", sorted(p.name for p in DATA_LOGS.glob("*.rcg.gz")))
def test_a_whole_game_as_one_motion(data_logs, log):
    """Every limit over a whole bundled game (6000 cycles) animated in one piece, and over
    each of its 20 s windows: fouls whose free kick moves the kicker in the kick's cycle,
    sprints out of kicks and kick-offs, dashes from standstill, sharp turns."""
    g = read_game(data_logs / log)
    first = int(g.time[g.cycle_frames()][0])
    for cond in ("both", "run"):
        m = animate(g, first, g.last_cycle - first + 1, cond)
        fig = fidelity.measure(m, g)
        assert fidelity.check(fig) == [], (cond, fig)
        assert fig["slide_cm_p95_window_max"] <= 3.0 and fig["slide_cm_p99_window_max"] <= 8.0


def test_the_eleven_vs_eleven_game_as_one_motion(shared_logs):
    g = read_game(shared_logs / ELEVEN)
    first = int(g.time[g.cycle_frames()][0])
    for cond in ("both", "run"):
        m = animate(g, first, g.last_cycle - first + 1, cond)
        fig = fidelity.measure(m, g)
        assert fidelity.check(fig) == [], (cond, fig)
        assert fig["slide_cm_p99_window_max"] <= 8.0 and fig["slide_frames_checked"] > 10 ** 5


BENEARLE = "benearle-sysc5103/incomplete.rcg.gz"   # a public log: 10 players disconnect at the end


def test_players_who_leave_the_field_are_absent_not_frozen(shared_logs):
    """The players of this log disconnect one by one from cycle 838 (state 0; rcssserver
    puts them beside the pitch): absent frames are marked, count in no figure (the root
    used to be metres off the log there), and are not drawn."""
    from stimuli.render.renderer import clip_geometry

    g = read_game(shared_logs / BENEARLE)
    m = animate(g, 748, 200, "both")
    assert m.present[0].all() and not m.present[-1].all()
    gone = ~m.present
    assert 0 < gone.sum() < gone.size
    fig = fidelity.measure(m, g)
    assert fig["absent_player_frames"] == int(gone.sum())
    assert fidelity.check(fig) == [] and fig["root_error_cm_max"] <= 1e-3
    # a player is absent from the first frame whose cycle (or one of its two) he is gone
    cf = g.cycle_frames()
    slot = {f"{s}{u}": i for i, (s, u) in enumerate([(s, u) for s in "lr" for u in range(1, 12)])}
    for p, pid in enumerate(m.players.tolist()):
        here = g.state[cf][np.searchsorted(g.time[cf], m.cycle[::2].astype(int)), slot[pid]] != 0
        assert np.array_equal(m.present[::2, p], here)
    boxes, _ = clip_geometry(m)
    b = len(m.segment_names)
    sizes = np.abs(boxes[..., 3:12]).sum(-1).reshape(m.n_frames, m.n_players, b)
    assert (sizes[gone] == 0).all() and (sizes[~gone] > 0).all()
