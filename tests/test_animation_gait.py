"""Locomotion: the 30 running keyframes, walking/standing by speed, planted feet, direction."""
from __future__ import annotations

import numpy as np
import pytest

from animation_synth import line, synthetic_game
from stimuli.animation import animate, defaults as D, fidelity, gait


def test_running_table_is_the_papers_30_keyframes_over_4_10_m():
    t = gait.RUN_TABLE
    assert t.gains.size == 30 and t.length == 4.10
    assert np.allclose(t.gains, np.arange(30) * 4.10 / 30)
    c = t.arrays["contact"]
    # a right step (touch-down at keyframe 0), then a left step (touch-down at keyframe 15)
    assert c[0, 1] == 1 and c[29, 1] == 0 and c[15, 0] == 1 and c[14, 0] == 0
    # stance feet stay planted: the flat foot moves back relative to the root by the gain
    for foot in (0, 1):
        st = np.flatnonzero(c[:, foot] == 1)
        runs = np.split(st, np.flatnonzero(np.diff(st) != 1) + 1)
        for r in runs:
            world = t.arrays["flat_x"][r, foot] + t.gains[r]
            assert np.ptp(world) < 1e-9
    # arms swing opposite to the legs: the left arm is forward when the right leg is
    leg_r = t.arrays["flat_x"][:, 1] - t.arrays["flat_x"][:, 0]      # right foot ahead of left
    arm_l = t.arrays["shoulder_flex"][:, 0]
    assert np.corrcoef(leg_r, arm_l)[0, 1] > 0.5
    assert np.corrcoef(leg_r, t.arrays["shoulder_flex"][:, 1])[0, 1] < -0.5


def test_posture_index_never_steps_faster_than_5_per_second():
    adv = gait.posture_advance(np.full(100, 5.0), np.full(100, 1.0))   # absurdly fast
    assert (adv * 2 / D.FRAME_DT <= 5.0).all()
    # inbetweening: between two keyframes the pose is the proximity-weighted blend
    t = gait.RUN_TABLE
    mid = t.at(np.array([2.5 / 30]))["pelvis_z"][0]
    assert np.isclose(mid, 0.5 * (t.arrays["pelvis_z"][2] + t.arrays["pelvis_z"][3]), atol=1e-6)


def _game(speed_cycle, direction_deg=0.0, body_deg=0.0, cycles=260):
    path = line(speed_cycle, direction_deg, cycles)
    return synthetic_game({0: path}, {0: np.full(cycles, body_deg)})


def _feet(m):
    low, heel, toe, _ = fidelity._foot_geometry(m)
    return low[:, 0], heel[:, 0], toe[:, 0]


@pytest.mark.parametrize("speed", [0.1, 0.4, 0.8, 1.0])   # m per cycle: walk .. sprint
def test_straight_motion_is_planted_and_human(speed):
    g = _game(speed)
    m = animate(g, 30, 200, "both")
    fig = fidelity.measure(m, g)
    assert fidelity.check(fig) == [], fig
    assert fig["slide_cm_median"] <= 2.0
    low, heel, toe = _feet(m)
    ground = low < D.ON_GROUND_M
    assert ground.any(axis=0).all()               # both feet touch the ground
    # running lifts the heels high, walking does not
    lift = low.max()
    if speed >= 0.8:
        assert lift > 0.25
    if speed <= 0.1:
        assert lift < 0.15


def test_standing_player_has_both_feet_on_the_ground():
    g = _game(0.0)
    m = animate(g, 30, 100, "both")
    low, _, _ = _feet(m)
    assert (low[10:] < D.ON_GROUND_M).all()
    pel = m.joint("pelvis")[:, 0]
    assert np.ptp(pel[10:], axis=0).max() < 1e-6     # a still pose


@pytest.mark.parametrize("direction", [180.0, 90.0, -90.0])
def test_backward_and_sideways_motion_steps_that_way(direction):
    # the body faces +x (0 deg) while the player moves backwards or sideways at 3 m/s
    g = _game(0.3, direction_deg=direction, body_deg=0.0)
    m = animate(g, 30, 200, "both")
    assert np.abs(m.heading).max() < 1.0              # he keeps facing +x
    fig = fidelity.measure(m, g)
    assert fidelity.check(fig) == [], fig
    low, heel, toe = _feet(m)
    u = np.array([np.cos(np.radians(direction)), np.sin(np.radians(direction))])
    for foot in (0, 1):
        down = low[:, foot] < D.ON_GROUND_M
        starts = np.flatnonzero(down[1:] & ~down[:-1]) + 1
        spots = 0.5 * (heel[starts, foot, :2] + toe[starts, foot, :2]) @ u
        assert starts.size >= 3
        assert (np.diff(spots) > 0.2).all()           # each step lands further that way
        # the foot still points the way the body faces
        along = (toe[starts, foot, :2] - heel[starts, foot, :2])
        assert (along[:, 0] > 0.2).all()
