"""The measured fidelity limits of issue 4 on real sequences: the attack sequences selected from
the bundled logs, from a 1-vs-1 log and from the 11-vs-11 log, in all four conditions."""
from __future__ import annotations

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
                worst[k] = max(worst.get(k, 0.0), fig[k])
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


def test_a_whole_game_as_one_motion(data_logs):
    """Every limit over a whole bundled game (6000 cycles) animated in one piece: a foul whose
    free kick moves the kicker in the kick's cycle, sprints out of kicks and kick-offs."""
    g = read_game(data_logs / "g02_Passer_0-vs-HELIOS_base_49.rcg.gz")
    first = int(g.time[g.cycle_frames()][0])
    for cond in ("both", "run"):
        m = animate(g, first, g.last_cycle - first + 1, cond)
        fig = fidelity.measure(m, g)
        assert fidelity.check(fig) == [], (cond, fig)
