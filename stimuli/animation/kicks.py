"""Kicks: from the log's successful kicks to a 4-frame kicking motion that touches the ball.

rcssserver moves the ball in the very cycle ``t`` that reports a kick, so the contact is drawn in
the intermediate frame just before ``t`` (paper, section 2). For every kick:

1. the ball's animated path is made to agree: at the contact frame the ball is where its
   pre-kick motion brings it (``pos(t-1) + vel(t-1) / 2``, or an earlier point of that path
   where the kicker is nearer to it); afterwards it moves with the kick (to ``pos(t)``). This
   is done for every logged kick and in every condition, so the ball is the same in all four
   conditions;
2. the kick direction is the ball's motion after the contact;
3. the kicking foot is the one on the ball's side of the kick line through the player, so the
   legs never cross (ties: the right foot);
4. the player is shifted (at most 0.5 m, same in all conditions) towards the spot from which
   that foot can kick in that direction, the rest is a lean of the pelvis (at most 0.35 m);
   the supporting foot is planted beside the ball, whichever foot was on the ground before;
5. closed-form inverse kinematics (hip, knee, ankle; :func:`stimuli.animation.body.leg_ik`)
   for 2 preparation frames (back-swing, down-swing), the contact frame (toe on the ball's
   surface) and the follow-through; consecutive kicks of one player (hyper-kicks) are merged
   into one kick whose follow-through lasts until the last of them; the kick pose is blended in
   and out over 2 frames on each side, and running is suppressed meanwhile.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from stimuli.animation import body, defaults as D
from stimuli.animation.gait import STAND
from stimuli.animation.heading import wrap
from stimuli.animation.timeline import Timeline


@dataclass
class KickEvents:
    """Animated (merged) kicks, one entry per array row (E of them).

    ``frame`` contact frame (extended timeline), ``player`` index, ``foot`` (0 left, 1 right),
    ``cycle`` log cycle of the (first) kick, ``merged`` number of kicks merged, ``end`` last
    follow-through frame, ``ball`` (E, 2) ball centre at contact, ``direction`` (E,) rad,
    ``shift`` (E, 2) root shift, ``lunge`` (E, 2) pelvis offset at contact.
    """

    frame: np.ndarray
    player: np.ndarray
    foot: np.ndarray
    cycle: np.ndarray
    merged: np.ndarray
    end: np.ndarray
    ball: np.ndarray
    direction: np.ndarray
    shift: np.ndarray
    lunge: np.ndarray

    @property
    def size(self) -> int:
        return int(self.frame.size)


def _clip_norm(v, limit, slack=0.0):
    """``v`` shortened by ``slack`` (not below 0) and then to at most ``limit`` long."""
    n = np.hypot(v[..., 0], v[..., 1])
    want = np.clip(n - slack, 0.0, limit)
    return v * (want / np.maximum(n, 1e-12))[..., None]


def ball_frames(tl: Timeline, kicks: np.ndarray, radius: float, root=None) -> np.ndarray:
    """(Fe, 3) ball centre per extended frame: log position at cycles, linear in between, and
    at every kick's contact frame a point on the ball's pre-kick path.

    The server kicks with the positions of cycle t-1 and moves the ball from there, so the
    drawn ball first moves on with its pre-kick velocity, ``pos(t-1) + a * vel(t-1)``, and
    from the contact with the kick to ``pos(t)``. ``a`` is 1/2 (the pre-kick motion for half
    a cycle) unless the kicker (``root`` (Fe, P, 2) given) is nearer to an earlier point of
    that path: then the ball meets the foot there (a fast ball stopped by a player).
    """
    from stimuli.animation.timeline import lerp_frames
    xy = lerp_frames(tl.ball[:, :2])
    c0 = tl.cycles[0]
    if kicks.size == 0:
        return np.concatenate([xy, np.full((xy.shape[0], 1), radius)], axis=1)
    t = kicks["time"].astype(np.int64)
    ok_t = (t - 1 >= c0) & (t <= tl.cycles[-1])
    t, slots = t[ok_t], kicks["slot"][ok_t].astype(np.int64)
    if t.size:
        i = t - 1 - c0                                  # cycle index of t - 1
        v = tl.ball[i, 2:4]
        ok = np.isfinite(v).all(axis=1)
        v = np.where(ok[:, None], v, tl.ball[i + 1, :2] - tl.ball[i, :2])
        p0 = tl.ball[i, :2]
        alpha = np.full(t.size, 0.5)
        if root is not None:
            where = {int(s): k for k, s in enumerate(tl.slots)}
            pk = np.array([where.get(int(s), -1) for s in slots])
            have = pk >= 0
            if have.any():
                kp = root[2 * i[have] + 1, pk[have]]
                vv = v[have]
                a = ((kp - p0[have]) * vv).sum(-1) / np.maximum((vv * vv).sum(-1), 1e-12)
                alpha[have] = np.clip(a, 0.0, 0.5)
        # one contact point per cycle: the earliest any kicker of that cycle needs
        order = np.lexsort((alpha, t))
        t, i, v, p0, alpha = t[order], i[order], v[order], p0[order], alpha[order]
        first = np.r_[True, t[1:] != t[:-1]]
        xy[2 * i[first] + 1] = p0[first] + alpha[first, None] * v[first]
    return np.concatenate([xy, np.full((xy.shape[0], 1), radius)], axis=1)


def find_kicks(tl: Timeline, kicks: np.ndarray, ball: np.ndarray, root: np.ndarray,
               heading: np.ndarray) -> KickEvents:
    """Merge consecutive kicks per player and choose foot, direction, shift for each."""
    slot_index = {int(s): i for i, s in enumerate(tl.slots)}
    c0, c_last = int(tl.cycles[0]), int(tl.cycles[-1])
    rows = [(slot_index[int(k["slot"])], int(k["time"])) for k in kicks
            if int(k["slot"]) in slot_index and c0 + 1 <= int(k["time"]) <= c_last]
    rows = sorted(set(rows))
    ev = []                       # (player, first time, last time)
    for p, t in rows:
        if ev and ev[-1][0] == p and t - ev[-1][2] <= 1:
            ev[-1][2] = t
            ev[-1][3] += 1
        else:
            ev.append([p, t, t, 1])
    if not ev:
        z = np.zeros(0, np.int64)
        return KickEvents(z, z, z, z, z, z, np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)),
                          np.zeros((0, 2)))
    e = np.array(ev, dtype=np.int64)
    # a kick right after a server move (kick-offs, set plays) is out of any reach, and one in
    # the cycle the server moves the kicker (a foul's free kick) has no place: not drawn
    fr = 2 * (e[:, 1] - c0) - 1
    near = np.hypot(*(ball[fr, :2] - root[fr, e[:, 0]]).T) <= D.KICK_MAX_REACH_M
    moved = np.hypot(*(root[fr + 1, e[:, 0]] - root[fr - 1, e[:, 0]]).T) > D.TELEPORT_M
    e = e[near & ~moved]
    if e.size == 0:
        return find_kicks(tl, kicks[:0], ball, root, heading)
    player, t_first, t_last, merged = e[:, 0], e[:, 1], e[:, 2], e[:, 3]
    frame = 2 * (t_first - c0) - 1
    end = 2 * (t_last - c0) - 1 + D.KICK_FOLLOW_FRAMES
    fe = ball.shape[0]
    bc = ball[frame, :2]
    after = ball[np.minimum(frame + 1, fe - 1), :2] - bc
    # the velocity after the kick where the ball hardly moved in the half cycle (stopping kicks)
    vel = tl.ball[np.minimum(t_first - c0, tl.cycles.size - 1), 2:4]
    vel = np.where(np.isfinite(vel), vel, 0.0)
    use_v = np.hypot(after[:, 0], after[:, 1]) < 0.03
    after = np.where(use_v[:, None], vel, after)
    h = heading[frame, player]
    tiny = np.hypot(after[:, 0], after[:, 1]) < 1e-4
    direction = np.where(tiny, h, np.arctan2(after[:, 1], after[:, 0]))
    u = np.stack([np.cos(direction), np.sin(direction)], -1)
    n = np.stack([-u[:, 1], u[:, 0]], -1)
    rc = root[frame, player]
    lat = ((bc - rc) * n).sum(-1)
    foot = np.where(lat > D.KICK_SIDE_BIAS, 0, 1)
    sgn = np.where(foot == 0, 1.0, -1.0)
    ideal = bc - D.KICK_BALL_AHEAD * u - (sgn * D.KICK_BALL_SIDE)[:, None] * n
    shift = _clip_norm(ideal - rc, D.MAX_SHIFT_M, D.KICK_SLACK_M)
    lunge = np.zeros_like(shift)            # set by root_shift once the shifts are combined
    return KickEvents(frame, player, foot, t_first, merged, end, bc, direction, shift, lunge)


def _window(ev: KickEvents, before, after_ramp):
    """(E, W) frame indices and weights: ramp before the contact frame's window start
    (frame - 2), 1 up to ``end``, ramp after; ``before``/``after_ramp`` are weight tuples."""
    nb, na = len(before), len(after_ramp)
    length = ev.end - ev.frame + D.KICK_PREP_FRAMES + 1
    w_max = int(length.max()) + nb + na
    j = np.arange(w_max)[None, :]
    start = ev.frame - D.KICK_PREP_FRAMES - nb
    frames = start[:, None] + j
    w = np.zeros(frames.shape)
    w[:, :nb] = np.asarray(before)
    core = (j >= nb) & (j < nb + length[:, None])
    w[core] = 1.0
    k = j - nb - length[:, None]
    ramp = np.asarray(after_ramp)
    for i in range(na):
        w[k == i] = ramp[i]
    w[k >= na] = 0.0
    return frames, w


def root_shift(ev: KickEvents, root_log: np.ndarray) -> np.ndarray:
    """(Fe, P, 2) smooth root offsets of all kicks (0 outside kick windows); fills ``lunge``."""
    fe, p = root_log.shape[:2]
    shift = np.zeros((fe, p, 2))
    if ev.size == 0:
        return shift
    frames, w = _window(ev, D.SHIFT_RAMP, D.SHIFT_RAMP[::-1])
    ok = (frames >= 0) & (frames < fe) & (w > 0)
    pl = np.broadcast_to(ev.player[:, None], frames.shape)
    sw = np.zeros((fe, p))
    sws = np.zeros((fe, p, 2))
    np.add.at(sw, (frames[ok], pl[ok]), w[ok])
    np.add.at(sws, (frames[ok], pl[ok]), (w[..., None] * ev.shift[:, None, :])[ok])
    shift = sws / np.maximum(sw, 1.0)[..., None]
    # what the shift could not do, the pelvis does (measured from the combined shift)
    u = np.stack([np.cos(ev.direction), np.sin(ev.direction)], -1)
    n = np.stack([-u[:, 1], u[:, 0]], -1)
    sgn = np.where(ev.foot == 0, 1.0, -1.0)
    ideal = ev.ball - D.KICK_BALL_AHEAD * u - (sgn * D.KICK_BALL_SIDE)[:, None] * n
    actual = root_log[ev.frame, ev.player] + shift[ev.frame, ev.player]
    ev.lunge[:] = _clip_norm(ideal - actual, D.MAX_LUNGE_M, D.KICK_SLACK_M)
    return shift


LUNGE_RAMP = (0.3, 0.8)   # lunge weights of the 2 frames before (reversed: after) its hold


def lunge_field(ev: KickEvents, shape) -> np.ndarray:
    """(Fe, P, 2) pelvis offsets towards the ball: each kick's lunge, held from the frame
    before its contact to its last follow-through frame, ramped over 2 frames each side.

    Kicks of one player are at least 4 frames apart, so at a contact frame only that kick's
    lunge counts (exact contact); between two quick kicks the lunges blend over 3 frames."""
    fe, p = shape
    out = np.zeros((fe, p, 2))
    if ev.size == 0:
        return out
    nr = len(LUNGE_RAMP)
    length = ev.end - ev.frame + 2                        # frames c-1 .. end
    width = int(length.max()) + 2 * nr
    j = np.arange(width)[None, :]
    frames = (ev.frame - 1 - nr)[:, None] + j
    w = np.zeros(frames.shape)
    w[:, :nr] = LUNGE_RAMP
    k = j - nr
    w[(k >= 0) & (k < length[:, None])] = 1.0
    after = k - length[:, None]
    for i, r in enumerate(LUNGE_RAMP[::-1]):
        w[after == i] = r
    ok = (frames >= 0) & (frames < fe) & (w > 0)
    pl = np.broadcast_to(ev.player[:, None], frames.shape)
    sw = np.zeros((fe, p))
    np.add.at(sw, (frames[ok], pl[ok]), w[ok])
    np.add.at(out, (frames[ok], pl[ok]), (w[..., None] * ev.lunge[:, None, :])[ok])
    return out / np.maximum(sw, 1.0)[..., None]


# toe target of the kicking foot relative to the contact point (along the kick, height, pitch)
_BACK = (-0.45, 0.30, np.radians(60.0))
_DOWN = (-0.22, 0.14, np.radians(35.0))
_CONTACT_PITCH = np.radians(20.0)
_FOLLOW = (0.35, 0.32, np.radians(5.0))
_FOLLOW_LONG = (0.45, 0.40, np.radians(0.0))


def _gaps(ev: KickEvents):
    """Free frames between each kick's window core and the previous / next kick of the same
    player (large where there is none)."""
    big = 10 ** 6
    before = np.full(ev.size, big)
    after = np.full(ev.size, big)
    order = np.lexsort((ev.frame, ev.player))
    same = ev.player[order][1:] == ev.player[order][:-1]
    a, b = order[:-1][same], order[1:][same]
    g = (ev.frame[b] - D.KICK_PREP_FRAMES) - ev.end[a] - 1
    before[b], after[a] = g, g
    return before, after


def _amplitude(gap):
    """Swing amplitude (0.4 .. 1) that fits into ``gap`` free frames to the next kick."""
    return np.clip(0.4 + 0.3 * gap, 0.4, 1.0)


def _kick_targets(ev: KickEvents, rel: np.ndarray, radius: float, detail: float = 1.0):
    """Toe targets (E, W, 3) and pitch (E, W) of the kicking foot at window offsets ``rel``.

    The back-swing and the follow-through are shortened where the player kicks again soon
    (dribbling: kicks every 2 cycles), so the foot never has to jump between two kicks; and
    by ``detail`` < 1 (graded detail): the contact pose itself is kept."""
    a = np.zeros(rel.shape)
    z = np.zeros(rel.shape)
    pitch = np.zeros(rel.shape)
    gap_before, gap_after = _gaps(ev)
    s_in = _amplitude(gap_before)[:, None]
    s_out = _amplitude(gap_after)[:, None]
    if detail != 1.0:
        s_in, s_out = s_in * detail, s_out * detail
    contact = (0.0, radius, _CONTACT_PITCH)
    last = (ev.end - ev.frame)[:, None]
    for cond, pose_ in (((rel <= -2), _BACK), ((rel == -1), _DOWN)):
        for i, key in enumerate((a, z, pitch)):
            val = contact[i] + (pose_[i] - contact[i]) * s_in
            key[cond] = np.broadcast_to(val, rel.shape)[cond]
    c = rel == 0
    a[c], z[c], pitch[c] = contact
    f = rel >= 1
    # follow-through: from the short to the long pose over the merged kicks' extra frames
    s = np.clip((np.minimum(rel, last) - 1) / 2.0, 0.0, 1.0)
    for i, key in enumerate((a, z, pitch)):
        val = _FOLLOW[i] + (_FOLLOW_LONG[i] - _FOLLOW[i]) * s
        val = contact[i] + (val - contact[i]) * s_out
        key[f] = val[f]
    u = np.stack([np.cos(ev.direction), np.sin(ev.direction)], -1)[:, None, :]
    toe_c = ev.ball[:, None, :] - radius * u
    toe = np.concatenate([toe_c + a[..., None] * u, z[..., None]], -1)
    return toe, pitch


def apply_kicks(pose: dict, ev: KickEvents, heading: np.ndarray, root: np.ndarray,
                radius: float, detail: float = 1.0) -> np.ndarray:
    """Blend the kicks into ``pose`` (dict of (Fe, P[, 3]) arrays, modified in place).

    The kicking foot's targets move with the player's root (they are exact at contact); the
    supporting foot stays planted at the contact and the follow-through frame.

    ``detail`` < 1 (graded detail) scales the kick's rotations towards the neutral pose: the
    swing's reach before and after the contact, the foot's pitch there, the trunk's lean and
    the arms; the contact itself (toe on the ball), the supporting foot, the body's turn and
    the pelvis' reach towards the ball stay as they are.

    Returns the kick weight (Fe, P) in [0, 1] (1 while a kick's own frames are shown) and
    the anchors (Fe, P, 2) bool: the kicking foot at each contact frame.
    """
    fe, p = heading.shape
    weight = np.zeros((fe, p))
    anchors = np.zeros((fe, p, 2), bool)
    if ev.size == 0:
        return weight, anchors
    ok = (ev.frame >= 0) & (ev.frame < fe)
    anchors[ev.frame[ok], ev.player[ok], ev.foot[ok]] = True
    lunge = lunge_field(ev, (fe, p))
    win = _owned_windows(ev, fe, p)
    tg = _kick_pose_targets(ev, heading, win, radius, detail)
    rank = _layers(ev)
    for layer in (0, 1):
        sel = (rank == layer)[:, None] & win["valid"]
        if sel.any():
            _blend_layer(pose, weight, sel, ev, win, tg, root, lunge)
    return weight, anchors


def _owned_windows(ev: KickEvents, fe: int, p: int) -> dict:
    """Every kick's window of frames and its weight, each frame owned by at most one kick.

    A kick's own frames (preparation .. follow-through) belong to it alone: the ramps of the
    player's neighbouring kicks do not reach into them.

    Parameters
    ----------
    ev
        The kicks (E of them).
    fe, p
        Extended frames and players.

    Returns
    -------
    dict
        (E, W) arrays: ``frames`` (the frame of each window step), ``w`` (its weight, 0 where
        another kick owns the frame), ``rel`` (frames from the contact), ``valid`` (inside
        the clip, weight > 0), ``fcl`` (frames clipped to the clip) and ``pl`` (the kicker).
    """
    frames, w = _window(ev, D.KICK_RAMP_IN, D.KICK_RAMP_OUT)
    rel = frames - ev.frame[:, None]
    valid = (frames >= 0) & (frames < fe) & (w > 0)
    fcl = np.clip(frames, 0, fe - 1)
    pl = np.broadcast_to(ev.player[:, None], frames.shape)
    core = valid & (w >= 1.0)
    owner = np.full((fe, p), -1, np.int64)
    eidx = np.broadcast_to(np.arange(ev.size)[:, None], frames.shape)
    owner[fcl[core], pl[core]] = eidx[core]
    own = owner[fcl, pl]
    w = np.where((own == -1) | (own == eidx), w, 0.0)
    valid &= w > 0
    return {"frames": frames, "w": w, "rel": rel, "valid": valid, "fcl": fcl, "pl": pl}


def _kick_pose_targets(ev: KickEvents, heading: np.ndarray, win: dict, radius: float,
                       detail: float) -> dict:
    """What the body does in every frame of every kick's window.

    The body turns towards the kick by at most ``KICK_BODY_TURN_DEG`` from its own (moving)
    direction; the kicking foot points along the kick as far as the hip allows.

    Parameters
    ----------
    ev
        The kicks.
    heading
        (Fe, P) heading, rad.
    win
        From :func:`_owned_windows`.
    radius, detail
        As for :func:`apply_kicks`.

    Returns
    -------
    dict
        (E, W) ``body_yaw``, ``foot_yaw``, ``kpitch``, ``kick_ankle`` (E, W, 3),
        ``pelvis_z``, ``lean``; (E, 3) ``support`` (the supporting ankle beside the ball);
        and the arms' scalar targets ``arms`` (see :func:`_arm_targets`).
    """
    fcl, pl, rel = win["fcl"], win["pl"], win["rel"]
    toe, kpitch = _kick_targets(ev, rel, radius, detail)
    u = np.stack([np.cos(ev.direction), np.sin(ev.direction)], -1)
    n = np.stack([-u[:, 1], u[:, 0]], -1)
    sgn = np.where(ev.foot == 0, 1.0, -1.0)
    lim = np.radians(D.KICK_BODY_TURN_DEG)
    h_w = heading[fcl, pl]                                              # (E, W)
    h_c = heading[ev.frame, ev.player]
    turn = np.clip(wrap(ev.direction - h_c), -lim, lim)             # fixed per kick
    body_yaw = h_w + turn[:, None]
    flim = np.radians(D.KICK_FOOT_TURN_DEG)
    foot_off = np.clip(wrap(ev.direction - (h_c + turn)), -flim, flim)
    foot_yaw = body_yaw + foot_off[:, None]
    kick_ankle = toe - body.yaw_pitch(foot_yaw, kpitch, body.TOE)
    support = ev.ball - D.SUPPORT_BACK * u - (sgn * D.SUPPORT_SIDE)[:, None] * n
    support = np.concatenate([support, np.full((ev.size, 1), body.ANKLE_HEIGHT)], -1)
    pelvis_z = np.where(rel == 0, 0.87, np.where(rel < 0, 0.89, 0.90))
    lean = np.radians(np.where(rel < 0, 9.0, np.where(rel == 0, 4.0, -2.0)))
    lean, arms = _arm_targets(lean, detail)
    return {"body_yaw": body_yaw, "foot_yaw": foot_yaw, "kpitch": kpitch,
            "kick_ankle": kick_ankle, "support": support, "pelvis_z": pelvis_z, "lean": lean,
            "arms": arms}


def _arm_targets(lean, detail: float) -> tuple:
    """The trunk's lean and the arms' targets, scaled towards the standing pose by ``detail``.

    Parameters
    ----------
    lean
        (E, W) trunk lean, rad.
    detail
        Graded detail in [0, 1]: each value becomes STAND's + detail * (value - STAND's).

    Returns
    -------
    lean : numpy.ndarray
        Scaled.
    arms : tuple of float
        Shoulder flexion of the kicking side's arm and of the other, their abduction, the
        elbows (rad).
    """
    arm_kick, arm_other, abd, abd_other, elbow = np.radians([-20.0, 25.0, 20.0, 25.0, 60.0])
    if detail != 1.0:
        def toward(v, key):          # STAND's value + detail * (v - STAND's value)
            st = float(np.ravel(STAND[key])[0])
            return st + detail * (v - st)
        lean = toward(lean, "lean")
        arm_kick, arm_other = toward(arm_kick, "shoulder_flex"), toward(arm_other, "shoulder_flex")
        abd, abd_other = toward(abd, "abd"), toward(abd_other, "abd")
        elbow = toward(elbow, "elbow")
    return lean, (arm_kick, arm_other, abd, abd_other, elbow)


def _layers(ev: KickEvents) -> np.ndarray:
    """Two layers, so that overlapping windows of one player blend one after the other.

    Returns
    -------
    numpy.ndarray
        (E,) 0 or 1: a player's kicks in time order alternate between the layers.
    """
    rank = np.zeros(ev.size, np.int64)
    order = np.lexsort((ev.frame, ev.player))
    same = np.r_[False, ev.player[order][1:] == ev.player[order][:-1]]
    run_start = np.maximum.accumulate(np.where(~same, np.arange(ev.size), 0))
    rank[order] = (np.arange(ev.size) - run_start) % 2
    return rank


def _mix(pose: dict, key: str, fi, pi, ww, target, angle: bool = False) -> None:
    """Blend ``pose[key]`` at frames ``fi``, players ``pi`` towards ``target`` by ``ww``
    (the shorter way round for an ``angle``)."""
    base = pose[key][fi, pi]
    if angle:
        pose[key][fi, pi] = base + ww * wrap(target - base)
    elif base.ndim == 2:
        pose[key][fi, pi] = base + ww[:, None] * (target - base)
    else:
        pose[key][fi, pi] = base + ww * (target - base)


def _blend_layer(pose: dict, weight: np.ndarray, sel: np.ndarray, ev: KickEvents, win: dict,
                 tg: dict, root: np.ndarray, lunge: np.ndarray) -> None:
    """Blend the window frames ``sel`` of one layer's kicks into ``pose``.

    Parameters
    ----------
    pose
        The pose arrays (changed in place).
    weight
        (Fe, P) the kick weight so far (raised in place).
    sel
        (E, W) bool: the window steps of this layer.
    ev, win, tg
        The kicks, :func:`_owned_windows` and :func:`_kick_pose_targets`.
    root, lunge
        (Fe, P, 2) root and :func:`lunge_field`.
    """
    fi, pi = win["fcl"][sel], win["pl"][sel]
    ei = np.broadcast_to(np.arange(ev.size)[:, None], win["frames"].shape)[sel]
    ww = win["w"][sel]
    weight[fi, pi] = np.maximum(weight[fi, pi], ww)
    by = tg["body_yaw"][sel]
    _mix(pose, "pelvis_yaw", fi, pi, ww, by, angle=True)
    _mix(pose, "torso_yaw", fi, pi, ww, by, angle=True)
    _mix(pose, "torso_lean", fi, pi, ww, tg["lean"][sel])
    root_xy = root[fi, pi]
    moved = root_xy - root[ev.frame[ei], ev.player[ei]]     # root travel since contact
    moved3 = np.concatenate([moved, np.zeros((moved.shape[0], 1))], -1)
    _mix(pose, "pelvis", fi, pi, ww,
         np.concatenate([root_xy + lunge[fi, pi], tg["pelvis_z"][sel][:, None]], -1))
    if "heading" in pose:
        _mix(pose, "heading", fi, pi, ww, by, angle=True)
    _blend_feet_and_arms(pose, fi, pi, ww, sel, ei, ev, tg, win["rel"][sel], moved3)


def _blend_feet_and_arms(pose: dict, fi, pi, ww, sel, ei, ev: KickEvents, tg: dict, rj,
                         moved3) -> None:
    """Blend both feet and arms of the selected window steps into ``pose``.

    The kicking foot follows its targets, moving with the root. The supporting foot is
    planted beside the ball from the down-swing to the follow-through; before and after it
    steps (low, in the air) with the body, so that it is never dragged over the ground
    towards or away from its spot. The arms go out for balance: the kicking side's arm back,
    the other one forward and out, with 0.6 of the kick's weight (running arms would swing
    too far in one frame).

    Parameters
    ----------
    pose
        The pose arrays (changed in place).
    fi, pi, ww, sel, ei
        Frame, player, weight, the (E, W) selection and the kick of every step.
    ev, tg
        The kicks and :func:`_kick_pose_targets`.
    rj
        Frames from the contact of every step.
    moved3
        (N, 3) the root's travel since the contact.
    """
    planted = (rj >= -1) & (rj <= 1)
    anchor = np.where(planted, 0.0, 1.0)[:, None]
    step_up = np.where(planted, 0.0, D.KICK_STEP_LIFT_M)[:, None] * np.array([0.0, 0.0, 1.0])
    by = tg["body_yaw"][sel]
    arm_kick, arm_other, abd, abd_other, elbow = tg["arms"]
    kf = ev.foot[ei]
    for foot, side in ((0, "l"), (1, "r")):
        kicking = kf == foot
        tgt_ankle = np.where(kicking[:, None], tg["kick_ankle"][sel] + moved3,
                             tg["support"][ei] + anchor * moved3 + step_up)
        tgt_yaw = np.where(kicking, tg["foot_yaw"][sel], by)
        tgt_pitch = np.where(kicking, tg["kpitch"][sel], 0.0)
        _mix(pose, f"{side}_ankle", fi, pi, ww, tgt_ankle)
        _mix(pose, f"{side}_foot_yaw", fi, pi, ww, tgt_yaw, angle=True)
        _mix(pose, f"{side}_foot_pitch", fi, pi, ww, tgt_pitch)
        arm_w = 0.6 * ww
        _mix(pose, f"{side}_shoulder_flex", fi, pi, arm_w, np.where(kicking, arm_kick, arm_other))
        _mix(pose, f"{side}_shoulder_abd", fi, pi, arm_w, np.where(kicking, abd, abd_other))
        _mix(pose, f"{side}_elbow", fi, pi, arm_w, np.full(kf.shape, elbow))
