"""Orientation: smoothing across the -180/180 wrap, human turn rates, the head follows the log."""
from __future__ import annotations

import numpy as np

from animation_synth import line, synthetic_game
from stimuli.animation import animate, defaults as D
from stimuli.animation import heading as hd


def test_mean_direction_across_the_wrap():
    a = np.radians(np.tile([179.0, -179.0], 20))[:, None]
    out, r = hd.circular_smooth(a)
    assert np.allclose(np.abs(np.degrees(out)), 180.0, atol=1.5)   # not 0 (the naive mean)
    assert (r > 0.99).all()


def test_half_turn_becomes_a_human_turn():
    a = np.radians(np.r_[np.zeros(30), np.full(30, 180.0)])[:, None]
    out, _ = hd.circular_smooth(a)
    step = np.degrees(np.abs(hd.wrap(np.diff(out[:, 0]))))
    assert step.max() <= D.MAX_TURN_DEG_PER_FRAME + 1e-6
    assert abs(np.degrees(out[0, 0])) < 1e-6 and abs(abs(np.degrees(out[-1, 0])) - 180) < 1e-6


def test_zigzag_and_pirouettes_are_calmed():
    zig = np.radians(np.tile([60.0, -60.0], 30))[:, None]
    out, _ = hd.circular_smooth(hd.frames_from_cycles_angle(zig))
    assert np.degrees(np.abs(out[10:-10])).max() < 20.0
    spin = np.radians((np.arange(60) * 170.0) % 360)[:, None]           # 1.7 turns/cycle
    out, _ = hd.circular_smooth(hd.frames_from_cycles_angle(spin))
    assert np.degrees(np.abs(hd.wrap(np.diff(out[:, 0])))).max() <= D.MAX_TURN_DEG_PER_FRAME + 1e-6


def test_midway_frames_take_the_short_arc():
    cyc = np.radians(np.array([[170.0], [-170.0]]))
    fr = hd.frames_from_cycles_angle(cyc)
    assert np.isclose(abs(np.degrees(fr[1, 0])), 180.0)


def test_head_follows_the_logs_body_plus_neck_exactly():
    c = 260
    body_deg = (np.arange(c) * 37.0) % 360 - 180            # a restless body
    g = synthetic_game({0: line(0.2, 0, c)}, {0: body_deg})
    g.neck[:, 0] = np.linspace(-90, 90, c)
    m = animate(g, 30, 200, "both")
    cyc = m.cycle[::2].astype(int)
    want = body_deg[cyc - 1] + g.neck[cyc - 1, 0]
    diff = (m.head_yaw[::2, 0] - want + 180) % 360 - 180
    assert np.abs(diff).max() < 1e-4
    turn = np.abs((np.diff(m.heading[:, 0]) + 180) % 360 - 180)
    assert turn.max() <= D.MAX_TURN_DEG_PER_FRAME + 1e-6
