"""3D animation of 2D game states: articulated players that run, walk, stand and kick.

>>> from stimuli.rcg import read_game
>>> from stimuli.animation import animate
>>> motion = animate(read_game("data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz"), 1000)  # doctest: +SKIP
>>> motion.joints.shape                                                             # doctest: +SKIP
(400, 10, 22, 3)

Modules: :mod:`~stimuli.animation.timeline` (20 Hz frames, look-ahead),
:mod:`~stimuli.animation.body` (15 boxes, FK/IK), :mod:`~stimuli.animation.gait` (keyframes),
:mod:`~stimuli.animation.heading` (orientation), :mod:`~stimuli.animation.kicks`,
:mod:`~stimuli.animation.conditions`, :mod:`~stimuli.animation.fidelity` (measured figures),
:mod:`~stimuli.animation.bvh` (export); settings in :mod:`~stimuli.animation.defaults`.
"""
from __future__ import annotations

import numpy as np

from stimuli.animation import body, defaults as D, gait, heading as hd, kicks as kk
from stimuli.animation.conditions import CONDITIONS, condition_flags
from stimuli.animation.timeline import build_timeline, lerp_frames
from stimuli.game import Game
from stimuli.motion import Motion

__all__ = ["animate", "CONDITIONS", "Motion"]


def animate(game: Game, start_cycle: int, cycles: int = 200, condition: str = "both") -> Motion:
    """Animate ``cycles`` simulation cycles from ``start_cycle`` at 20 Hz (F = 2 * cycles).

    Frame k shows cycle ``start_cycle + k / 2``. Players are those active (state != 0) in the
    window. ``condition`` is one of :data:`CONDITIONS`.
    """
    run_on, kick_on = condition_flags(condition)
    tl = build_timeline(game, start_cycle, cycles)
    radius = float(game.server_param.get("ball_size", 0.085) or 0.085)
    root_log = lerp_frames(tl.pos)
    body_frames = hd.frames_from_cycles_angle(np.radians(tl.body))
    heading, _ = hd.circular_smooth(body_frames)
    head_yaw = hd.frames_from_cycles_angle(np.radians(tl.body + tl.neck))
    ball = kk.ball_frames(tl, game.kicks, radius)
    ev = kk.find_kicks(tl, game.kicks, ball, root_log, heading)
    root = root_log + kk.root_shift(ev, root_log)
    fe, p = heading.shape
    if run_on:
        speed, dist, travel = hd.travel(root, heading)
        turn = np.zeros_like(heading)
        turn[1:] = np.abs(hd.wrap(np.diff(heading, axis=0)))
        phase0 = (tl.slots * 0.618034) % 1.0
        params, _, _ = gait.gait_params(speed, dist, turn, hd.wrap(travel - heading), phase0)
        pose = gait.world_pose(params, root, heading, travel, hold=True)
    else:
        pose = gait.world_pose(gait.neutral_params((fe, p)), root, heading, heading, hold=False)
    pose["heading"] = heading.copy()
    if kick_on:
        kk.apply_kicks(pose, ev, heading, radius)
    gait.keep_above_ground(pose)
    a, b = tl.first, tl.first + 2 * tl.n_cycles
    flat = {k: v[a:b].reshape((-1,) + v.shape[2:]) for k, v in pose.items()}
    joints = body.pose_joints(flat).reshape(b - a, p, len(body.JOINT_NAMES), 3)
    if kick_on and ev.size:
        shown = (ev.frame >= a) & (ev.frame < b)
        kicks = np.stack([ev.frame[shown] - a, ev.player[shown], ev.foot[shown],
                          ev.cycle[shown]], axis=1).astype(np.int64)
    else:
        kicks = np.zeros((0, 4), np.int64)
    f = b - a
    deg = lambda x: (np.degrees(hd.wrap(x)) + 180.0) % 360.0 - 180.0  # noqa: E731
    return Motion(
        time=np.arange(f) * D.FRAME_DT,
        cycle=tl.start + np.arange(f) / 2.0,
        players=tl.players,
        joint_names=np.array(body.JOINT_NAMES),
        joints=joints.astype(np.float32),
        root=root[a:b].astype(np.float64),
        heading=deg(pose["heading"][a:b]),
        head_yaw=deg(head_yaw[a:b]),
        ball=ball[a:b],
        ball_radius=radius,
        kicks=kicks,
        condition=condition,
        segment_names=body.SEGMENT_NAMES.copy(),
        segment_joints=body.SEGMENT_JOINTS.copy(),
        segment_size=body.SEGMENT_SIZE.copy(),
        stamina=lerp_frames(tl.stamina)[a:b],
    )
