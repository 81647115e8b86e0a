"""Kicks on real logs: contact in the intermediate frame, the ball's path agrees, foot choice,
merged hyper-kicks, at most 0.5 m shift, and the four conditions."""
from __future__ import annotations

import numpy as np
import pytest

from stimuli.animation import CONDITIONS, animate
from stimuli.game import slot_name
from stimuli.rcg import read_game

WINDOWS = [("g01_Chaser_6-vs-Zoner_32.rcg.gz", 1000), ("g02_Passer_0-vs-HELIOS_base_49.rcg.gz", 4201),
           ("g06_HELIOS_base_56-vs-Zoner_0.rcg.gz", 2101)]


@pytest.fixture(scope="module")
def motions(data_logs):
    out = []
    for name, start in WINDOWS:
        g = read_game(data_logs / name)
        out.append((g, start, {c: animate(g, start, 200, c) for c in CONDITIONS}))
    return out


def _log_cycle(g, cycle):
    cf = g.cycle_frames()
    t = g.time[cf]
    return cf[np.clip(np.searchsorted(t, cycle, side="right") - 1, 0, t.size - 1)]


def _window_kicks(g, m):
    ids = {p: i for i, p in enumerate(m.players.tolist())}
    k = g.kicks
    sel = (k["time"] >= m.cycle[0] + 1) & (k["time"] <= m.cycle[-1] + 0.5)
    return [(int(r["time"]), ids[slot_name(int(r["slot"]))]) for r in k[sel]
            if slot_name(int(r["slot"])) in ids]


def test_ball_follows_the_log_and_its_pre_kick_path(motions):
    for g, start, ms in motions:
        m = ms["both"]
        even = np.arange(0, m.n_frames, 2)
        lf = _log_cycle(g, m.cycle[even].astype(int))
        assert np.allclose(m.ball[even, :2], g.ball[lf, :2], atol=1e-5)
        assert np.allclose(m.ball[:, 2], m.ball_radius)
        for t, _ in _window_kicks(g, m):
            k = int(round(2 * (t - m.cycle[0]) - 1))
            if k < 0 or t - 1 not in set(g.time.tolist()):
                continue
            prev = g.ball[_log_cycle(g, t - 1)]
            d = m.ball[k, :2] - prev[:2]
            v = prev[2:4]
            # on the pre-kick path: along the old velocity, at most half a cycle of it
            assert abs(v[0] * d[1] - v[1] * d[0]) < 1e-4 * max(1.0, np.hypot(*v))
            assert d @ v >= -1e-9 and np.hypot(*d) <= 0.5 * np.hypot(*v) + 1e-6


def test_toe_touches_the_ball_at_every_contact_in_the_intermediate_frame(motions):
    n = 0
    for g, start, ms in motions:
        for cond in ("kick", "both"):
            m = ms[cond]
            names = list(m.joint_names)
            for frame, p, foot, cycle in m.kicks:
                assert frame % 2 == 1 and m.cycle[frame] == cycle - 0.5
                toe = m.joints[frame, p, names.index("lr"[foot] + "_toe")]
                gap = abs(np.linalg.norm(toe - m.ball[frame]) - m.ball_radius)
                assert gap <= 0.03, (g.path, frame, p, gap)
                n += 1
    assert n > 20


def test_kick_is_prepared_and_followed_through(motions):
    rises = []
    for g, start, ms in motions:
        m = ms["both"]
        names = list(m.joint_names)
        for frame, p, foot, cycle in m.kicks:
            if frame < 2 or frame + 1 >= m.n_frames:
                continue
            toe = m.joints[frame - 2:frame + 2, p, names.index("lr"[foot] + "_toe")]
            after = m.ball[frame + 1, :2] - m.ball[frame, :2]
            if np.hypot(*after) < 0.1:
                continue
            u = after / np.hypot(*after)
            # relative to the player (who runs on meanwhile): back-swing, contact, follow-through
            along = (toe[:, :2] - m.root[frame - 2:frame + 2, p]) @ u
            assert along[0] < along[2] < along[3]
            rises.append(toe[3, 2] > toe[2, 2])
    assert np.mean(rises) > 0.9


