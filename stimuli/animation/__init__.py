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
from stimuli.animation.timeline import build_timeline, lerp_frames, present_frames
from stimuli.game import Game
from stimuli.motion import Motion

__all__ = ["animate", "check_detail", "CONDITIONS", "Motion"]


def to_physical(tl):
    """A copy of timeline ``tl`` in the physical frame: y flipped, angles negated."""
    import copy
    t = copy.copy(tl)
    t.pos = tl.pos * np.array([1.0, -1.0])
    t.ball = tl.ball * np.array([1.0, -1.0, 1.0, -1.0])
    t.body = -tl.body
    t.neck = -tl.neck
    return t


def _joints_in_chunks(flat: dict, n: int, chunk: int = 8192, flip_y: bool = False) -> np.ndarray:
    """Forward kinematics in blocks of rows small enough to stay in the CPU cache."""
    out = np.empty((n, len(body.JOINT_NAMES), 3), np.float32)
    for i in range(0, n, chunk):
        part = {k: v[i:i + chunk] for k, v in flat.items()}
        body.pose_joints(part, dtype=np.float32, out=out[i:i + chunk], flip_y=flip_y)
    return out


def animate(game: Game, start_cycle: int, cycles: int = 200, condition: str = "both", *,
            phase0=None, phase_cycle=None, align_kicks=True, detail: float = 1.0) -> Motion:
    """Animate ``cycles`` simulation cycles from ``start_cycle`` at 20 Hz (F = 2 * cycles).

    Frame k shows cycle ``start_cycle + k / 2``. Players are those active (state != 0) in the
    window; ``Motion.present`` says in which frames each is on the field (a player who
    disconnects holds his last position, and is not drawn, while absent). ``condition`` is one of :data:`CONDITIONS`.

    ``phase0`` (optional, (22,) per slot): the gait phase at cycle ``phase_cycle`` (default:
    the first frame of the extended window, cycle ``start_cycle - PREROLL_CYCLES``), for
    chaining windows seamlessly (the live viewer). The returned motion then carries, besides
    its fields, ``extended_phase`` (Fe, P) and ``extended_start`` (the cycle of extended frame
    0; frame k at + k/2); not saved.

    ``align_kicks`` (default True): the gait adjusts its phase in the 0.6 s before each kick
    so that the supporting foot steps off last (see :func:`stimuli.animation.gait.gait_params`).
    The live viewer, which learns of a kick only 0.3 s ahead and chains short windows, turns
    it off so that its windows agree with each other.

    ``detail`` in [0, 1] (default 1: the full animation; graded detail, docs/animation.md)
    scales the running and kicking animation towards the neutral pose: each motion
    parameter's deviation from the standing pose (arm swing, trunk lean and twist, the feet's
    path relative to the root, their lift and pitch, the kick's swing; the joint rotations
    follow from them by inverse kinematics) is multiplied by it, while the steps' and kicks'
    timing, the stance feet held in place, the kicks' contacts with the ball, the root, the
    heading and the ball stay as at full detail. ``detail = 0`` is the neutral pose of
    ``none`` (which glides). The returned motion carries ``detail`` (not saved).
    """
    detail = check_detail(detail)
    run_on, kick_on = condition_flags(condition)
    if detail == 0.0:
        run_on = kick_on = False         # the neutral pose of 'none'
    # The log's frame is left-handed as seen on the monitor (y points down): the engine works
    # in the physical, right-handed frame (y flipped, angles negated), so that the figures
    # are proper humans there (a player's left is on his left on the monitor), and flips back.
    tl = to_physical(build_timeline(game, start_cycle, cycles))
    radius = float(game.server_param.get("ball_size", 0.085) or 0.085)
    root, heading, head_yaw, ball, ev = _paths(tl, game.kicks, radius)
    fe, p = heading.shape
    step, jumped = _root_steps(root)
    phase = None
    if run_on:
        pose, phase = _running_pose(tl, root, heading, ev, step, jumped, phase0, phase_cycle,
                                    align_kicks, detail)
    else:
        pose = gait.world_pose(gait.neutral_params((fe, p)), root, heading, heading, hold=False)
    pose["heading"] = heading.copy()
    kick_w, anchors = (_add_kicks(pose, ev, heading, root, radius, detail) if kick_on
                       else (np.zeros((fe, p)), None))
    if run_on or kick_on:
        # server moves may jump; kicks turn and pitch the foot too: less for the ankle there
        max_step = np.where(kick_w > 0, D.MAX_FOOT_STEP_KICK_M, D.MAX_FOOT_STEP_M)
        gait.limit_foot_turn(pose, anchors=anchors)
        gait.limit_foot_speed(pose, max_step=max_step, free=jumped, anchors=anchors)
    gait.keep_above_ground(pose)
    motion = _to_motion(tl, pose, root, head_yaw, ball, ev if kick_on else None, radius,
                        condition)
    motion.extended_phase, motion.extended_start = phase, float(tl.cycles[0])  # live viewer
    motion.detail = detail
    return motion