def test_foot_choice_keeps_the_legs_apart_and_shift_is_small(motions):
    checked = 0
    for g, start, ms in motions:
        m = ms["both"]
        for frame, p, foot, cycle in m.kicks:
            slot = int(np.flatnonzero([slot_name(s) == m.players[p] for s in range(22)])[0])
            a, b = g.pos[_log_cycle(g, cycle - 1), slot], g.pos[_log_cycle(g, cycle), slot]
            mid = 0.5 * (a + b)
            assert np.hypot(*(m.root[frame, p] - mid)) <= 0.5 + 1e-4   # float32 log
            after = m.ball[min(frame + 1, m.n_frames - 1), :2] - m.ball[frame, :2]
            if np.hypot(*after) < 0.1:
                continue
            u = after / np.hypot(*after)
            # the ball's side of the kick line (log coordinates: left of u is (u_y, -u_x))
            lat = (m.ball[frame, :2] - mid) @ np.array([u[1], -u[0]])
            if abs(lat) > 0.15:
                assert foot == (0 if lat > 0 else 1)       # the foot on the ball's side
                checked += 1
    assert checked > 5


def test_consecutive_kicks_are_merged(motions):
    merged = 0
    for g, start, ms in motions:
        m = ms["both"]
        rows = {(int(c), int(p)) for _, p, _, c in m.kicks}
        for t, p in _window_kicks(g, m):
            if (t - 1, p) in {(tt, pp) for tt, pp in _window_kicks(g, m)}:
                assert (t, p) not in rows                  # only the first kick is animated
                merged += 1
    assert merged > 0


def test_conditions_share_root_and_ball(motions):
    for g, start, ms in motions:
        ref = ms["both"]
        for c in CONDITIONS:
            assert np.array_equal(ms[c].root, ref.root)
            assert np.array_equal(ms[c].ball, ref.ball)
            assert ms[c].condition == c
        assert ms["none"].kicks.shape == (0, 4) and ms["run"].kicks.shape == (0, 4)
        assert np.array_equal(ms["kick"].kicks, ref.kicks) and len(ref.kicks)


def test_no_kick_is_drawn_where_the_server_moves_the_kicker(data_logs):
    """g02, cycle 1309: a charge foul; the server moves l4 2.9 m for the free kick in the very
    cycle that logs his kick. That kick has no place to be drawn; his next one (1311) does."""
    g = read_game(data_logs / "g02_Passer_0-vs-HELIOS_base_49.rcg.gz")
    assert any(int(k["time"]) == 1309 and slot_name(int(k["slot"])) == "l4" for k in g.kicks)
    m = animate(g, 1300, 40, "both")
    l4 = list(m.players).index("l4")
    drawn = {int(k[3]) for k in m.kicks if k[1] == l4}
    assert 1309 not in drawn and 1311 in drawn


def test_the_supporting_foot_steps_off_last_after_a_kick(data_logs, shared_logs):
    """After a kick the kicking foot comes down first and the supporting foot lifts off at the
    end of the kick's window: not both feet landing in one frame. The 20 s windows are those
    where the gait, running on through the kick, used to land both feet at once (11-vs-11 r4,
    l9, l11; g01 r5 twice)."""
    from stimuli.animation import defaults as D, fidelity

    g11 = read_game(shared_logs / "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz")
    g01 = read_game(data_logs / "g01_Chaser_6-vs-Zoner_32.rcg.gz")
    for g, start in ((g11, 1700), (g11, 3300), (g11, 3900), (g01, 2700), (g01, 4700)):
        m = animate(g, start, 200, "both")
        low = fidelity._foot_geometry(m)[0]                     # (F, P, 2)
        landing = (low[1:] < D.ON_GROUND_M) & (low[:-1] > fidelity.STEP_LIFT_M)
        assert not (landing[..., 0] & landing[..., 1]).any(), (g.path, start)
        # ... and aligning the gait keeps the fidelity limits
        assert fidelity.check(fidelity.measure(m, g)) == [], (g.path, start)