def _paths(tl, log_kicks: np.ndarray, radius: float) -> tuple:
    """Where the figures stand and face, where the ball is, and the kicks, per extended frame.

    Parameters
    ----------
    tl
        The timeline (physical frame, :func:`to_physical`).
    log_kicks
        The game's kicks (:attr:`stimuli.game.Game.kicks`).
    radius
        The ball's radius.

    Returns
    -------
    root, heading, head_yaw, ball, ev
        (Fe, P, 2) root (shifted for the kicks), (Fe, P) smoothed body heading and head yaw
        (rad), (Fe, 3) ball, and the kicks of :func:`stimuli.animation.kicks.find_kicks`.
    """
    root_log = lerp_frames(tl.pos)
    body_frames = hd.frames_from_cycles_angle(np.radians(tl.body))
    heading, _ = hd.circular_smooth(body_frames)
    head_yaw = hd.frames_from_cycles_angle(np.radians(tl.body + tl.neck))
    ball = kk.ball_frames(tl, log_kicks, radius, root_log)
    ev = kk.find_kicks(tl, log_kicks, ball, root_log, heading)
    root = root_log + kk.root_shift(ev, root_log)
    return root, heading, head_yaw, ball, ev


def _root_steps(root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distance the root moves into each frame, and the server moves (a jump of more
    than half a teleport).

    Parameters
    ----------
    root
        (Fe, P, 2) root positions.

    Returns
    -------
    step : numpy.ndarray
        (Fe, P) metres (0 at frame 0).
    jumped : numpy.ndarray
        (Fe, P) bool.
    """
    fe, p = root.shape[:2]
    step = np.zeros((fe, p))
    step[1:] = np.hypot(*np.diff(root, axis=0).transpose(2, 0, 1))
    return step, step > D.TELEPORT_M / 2


def _running_pose(tl, root: np.ndarray, heading: np.ndarray, ev, step: np.ndarray,
                  jumped: np.ndarray, phase0, phase_cycle, align_kicks: bool,
                  detail: float) -> tuple[dict, np.ndarray]:
    """The running figures' pose over the extended window, feet held while they stand.

    Parameters
    ----------
    tl
        The timeline (physical frame, :func:`to_physical`).
    root, heading
        (Fe, P) root position (m) and heading (rad) per extended frame.
    ev
        The kicks (:func:`stimuli.animation.kicks.find_kicks`).
    step, jumped
        (Fe, P) distance the root moves into each frame, and the server moves.
    phase0, phase_cycle, align_kicks, detail
        As for :func:`animate`.

    Returns
    -------
    pose : dict
        The pose arrays of :func:`stimuli.animation.gait.world_pose`.
    phase : numpy.ndarray
        (Fe, P) the gait phase.
    """
    fe = heading.shape[0]
    speed, dist, travel = hd.travel(root, heading)
    turn = np.zeros_like(heading)
    turn[1:] = np.abs(hd.wrap(np.diff(heading, axis=0)))
    phase0 = ((tl.slots * 0.618034) % 1.0 if phase0 is None
              else np.asarray(phase0, dtype=np.float64)[tl.slots])
    k0 = 0 if phase_cycle is None else int(np.clip(round(2 * (phase_cycle - tl.cycles[0])),
                                                   0, fe - 1))
    # kick windows (in every condition with running, so that 'run' and 'both' step alike),
    # none reaching back across a server move of the kicker (kick-offs)
    align = None
    if align_kicks and ev.size:
        since = gait._ffill_index(jumped)[ev.frame, ev.player]
        align = (np.maximum(ev.frame - D.KICK_PREP_FRAMES - len(D.KICK_RAMP_IN)
                            - D.KICK_ALIGN_FRAMES, since),
                 ev.end + len(D.KICK_RAMP_OUT), ev.player, 1 - ev.foot)
    params, phase, _ = gait.gait_params(speed, dist, turn, hd.wrap(travel - heading), phase0,
                                        phase_frame=k0, align=align)
    if detail != 1.0:
        params = gait.scale_params(params, detail)
    # faster than running (server moves, kick shifts): the feet glide along, also for
    # 2 frames before and after, instead of being held or clamped
    glide = step > D.GLIDE_M_PER_FRAME
    near = glide.copy()
    for d in (1, 2):
        near[d:] |= glide[:-d]
        near[:-d] |= glide[d:]
    return gait.world_pose(params, root, heading, travel, hold=True, breaks=near), phase


def _add_kicks(pose: dict, ev, heading: np.ndarray, root: np.ndarray, radius: float,
               detail: float) -> tuple[np.ndarray, dict]:
    """Blend the kicks into ``pose`` and keep the torso's turn rate human.

    Turning towards a kick while the body turns anyway would turn the torso too fast: its
    heading is rate-limited (the feet keep their targets, so the contacts stay exact).

    Parameters
    ----------
    pose
        The pose arrays (changed in place).
    ev, heading, root, radius, detail
        As for :func:`stimuli.animation.kicks.apply_kicks`.

    Returns
    -------
    kick_w, anchors
        From :func:`stimuli.animation.kicks.apply_kicks`.
    """
    kick_w, anchors = kk.apply_kicks(pose, ev, heading, root, radius, detail=detail)
    limited = hd.rate_limit(np.unwrap(pose["heading"], axis=0), D.MAX_KICK_TURN_DEG_PER_FRAME)
    delta = hd.wrap(limited - pose["heading"])
    for key in ("heading", "pelvis_yaw", "torso_yaw"):
        pose[key] = pose[key] + delta
    return kick_w, anchors


def _to_motion(tl, pose: dict, root: np.ndarray, head_yaw: np.ndarray, ball: np.ndarray,
               ev, radius: float, condition: str) -> Motion:
    """The shown frames of the extended window as a :class:`Motion`, in the log's frame.

    Parameters
    ----------
    tl
        The timeline (``first`` and ``n_cycles`` select the shown frames).
    pose
        The final pose arrays (physical frame).
    root, head_yaw, ball
        Per extended frame, physical frame.
    ev
        The kicks to list in ``Motion.kicks`` (None when kicks are not animated).
    radius
        The ball's radius.
    condition
        The animation condition.

    Returns
    -------
    Motion
        Joints, root, heading and ball flipped back to the log's frame (y negated).
    """
    p = root.shape[1]
    a, b = tl.first, tl.first + 2 * tl.n_cycles
    flat = {k: v[a:b].reshape((-1,) + v.shape[2:]) for k, v in pose.items()}
    # back to the log's frame (y flipped) as the joints are written
    joints = _joints_in_chunks(flat, (b - a) * p, flip_y=True).reshape(b - a, p, len(body.JOINT_NAMES), 3)
    if ev is not None and ev.size:
        shown = (ev.frame >= a) & (ev.frame < b)
        kicks = np.stack([ev.frame[shown] - a, ev.player[shown], ev.foot[shown],
                          ev.cycle[shown]], axis=1).astype(np.int64)
    else:
        kicks = np.zeros((0, 4), np.int64)
    f = b - a
    deg = lambda x: (np.degrees(hd.wrap(x)) + 180.0) % 360.0 - 180.0  # noqa: E731
    root = root * np.array([1.0, -1.0])
    ball = ball * np.array([1.0, -1.0, 1.0])
    return Motion(
        time=np.arange(f) * D.FRAME_DT,
        cycle=tl.start + np.arange(f) / 2.0,
        players=tl.players,
        joint_names=np.array(body.JOINT_NAMES),
        joints=joints,
        root=root[a:b].astype(np.float64),
        heading=deg(-pose["heading"][a:b]),
        head_yaw=deg(-head_yaw[a:b]),
        ball=ball[a:b],
        ball_radius=radius,
        kicks=kicks,
        condition=condition,
        segment_names=body.SEGMENT_NAMES.copy(),
        segment_joints=body.SEGMENT_JOINTS.copy(),
        segment_size=body.SEGMENT_SIZE.copy(),
        stamina=lerp_frames(tl.stamina)[a:b],
        present=present_frames(tl.present)[a:b],
    )


def check_detail(detail) -> float:
    """``detail`` as a float in [0, 1]; a :class:`~stimuli.errors.StimuliError` otherwise."""
    from stimuli.errors import StimuliError
    ok = isinstance(detail, (int, float, np.floating, np.integer)) and not isinstance(detail, bool)
    if not ok or not 0.0 <= float(detail) <= 1.0:
        raise StimuliError(f"animation detail {detail!r}: expected a number from 0.0 (the "
                           "neutral pose) to 1.0 (the full animation)")
    return float(detail)
