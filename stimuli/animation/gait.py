"""Locomotion: keyframe tables (running as in the paper, walking and standing beyond it).

The running table has 30 keyframes, a right step then a left step, moving the player 4.10 m;
keyframe ``k`` is annotated with its position gain ``gains[k]`` (m from keyframe 0). A posture
index in [0, 4.10) advances with the distance covered each frame (scaled to the stride of the
current speed, so that at full speed the index moves exactly by the distance, as in the paper),
and the pose is blended between the two nearest keyframes by proximity (inbetweening).

Keyframes are designed from the feet: during its stance a foot's flat position moves backwards
relative to the root exactly by the position gain, so the stance foot stays planted; it rolls
over the heel (walking) and the toe (both) by pivoting about those points, which therefore do
not move either. At run time the stance foot is additionally held where it touched down
(direction changes, speed changes), and the swing foot absorbs the difference.

Foot index 0 = left, 1 = right (as in ``Motion.kicks``).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from stimuli.animation import body, defaults as D

KEYS = ("flat_x", "pivot_dx", "ankle_z", "pitch", "contact", "shoulder_flex", "elbow", "abd")
BODY_KEYS = ("pelvis_z", "lean", "pelvis_twist", "torso_twist")


@dataclass(frozen=True)
class GaitTable:
    """A cyclic keyframe table. Per keyframe (K): ``gains`` (m); per keyframe and foot (K, 2):
    ``flat_x`` (flat-foot ankle position ahead of the root, m), ``pivot_dx``/``ankle_z`` (the
    ankle relative to the flat foot along the foot / its height, m), ``pitch`` (rad, toe down
    positive), ``contact`` (1 on the ground), ``shoulder_flex``, ``elbow``, ``abd`` (rad, per
    arm); per keyframe (K): ``pelvis_z``, ``lean``, ``pelvis_twist``, ``torso_twist``;
    ``lateral`` (2,) the feet's distance from the centre line (left +, right -)."""

    name: str
    length: float
    duty: float
    gains: np.ndarray
    arrays: dict
    lateral: np.ndarray

    @cached_property
    def columns(self) -> dict:
        """{key: [column]} ready for inbetweening (:class:`_Column`; one per foot for per-foot
        keys)."""
        return {k: ([_Column(v[:, 0]), _Column(v[:, 1])] if v.ndim == 2 else [_Column(v)])
                for k, v in self.arrays.items()}

    def at(self, phase: np.ndarray, keys=None) -> dict:
        """Blend the two keyframes nearest to ``phase`` in [0, 1) (posture index / length).

        The keyframe f- below the posture and f+ above it are weighted by proximity
        (inbetweening); ``keys`` limits the result to some parameters (float32)."""
        i0, a = _keyframe_index(np.asarray(phase % 1.0, np.float32), self.gains.size)
        out = {}
        for key in (self.arrays if keys is None else keys):
            vals = [np.broadcast_to(np.float32(c.at(i0, a)), i0.shape) for c in self.columns[key]]
            out[key] = np.stack(vals, -1) if len(vals) == 2 else vals[0]
        return out


def _pivot(offset, pitch):
    """Ankle relative to the flat foot when the foot pivots about the point ``offset`` (x, z)."""
    c, s = np.cos(pitch), np.sin(pitch)
    rx = offset[0] * c + offset[2] * s
    rz = -offset[0] * s + offset[2] * c
    return offset[0] - rx, offset[2] - rz


def _hermite(x0, x1, m0, m1, u):
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * x0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * x1
            + (u3 - u2) * m1)


def _smooth(u):
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def _build(name, length, duty, td_x, heel_pitch, heel_frac, toe_from, toe_pitch, swing_h,
           swing_tangent, pelvis_mid, pelvis_amp, lean, twist, arm_amp, arm_base, elbow_mid,
           elbow_amp, lateral, n=D.N_KEYFRAMES):
    phi = np.arange(n) / n
    gains = phi * length
    arr = {k: np.zeros((n, 2)) for k in KEYS}
    stance_len = duty * length
    for foot, offset in ((1, 0.0), (0, 0.5)):      # the right foot touches down at keyframe 0
        psi = (phi - offset) % 1.0
        for i, p in enumerate(psi):
            if p < duty:
                q = p / duty
                flat = td_x - p * length
                if q < heel_frac:
                    pitch = heel_pitch * (1 - _smooth(q / heel_frac))
                    dx, dz = _pivot(body.HEEL, pitch)
                elif q > toe_from:
                    pitch = toe_pitch * _smooth((q - toe_from) / (1 - toe_from))
                    dx, dz = _pivot(body.TOE, pitch)
                else:
                    pitch, dx, dz = 0.0, 0.0, 0.0
                arr["flat_x"][i, foot], arr["pivot_dx"][i, foot] = flat, dx
                arr["ankle_z"][i, foot] = body.ANKLE_HEIGHT + dz
                arr["pitch"][i, foot], arr["contact"][i, foot] = pitch, 1.0
            else:
                u = (p - duty) / (1 - duty)
                lo_dx, lo_dz = _pivot(body.TOE, toe_pitch)
                td_dx, td_dz = _pivot(body.HEEL, heel_pitch)
                x0 = td_x - stance_len + lo_dx
                x1 = td_x + td_dx
                m = -swing_tangent * length * (1 - duty)
                arr["flat_x"][i, foot] = _hermite(x0, x1, m, m, u)
                z0, z1 = body.ANKLE_HEIGHT + lo_dz, body.ANKLE_HEIGHT + td_dz
                arr["ankle_z"][i, foot] = z0 + (z1 - z0) * u + swing_h * np.sin(np.pi * u ** 0.75)
                arr["pitch"][i, foot] = toe_pitch + (heel_pitch - toe_pitch) * _smooth(u)
        # arms swing opposite to the legs: the left arm is forward when the right leg is
        sign = 1.0 if foot == 0 else -1.0
        wave = np.cos(2 * np.pi * (phi + 0.03))
        arr["shoulder_flex"][:, foot] = arm_base + sign * arm_amp * wave
        arr["elbow"][:, foot] = elbow_mid + sign * elbow_amp * wave
        arr["abd"][:, foot] = np.radians(8.0)
    mid_stance = duty / 2
    arr["pelvis_z"] = pelvis_mid + pelvis_amp * np.cos(4 * np.pi * (phi - mid_stance))
    arr["lean"] = np.full(n, lean)
    arr["pelvis_twist"] = twist * np.cos(2 * np.pi * phi)
    arr["torso_twist"] = -0.5 * twist * np.cos(2 * np.pi * phi)
    return GaitTable(name, length, duty, gains, arr, np.array([lateral, -lateral]))


RUN_TABLE = _build(
    "run", D.RUN_TABLE_LENGTH, duty=0.19, td_x=0.26, heel_pitch=np.radians(-4.0), heel_frac=0.1,
    toe_from=0.45, toe_pitch=np.radians(40.0), swing_h=0.42, swing_tangent=0.35,
    pelvis_mid=0.905, pelvis_amp=-0.025, lean=np.radians(12.0), twist=np.radians(7.0),
    arm_amp=np.radians(38.0), arm_base=np.radians(8.0), elbow_mid=np.radians(95.0),
    elbow_amp=np.radians(12.0), lateral=0.07)

WALK_TABLE = _build(
    "walk", D.WALK_TABLE_LENGTH, duty=0.62, td_x=0.30, heel_pitch=np.radians(-12.0),
    heel_frac=0.15, toe_from=0.6, toe_pitch=np.radians(30.0), swing_h=0.08, swing_tangent=0.05,
    pelvis_mid=0.915, pelvis_amp=0.012, lean=np.radians(3.0), twist=np.radians(5.0),
    arm_amp=np.radians(17.0), arm_base=np.radians(2.0), elbow_mid=np.radians(20.0),
    elbow_amp=np.radians(8.0), lateral=0.10)

# Standing: both feet flat beside each other, arms hanging (also the neutral pose).
STAND = {
    "flat_x": np.array([0.02, -0.02]), "pivot_dx": np.zeros(2),
    "ankle_z": np.full(2, body.ANKLE_HEIGHT), "pitch": np.zeros(2), "contact": np.ones(2),
    "shoulder_flex": np.radians([4.0, 4.0]), "elbow": np.radians([12.0, 12.0]),
    "abd": np.radians([7.0, 7.0]), "pelvis_z": body.PELVIS_HEIGHT - 0.01, "lean": np.radians(1.5),
    "pelvis_twist": 0.0, "torso_twist": 0.0,
}
STAND_LATERAL = np.array([0.12, -0.12])
TOE_OUT = np.radians(np.array([6.0, -6.0]))   # feet turned slightly outwards


def posture_advance(dist, stride):
    """Advance of the phase (posture index / table length) per frame, capped at 4.2 steps/s."""
    cap = D.CADENCE_CAP_STEPS_PER_S * D.FRAME_DT / 2.0   # two steps per gait cycle
    return np.minimum(dist / np.maximum(stride, 1e-3), cap)


def _ease(w, half=D.BLEND_HALF_WINDOW):
    """Triangular moving average over +-``half`` frames (axis 0), ends padded."""
    k = np.r_[np.arange(1, half + 2), np.arange(half, 0, -1)].astype(float)
    k /= k.sum()
    pad = np.concatenate([np.repeat(w[:1], half, 0), w, np.repeat(w[-1:], half, 0)])
    out = np.zeros_like(w)
    for i, ki in enumerate(k):
        out += ki * pad[i:i + w.shape[0]]
    return out


def _smoothstep(x, lo, hi):
    return _smooth((x - lo) / (hi - lo))


FOOT_OFFSET = np.array([0.5, 0.0])   # phase at which each foot (left, right) touches down


def _foot_phases(phase, duty_now):
    """Per foot: local phase (F, P, 2), stance flag, and the duty factor of the current step.

    The duty factor is frozen at each touchdown, so that a speed change cannot make a foot
    land twice in one step."""
    local = (phase[..., None] - FOOT_OFFSET) % 1.0
    td = np.ones(local.shape, bool)
    td[1:] = local[1:] < local[:-1]
    duty = np.empty(local.shape)
    for foot in (0, 1):
        idx = np.maximum(_ffill_index(td[..., foot]), 0)
        duty[..., foot] = np.take_along_axis(duty_now, idx, axis=0)
    return local, local < duty, duty


def _warp(local, duty, table):
    """Time-warp a foot's local phase so that its stance ends when the table's does."""
    st = local < duty
    return np.where(st, local / duty * table.duty,
                    table.duty + (local - duty) / (1.0 - duty) * (1.0 - table.duty))


FOOT_KEYS = ("flat_x", "pivot_dx", "ankle_z", "pitch")            # follow each foot's phase
BODY_AT = ("shoulder_flex", "elbow", "abd", "pelvis_z", "lean", "pelvis_twist", "torso_twist")


class _Column:
    """One keyframe column of a table, ready for inbetweening: values and steps to the next
    keyframe (float32), or the constant when it does not change."""

    def __init__(self, values):
        v = np.asarray(values, np.float64)
        self.const = float(v[0]) if np.ptp(v) == 0 else None
        self.v0 = v.astype(np.float32)
        self.dv = (np.roll(v, -1) - v).astype(np.float32)

    def at(self, i0, a):
        if self.const is not None:
            return self.const
        return self.v0.take(i0) + self.dv.take(i0) * a


def _keyframe_index(phase, k=D.N_KEYFRAMES):
    """Keyframe below ``phase`` in [0, 1) and the proximity weight of the one above."""
    x = phase * np.float32(k)
    i0 = np.minimum(x.astype(np.int64), k - 1)          # phase >= 0: truncation = floor
    return i0, x - i0.astype(np.float32)


def _merge_windows(start, end, player, foot):
    """Overlapping windows of one player as one (the later kick's supporting foot counts):
    a kick that follows before the previous one's window is over leaves nothing to step off
    from in between. Rows sorted by player, then start."""
    rows = []
    for i in np.lexsort((start, player)).tolist():
        s, e, pl, ft = int(start[i]), int(end[i]), int(player[i]), int(foot[i])
        if rows and rows[-1][2] == pl and s <= rows[-1][1]:
            if e >= rows[-1][1]:
                rows[-1][1], rows[-1][3] = e, ft
        else:
            rows.append([s, e, pl, ft])
    return rows


def _align_to_kicks(adv, phase, duty_now, align, phase_frame):
    """Extra phase advance (F, P) that brings each kick's supporting foot to its lift-off at the
    end of the kick's window, spread over the window.

    After a kick the kicking foot comes down and the supporting foot steps off, as a person
    runs on out of a kick; a gait whose phase ran on regardless would have the feet the other
    way round (the kicking foot lands while the supporting foot is lifted, two touchdowns in one
    frame). ``align`` = (start, end, player, foot) arrays: the window's first and last frame
    and the supporting foot. The correction is spread in proportion to the room there is
    (below the cadence cap to step faster, above 0 to step slower), so that it is a slightly
    faster or slower step in the condition without kick animation, never a jump or a step
    backwards; a window where neither way fits is left alone."""
    cap = D.CADENCE_CAP_STEPS_PER_S * D.FRAME_DT / 2.0
    extra = np.zeros_like(adv)
    f = adv.shape[0]
    offset = {}
    for s, e, pl, ft in _merge_windows(*(np.asarray(a, np.int64) for a in align)):
        e = min(e, f - 1)
        s = max(s, int(phase_frame))
        if e - s < 4:
            continue
        cur = (phase[e, pl] + offset.get(pl, 0.0)) % 1.0
        want = (FOOT_OFFSET[ft] + duty_now[e, pl]) % 1.0
        c = (want - cur) % 1.0
        a = adv[s + 1:e + 1, pl]
        # faster where there is room below the cap, slower where the gait advances at all
        room = {True: np.maximum(cap - a, 0.0), False: np.maximum(a, 0.0)}
        for cand in sorted((c, c - 1.0), key=abs):
            r = room[cand > 0]
            if abs(cand) <= r.sum():
                extra[s + 1:e + 1, pl] += cand * r / max(r.sum(), 1e-12)
                offset[pl] = offset.get(pl, 0.0) + cand
                break
    return extra


def gait_params(speed, dist, turn, travel_rel, phase0, phase_frame=0, align=None):
    """Blend standing, walking and running keyframes by speed for every frame and player.

    ``speed`` (F, P) m/s smoothed; ``dist`` (F, P) m covered since the previous frame;
    ``turn`` (F, P) |heading change| (rad) since the previous frame; ``travel_rel`` (F, P) the
    direction of travel relative to the body (rad); ``phase0`` (P,) the phase at frame
    ``phase_frame`` (default 0: the start phase; the live viewer chains windows at a later one).
    ``align`` (optional): kick windows (start, end, player, supporting foot) at whose end the
    supporting foot lifts off (:func:`_align_to_kicks`).
    Returns (params dict, phase (F, P), stride (F, P)). Per-foot parameters (the foot keys,
    arms, ``lateral``, ``contact``) are (2, F, P) arrays, left foot first; ``params["contact"]`` says which foot is in its
    stance.
    """
    side = 1.0 - (1.0 - D.SIDEWAYS_STRIDE) * np.abs(np.sin(travel_rel))
    # gait weights change gradually (at most ~1/7 per frame), whatever the log's speed does
    w_run = _ease(_smoothstep(speed, *D.RUN_SPEED))
    speed_eff = speed + D.TURN_STEP_M * _ease(turn) / D.FRAME_DT
    w_stand = _ease(1.0 - _smoothstep(speed_eff, *D.STAND_SPEED))
    sw, sr = D.walk_stride(speed) * side, D.run_stride(speed) * side
    stride = sw * (1 - w_run) + sr * w_run
    adv = posture_advance(dist + D.TURN_STEP_M * turn, stride)
    adv[0] = 0.0
    cum = np.cumsum(adv, axis=0)
    phase = (phase0[None, :] + cum - cum[int(phase_frame)][None, :]) % 1.0
    # both tables share the stance of the blended duty factor (time-warped to it)
    duty_now = WALK_TABLE.duty * (1 - w_run) + RUN_TABLE.duty * w_run
    if align is not None and len(align[0]):
        adv = adv + _align_to_kicks(adv, phase, duty_now, align, phase_frame)
        cum = np.cumsum(adv, axis=0)
        phase = (phase0[None, :] + cum - cum[int(phase_frame)][None, :]) % 1.0
    local, contact, duty = _foot_phases(phase, duty_now)
    # the result is walk * c_walk + run * c_run + stand * c_stand (the weights of blending
    # walk with run by w_run, then that with standing by w_stand), computed per parameter
    # column on (F, P) float32 arrays (offsets of a metre or so: micrometre precision)
    f32 = np.float32
    c_stand = w_stand.astype(f32)
    c_run = (w_run * (1.0 - w_stand)).astype(f32)
    coeffs = ((1.0 - w_stand).astype(f32) - c_run, c_run, c_stand)
    p = _body_params(phase, coeffs)
    p.update(_foot_params(local, duty, contact, sw, sr, coeffs))
    p["lateral"] = np.stack([_mix(coeffs, WALK_TABLE.lateral[i], RUN_TABLE.lateral[i],
                                  STAND_LATERAL[i]) for i in (0, 1)])
    p["contact"] = np.ascontiguousarray(np.moveaxis(contact, -1, 0))
    return p, phase, stride


def _mix(coeffs: tuple, walk, run, stand):
    """``walk * c_walk + run * c_run + stand * c_stand`` for ``coeffs = (c_walk, c_run,
    c_stand)``, (F, P) float32."""
    c_walk, c_run, c_stand = coeffs
    return walk * c_walk + run * c_run + np.float32(stand) * c_stand


def _body_params(phase: np.ndarray, coeffs: tuple) -> dict:
    """The arms' and the body's parameters (:data:`BODY_AT`), which follow the common phase.

    Parameters
    ----------
    phase
        (F, P) the gait phase.
    coeffs
        The blend weights of :func:`_mix`.

    Returns
    -------
    dict
        (F, P) float32 per parameter, (2, F, P) for the per-side ones.
    """
    cw, cr = WALK_TABLE.columns, RUN_TABLE.columns
    p = {}
    i0, a = _keyframe_index(phase.astype(np.float32))
    for k in BODY_AT:
        stand = np.ravel(STAND[k])
        vals = [_mix(coeffs, w.at(i0, a), r.at(i0, a), st) for w, r, st in zip(cw[k], cr[k], stand)]
        p[k] = np.stack(vals) if len(vals) == 2 else vals[0]
    return p


def _foot_params(local: np.ndarray, duty: np.ndarray, contact: np.ndarray, sw: np.ndarray,
                 sr: np.ndarray, coeffs: tuple) -> dict:
    """The feet's parameters (:data:`FOOT_KEYS`), each foot on its own (time-warped) phase.

    The stride scales the flat-foot position, and a slow run lifts the heels less than a
    sprint. Stance feet get the ankle from the blended pitch, pivoting about the heel
    (pitch < 0) or the toe (pitch > 0), so that the rolling foot keeps one point on the
    ground whatever the tables' blend (their pivots differ) and the heel lift of a slow run
    did to the ankle.

    Parameters
    ----------
    local, duty, contact
        (F, P, 2) from :func:`_foot_phases`.
    sw, sr
        (F, P) the walking and the running stride, m.
    coeffs
        The blend weights of :func:`_mix`.

    Returns
    -------
    dict
        (2, F, P) float32 per key, left foot first.
    """
    f32 = np.float32
    cw, cr = WALK_TABLE.columns, RUN_TABLE.columns
    scale_w = (sw / WALK_TABLE.length).astype(f32)
    scale_r = (sr / RUN_TABLE.length).astype(f32)
    lift = np.sqrt(np.clip(scale_r, 0, 1))
    feet = {k: np.empty((2,) + local.shape[:2], f32) for k in FOOT_KEYS}
    for foot in (0, 1):
        idx = []
        for t in (WALK_TABLE, RUN_TABLE):
            fp = (_warp(local[..., foot], duty[..., foot], t) + FOOT_OFFSET[foot]) % 1.0
            idx.append(_keyframe_index(fp.astype(f32)))
        for k in FOOT_KEYS:
            walk = cw[k][foot].at(*idx[0])
            run = cr[k][foot].at(*idx[1])
            if k == "flat_x":
                walk, run = walk * scale_w, run * scale_r
            elif k == "ankle_z":
                run = body.ANKLE_HEIGHT + (run - body.ANKLE_HEIGHT) * lift
            feet[k][foot] = _mix(coeffs, walk, run, STAND[k][foot])
    for foot in (0, 1):
        c = contact[..., foot]
        feet["pivot_dx"][foot][c], feet["ankle_z"][foot][c] = _stance_ankle(feet["pitch"][foot][c])
    return feet


def _stance_ankle(pitch):
    """(pivot_dx, ankle_z) of a stance foot at ``pitch`` (float32): it rolls about the heel
    (pitch < 0) or the toe (pitch > 0), which stay on the ground."""
    f32 = np.float32
    off = np.where(pitch < 0, f32(body.HEEL[0]), f32(body.TOE[0]))
    oz = f32(body.HEEL[2])                                     # heel and toe: same height
    cp, sp = np.cos(pitch), np.sin(pitch)
    return off - (off * cp + oz * sp), f32(body.ANKLE_HEIGHT) + oz - (-off * sp + oz * cp)


def scale_params(p, detail):
    """Gait parameters (as :func:`gait_params` returns them) scaled towards the neutral pose.

    Every parameter's deviation from the standing pose (:data:`STAND`: arm swing, elbows,
    trunk lean and twist, pelvis bob, the feet's path relative to the root and their pitch)
    is multiplied by ``detail`` in [0, 1]; the stance flags (``contact``: the timing of the
    steps) and the swing foot's height are kept (a foot moving low over the ground would
    slide: measured, it doubled the 99th percentile of sliding at 0.1), and a stance foot's
    ankle is recomputed from its scaled pitch, so that it still rolls about its heel or toe. :func:`world_pose` with ``hold=True`` then plants the
    stance feet exactly as at full detail. A new dict; ``p`` is not changed.
    """
    f32 = np.float32
    d = f32(detail)
    out = dict(p)
    for k in BODY_AT + ("flat_x", "pitch"):
        stand = np.asarray(STAND[k], f32)
        if stand.ndim:
            stand = stand[:, None, None]
        out[k] = (stand + d * (np.asarray(p[k], f32) - stand)).astype(f32)
    out["lateral"] = (STAND_LATERAL[:, None, None]
                      + float(detail) * (p["lateral"] - STAND_LATERAL[:, None, None]))
    contact = np.asarray(p["contact"], bool)
    pdx = d * np.asarray(p["pivot_dx"], f32)
    # the swing foot's lift is kept: a foot moving low over the ground would be sliding
    az = np.asarray(p["ankle_z"], f32).copy()
    pdx[contact], az[contact] = _stance_ankle(out["pitch"][contact])
    out["pivot_dx"], out["ankle_z"] = pdx, az
    return out


def neutral_params(shape):
    """The fixed neutral pose (conditions 'none' and 'kick'): standing, relative to the root.
    Laid out as :func:`gait_params` returns it."""
    p = {}
    for k, v in STAND.items():
        v = np.asarray(v, float)
        p[k] = (np.broadcast_to(v[:, None, None], (2,) + shape).copy() if v.ndim
                else np.full(shape, float(v)))
    p["lateral"] = np.broadcast_to(STAND_LATERAL[:, None, None], (2,) + shape).copy()
    return p


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _ffill_index(mask):
    """For each frame the index of the latest frame (<= it) where ``mask`` holds, else -1."""
    f = mask.shape[0]
    idx = np.where(mask, np.arange(f, dtype=np.int32)[:, None], np.int32(-1))
    return np.maximum.accumulate(idx, axis=0)


def _bfill_index(mask):
    """For each frame the index of the next frame (>= it) where ``mask`` holds, else F."""
    f = mask.shape[0]
    idx = np.where(mask, np.arange(f, dtype=np.int32)[:, None], np.int32(f))
    return np.minimum.accumulate(idx[::-1], axis=0)[::-1]


def _take(a, idx):
    """``a[idx[f, p], p]`` for (F, P) arrays: one gather along time per column (flat indices)."""
    return a.ravel().take(idx)


def world_pose(p, root, heading, travel, hold=True, breaks=None):
    """World pose parameters (dict of (F, P[, 3]) arrays) from blended gait parameters.

    The flat foot moves along the direction of ``travel`` (rad), sideways offsets follow the body
    ``heading`` (rad). With ``hold`` the stance foot stays exactly where it was put down (see
    :func:`_hold_feet`); ``breaks`` (F, P) bool marks frames after which nothing is held
    (server moves). Computed per coordinate on (F, P) arrays (numpy is far slower on short
    trailing axes).
    """
    f, n = heading.shape
    f32 = np.float32
    rx, ry = np.ascontiguousarray(root[..., 0]), np.ascontiguousarray(root[..., 1])
    # directions in float32: the trigonometry is several times faster, and the offsets are
    # at most a metre (sub-micrometre error)
    tr32, hd32 = travel.astype(f32), heading.astype(f32)
    ct, st = np.cos(tr32), np.sin(tr32)
    ch, sh = np.cos(hd32), np.sin(hd32)
    rel = tr32 - hd32
    pelvis_z = np.asarray(p["pelvis_z"], f32)
    out = {
        "pelvis_yaw": heading + p["pelvis_twist"],
        "torso_yaw": heading + p["torso_twist"],
        # leaning into the run only when running forwards (upright when backing off)
        "torso_lean": p["lean"] * (0.5 + 0.5 * np.cos(rel)),
    }
    # sideways the feet step wider apart, so that they pass each other less
    wide = 1.0 + 0.8 * np.abs(np.sin(rel))
    feet = []
    for foot in (0, 1):
        # the table's foot, following the root
        fyaw_t = heading + TOE_OUT[foot]
        cf, sf = np.cos(fyaw_t.astype(f32)), np.sin(fyaw_t.astype(f32))
        fx, pdx = p["flat_x"][foot], p["pivot_dx"][foot]
        lat = p["lateral"][foot] * wide
        ox, oy = fx * ct - lat * sh, fx * st + lat * ch          # flat foot from the root
        feet.append({"fx": rx + ox, "fy": ry + oy, "pdx": pdx, "yaw": fyaw_t,
                     "tx": rx + (ox + pdx * cf), "ty": ry + (oy + pdx * sf),
                     "az": np.ascontiguousarray(p["ankle_z"][foot]), "pitch": p["pitch"][foot],
                     "contact": p["contact"][foot] > 0.5})
    if hold:
        pelvis_z = _hold_feet(feet, rx, ry, pelvis_z, out["pelvis_yaw"], breaks)
    out["pelvis"] = np.stack([rx, ry, pelvis_z], -1)
    for foot, side in ((0, "l"), (1, "r")):
        ft = feet[foot]
        out[f"{side}_ankle"] = np.stack([ft.get("ax", ft["tx"]), ft.get("ay", ft["ty"]), ft["az"]], -1)
        out[f"{side}_foot_yaw"] = ft.get("fyaw", ft["yaw"])
        out[f"{side}_foot_pitch"] = np.array(p["pitch"][foot])
        out[f"{side}_shoulder_flex"] = np.array(p["shoulder_flex"][foot])
        out[f"{side}_elbow"] = np.array(p["elbow"][foot])
        out[f"{side}_shoulder_abd"] = np.array(p["abd"][foot])
        out[f"{side}_contact"] = ft["contact"]
    return out


def _hold_feet(feet, rx, ry, pelvis_z, hip_yaw, breaks):
    """Plant the stance feet; returns the pelvis height (lowered where a leg needs the reach).

    Each stance foot stays in one spot (turned as it touched down): the mean of the table's
    stance-foot positions over the stance. Where the body's motion and the table's agree
    (steady running) that is the touchdown spot; where they do not (rcssserver's dashes from
    standstill, stops, sudden turns) it is the spot the hip reaches best during the whole
    stance, a step placed where the body is going. Where the hip still is too far from it,
    the knees bend (the pelvis is lowered, smoothly, by at most ``MAX_CROUCH_M``). A stance
    whose mean spot is out of reach somewhere even so is held at its touchdown spot instead,
    and where that gets out of reach the foot lifts off early (low, ``EARLY_LIFT_M``): its
    next step starts there. The swing foot fades from the offset of the stance it left to
    that of the stance it goes to and clears the ground in proportion to how far it goes.
    ``feet``: per foot dicts of the table's foot (``ax``, ``ay``, ``fyaw``, ``az`` and
    ``contact`` filled in or replaced in place). One pass, numpy on (F, P) arrays.
    """
    f, n = rx.shape
    f32 = np.float32
    stance_break = np.zeros((f, n), bool) if breaks is None else breaks
    # frames between two breaks share an epoch: no offset is carried across a break
    epoch = np.cumsum(stance_break, axis=0, dtype=np.int32)
    hip_cos, hip_sin = np.cos(hip_yaw.astype(f32)), np.sin(hip_yaw.astype(f32))
    reach2 = (body.LEG_REACH - 0.005) ** 2
    crouch = np.zeros((f, n), f32)
    for foot, ft in enumerate(feet):
        side_sign = 1.0 if foot == 0 else -1.0
        hip_x = rx - side_sign * body.HIP_HALF_WIDTH * hip_sin
        hip_y = ry + side_sign * body.HIP_HALF_WIDTH * hip_cos
        needed = _plant_stance(ft, hip_x, hip_y, pelvis_z, stance_break, reach2)
        np.maximum(crouch, needed, out=crouch)
    crouch = np.minimum(crouch, D.MAX_CROUCH_M)
    if crouch.any():
        pelvis_z = pelvis_z - _bend_knees(crouch).astype(f32)
    for ft in feet:
        contact = _lift_unreachable(ft, pelvis_z, reach2)
        held_ax, held_ay = ft["ax"], ft["ay"]
        lift_frame, touch_frame, swing = _swing_fade(ft, contact, epoch)
        _swing_height(ft, held_ax, held_ay, lift_frame, touch_frame, swing)
        ft["contact"] = contact
    return pelvis_z


def _plant_stance(ft: dict, hip_x, hip_y, pelvis_z, stance_break, reach2: float) -> np.ndarray:
    """Hold one foot at its spot through every stance; the crouch each frame needs for it.

    The spot is the mean of the table's positions over the stance; a stance whose mean spot
    the hip cannot reach at some frame even crouching (it spans a dash from standstill, say)
    is held at its touchdown spot instead, until the foot lifts early
    (:func:`_lift_unreachable`).

    Parameters
    ----------
    ft
        The foot's dict: ``contact``, ``fx``, ``fy``, ``yaw``, ``pdx``, ``az`` are read;
        ``ax``, ``ay``, ``fyaw``, ``held``, ``start`` (the stance's first frame, -1 before
        any) and ``hip_dist2`` (squared horizontal hip-to-ankle distance) are set.
    hip_x, hip_y
        (F, P) this side's hip.
    pelvis_z
        (F, P) pelvis height before any crouch.
    stance_break
        (F, P) bool: frames at which a stance starts anew (server moves, glides).
    reach2
        The leg's squared reach.

    Returns
    -------
    numpy.ndarray
        (F, P) how far the pelvis must be lowered for the hip to reach the held ankle (0
        where the foot is not held).
    """
    f, n = hip_x.shape
    f32 = np.float32
    cols = np.arange(n)[None, :]
    held, start, stance_first, stance_last = _stances(ft["contact"], stance_break)
    fyaw = _take(ft["yaw"], stance_first * n + cols)
    foot_cos, foot_sin = np.cos(fyaw.astype(f32)), np.sin(fyaw.astype(f32))
    inv_len = 1.0 / (stance_last - stance_first + 1)
    # flat indices of the stance's first frame and of the frame after its last (cumsum rows)
    first_at, after_at = stance_first * n + cols, (stance_last + 1) * n + cols
    spot = []
    for c in (ft["fx"], ft["fy"]):
        cum = np.zeros((f + 1, n))
        np.cumsum(c, axis=0, out=cum[1:])
        spot.append((_take(cum, after_at) - _take(cum, first_at)) * inv_len)
    ax = spot[0] + ft["pdx"] * foot_cos
    ay = spot[1] + ft["pdx"] * foot_sin
    hip_dist2 = (ax - hip_x) ** 2 + (ay - hip_y) ** 2
    ankle_dz = ft["az"] - (pelvis_z - D.MAX_CROUCH_M)
    misses = np.zeros((f + 1, n), np.int32)
    np.cumsum(held & (hip_dist2 + ankle_dz * ankle_dz > reach2), axis=0, out=misses[1:])
    unreachable = held & (_take(misses, after_at) > _take(misses, first_at))
    if unreachable.any():
        ax = np.where(unreachable, _take(ft["fx"], first_at) + ft["pdx"] * foot_cos, ax)
        ay = np.where(unreachable, _take(ft["fy"], first_at) + ft["pdx"] * foot_sin, ay)
        hip_dist2 = (ax - hip_x) ** 2 + (ay - hip_y) ** 2
    # the pelvis height at which the hip just reaches the held ankle
    reach_height = ft["az"] + np.sqrt(np.maximum(reach2 - hip_dist2, 0.0))
    ft.update(ax=ax, ay=ay, fyaw=fyaw, held=held, start=start, hip_dist2=hip_dist2)
    return np.where(held, pelvis_z - reach_height, 0.0)


def _stances(contact: np.ndarray, stance_break: np.ndarray) -> tuple:
    """The stance every contact frame belongs to.

    Parameters
    ----------
    contact
        (F, P) bool, the foot on the ground (the table's).
    stance_break
        (F, P) bool, frames at which a stance starts anew.

    Returns
    -------
    held : numpy.ndarray
        (F, P) bool, in a stance.
    start : numpy.ndarray
        (F, P) the latest stance start at or before each frame (-1 before any).
    stance_first, stance_last : numpy.ndarray
        (F, P) the first and last frame of the frame's stance (the frame itself outside).
    """
    f = contact.shape[0]
    frame = np.arange(f)[:, None]
    touchdown = contact.copy()
    touchdown[1:] &= ~contact[:-1]
    begin = touchdown | stance_break
    start = _ffill_index(begin)
    held = contact & (start >= 0)
    last = contact.copy()
    last[:-1] &= ~(contact[1:] & ~begin[1:])            # the stance's last frame
    end = _bfill_index(last)
    stance_first = np.where(held, start, frame)
    stance_last = np.where(held, np.minimum(end, f - 1), frame)
    return held, start, stance_first, stance_last


def _bend_knees(crouch: np.ndarray) -> np.ndarray:
    """The crouch smoothed: a running maximum over +-h frames, then a triangular mean over
    +-h (``h = BLEND_HALF_WINDOW``), so that it is never below the crouch needed at any frame.
    """
    h = D.BLEND_HALF_WINDOW
    wide = crouch.copy()
    for d in range(1, h + 1):
        np.maximum(wide[d:], crouch[:-d], out=wide[d:])
        np.maximum(wide[:-d], crouch[d:], out=wide[:-d])
    return _ease(wide)


def _lift_unreachable(ft: dict, pelvis_z, reach2: float) -> np.ndarray:
    """The foot's contact, ended early where even the bent leg cannot reach the held ankle.

    A foot that cannot be reached lifts off: its next step starts now (the swing to the next
    stance spot, in the air).

    Parameters
    ----------
    ft
        The foot's dict after :func:`_plant_stance`.
    pelvis_z
        (F, P) the pelvis height, crouch included.
    reach2
        The leg's squared reach.

    Returns
    -------
    numpy.ndarray
        (F, P) bool contact.
    """
    contact = ft["contact"]
    ankle_dz = ft["az"] - pelvis_z
    over = contact & (ft["hip_dist2"] + ankle_dz * ankle_dz > reach2)
    if over.any():
        let_go = ft["held"] & (_ffill_index(over) >= ft["start"])
        contact = contact & ~let_go
    return contact


def _swing_fade(ft: dict, contact: np.ndarray, epoch: np.ndarray) -> tuple:
    """Move the swing foot from the offset of the stance it left to that of the next.

    The swing foot fades from the held foot's offset from the table at the lift-off to the
    next stance's offset at the touchdown (each only without a server move between).
    ``ft``'s ``ax``, ``ay`` and ``fyaw`` are replaced in the swing frames.

    Parameters
    ----------
    ft
        The foot's dict after :func:`_plant_stance` (``tx``, ``ty``, ``yaw``: the table's).
    contact
        (F, P) from :func:`_lift_unreachable`.
    epoch
        (F, P) the number of stance breaks so far.

    Returns
    -------
    lift_frame : numpy.ndarray
        (F, P) the last contact frame before each swing frame (0 outside swings).
    touch_frame : numpy.ndarray
        (F, P) the next contact frame (F when none follows).
    swing : numpy.ndarray
        (F, P) bool, in the air after a contact.
    """
    f, n = contact.shape
    f32 = np.float32
    frame = np.arange(f)[:, None]
    cols = np.arange(n)[None, :]
    ax, ay, fyaw = ft["ax"], ft["ay"], ft["fyaw"]
    tx, ty, fyaw_t = ft["tx"], ft["ty"], ft["yaw"]
    last = _ffill_index(contact)
    touch_frame = _bfill_index(contact)
    swing = ~contact & (last >= 0)
    lift_frame = np.where(swing, last, 0)
    swing_len = np.where(touch_frame < f, touch_frame - lift_frame, 8)
    # (float32 from here: fractions and offsets of a metre)
    progress = _smooth((frame - lift_frame).astype(f32) / np.maximum(swing_len, 1).astype(f32))
    lift_at = lift_frame * n + cols
    touch_at = np.minimum(touch_frame, f - 1) * n + cols
    fade_out = np.where(swing & (_take(epoch, lift_at) == epoch), f32(1.0) - progress, f32(0.0))
    fade_in = np.where(swing & (touch_frame < f) & (_take(epoch, touch_at) == epoch), progress,
                       f32(0.0))
    off_x, off_y, off_yaw = ax - tx, ay - ty, _wrap((fyaw - fyaw_t).astype(f32))
    ft["ax"] = np.where(swing, tx + _take(off_x, lift_at) * fade_out
                        + _take(off_x, touch_at) * fade_in, ax)
    ft["ay"] = np.where(swing, ty + _take(off_y, lift_at) * fade_out
                        + _take(off_y, touch_at) * fade_in, ay)
    ft["fyaw"] = np.where(swing, fyaw_t + _take(off_yaw, lift_at) * fade_out
                          + _take(off_yaw, touch_at) * fade_in, fyaw)
    return lift_frame, touch_frame, swing


def _swing_height(ft: dict, held_ax: np.ndarray, held_ay: np.ndarray, lift_frame: np.ndarray,
                  touch_frame: np.ndarray, swing: np.ndarray) -> None:
    """Lift the swing foot: it clears the ground in proportion to how far it goes.

    From stance spot to stance spot (a slow step, an early lift-off); standing feet that
    hardly move stay down. Quickly: 0.7 of the clearance one frame from the ground, all of
    it from two frames on. A foot lifted early rises from its stance height, and lower
    (``EARLY_LIFT_M``: a shuffle, not a new step). ``ft["az"]`` is replaced.

    Parameters
    ----------
    ft
        The foot's dict after :func:`_swing_fade` (``contact`` still the table's).
    held_ax, held_ay
        (F, P) the held ankle before :func:`_swing_fade`.
    lift_frame, touch_frame, swing
        From :func:`_swing_fade`.
    """
    f, n = swing.shape
    f32 = np.float32
    frame = np.arange(f)[:, None]
    cols = np.arange(n)[None, :]
    lift_at = lift_frame * n + cols
    touch_at = np.minimum(touch_frame, f - 1) * n + cols
    travel = np.hypot(_take(ft["ax"], touch_at) - _take(held_ax, lift_at),
                      _take(ft["ay"], touch_at) - _take(held_ay, lift_at))
    clear = D.SWING_CLEARANCE_M * np.minimum(travel / D.SWING_CLEARANCE_TRAVEL_M, 1.0)
    near = np.minimum(frame - lift_frame, np.where(touch_frame < f, touch_frame - frame, f))
    bump = np.where(swing, clear * np.sqrt(np.minimum(near, 2) * 0.5), 0.0).astype(f32)
    early = swing & ft["contact"]
    az = np.where(early, ft["az"] + np.minimum(bump, f32(D.EARLY_LIFT_M)), ft["az"])
    # elsewhere the lowest corner of the (pitched) foot clears the ground by the bump
    lift = swing & ~early & (bump > 0)
    az[lift] = np.maximum(az[lift], bump[lift] - body.foot_lowest_offset(ft["pitch"][lift]))
    ft["az"] = az


def keep_above_ground(pose):
    """Raise ankle targets so that no corner of a foot box is below the ground."""
    for side in ("l", "r"):
        low = body.foot_lowest_offset(pose[f"{side}_foot_pitch"])
        a = pose[f"{side}_ankle"]
        a[..., 2] = np.maximum(a[..., 2], -low)


def limit_foot_speed(pose, max_step=D.MAX_FOOT_STEP_M, free=None, anchors=None, passes=40):
    """Let no foot move more than ``max_step`` (m) relative to the pelvis between two frames.

    Quick accelerations of the log (0 to 9 m/s within a cycle) or quick kicks would otherwise
    fling a foot. ``free`` (F, P) bool marks frames that may be jumped into (server moves);
    ``anchors`` (F, P, 2) bool marks feet that must stay exactly where they are (kick
    contacts): before an anchor the foot is pulled towards it instead. Vectorised passes over
    all frames (each fixes the violations it finds, later passes only on the feet that still
    have some); feet still violating after ``passes`` are finished frame by frame.
    """
    pel = pose["pelvis"]
    f, n = pel.shape[:2]
    if f < 2:
        return
    rel, turn = _foot_middles(pose)
    before = rel.copy()
    tile = lambda a: np.broadcast_to(a[:, None, :], (a.shape[0], 2, n)).reshape(a.shape[0], 2 * n)  # noqa: E731
    jump_ok = np.zeros((f - 1, 2 * n), bool) if free is None else tile(free[1:])
    anc = (np.zeros((f, 2 * n), bool) if anchors is None
           else np.ascontiguousarray(anchors.transpose(0, 2, 1)).reshape(f, 2 * n))
    # the middle's limit leaves room for the heel's and toe's own turn (joints at most
    # MAX_JOINT_STEP_M), but never below half the limit
    ms = tile(np.broadcast_to(np.asarray(max_step, float), (f, n)))
    ms = np.maximum(np.minimum(ms, D.MAX_JOINT_STEP_M - turn.reshape(f, 2 * n)), 0.5 * ms)
    changed, finished, cols = _limit_in_passes(rel, ms, jump_ok, anc, passes)
    if not finished:
        # long chains (rare): finish the offending feet frame by frame
        for k in range(1, f):
            st = rel[:, k, cols] - rel[:, k - 1, cols]
            d = np.sqrt((st * st).sum(0))
            mk = ms[k, cols]
            keep = anc[k, cols] | jump_ok[k - 1, cols] | (d <= mk * 1.0001)
            rel[:, k, cols] = np.where(keep, rel[:, k, cols],
                                       rel[:, k - 1, cols] + st * (mk / np.maximum(d, 1e-12)))
    if changed:
        delta = (rel - before).reshape(3, f, 2, n)
        for i, s in enumerate("lr"):
            pose[f"{s}_ankle"] = pose[f"{s}_ankle"] + np.stack([delta[c, :, i] for c in range(3)], -1)


def _foot_middles(pose: dict) -> tuple[np.ndarray, np.ndarray]:
    """The middle of each foot relative to the pelvis, and how far heel and toe turn about it.

    The foot also turns and pitches: :func:`limit_foot_speed` limits the middle of the foot
    (heel and toe stay within a few cm of it) and moves the ankle with it.

    Parameters
    ----------
    pose
        The pose arrays (``pelvis``, ``{l,r}_ankle``, ``_foot_yaw``, ``_foot_pitch``).

    Returns
    -------
    rel : numpy.ndarray
        (3, F, 2 P) per coordinate, columns (foot, player): the middle minus the pelvis.
    turn : numpy.ndarray
        (F, 2, P) the most heel or toe move about the middle into each frame.
    """
    pel = pose["pelvis"]
    f, n = pel.shape[:2]
    mid = 0.5 * (body.TOE + body.HEEL)
    rel = np.empty((3, f, 2, n))
    turn = np.empty((f, 2, n))
    for i, s in enumerate("lr"):
        yaw, pitch = pose[f"{s}_foot_yaw"], pose[f"{s}_foot_pitch"]
        off = body.yaw_pitch_xyz(yaw, pitch, mid)
        ank = pose[f"{s}_ankle"]
        for c in range(3):
            rel[c, :, i, :] = ank[..., c] - pel[..., c] + off[c]
        turn[:, i] = 0.0
        for end in (body.TOE - mid, body.HEEL - mid):
            e = body.yaw_pitch_xyz(yaw, pitch, end)
            d = np.sqrt(sum((c[1:] - c[:-1]) ** 2 for c in e))
            np.maximum(turn[1:, i], d, out=turn[1:, i])
    return rel.reshape(3, f, 2 * n), turn


def _limit_in_passes(rel: np.ndarray, ms: np.ndarray, jump_ok: np.ndarray, anc: np.ndarray,
                     passes: int) -> tuple[bool, bool, np.ndarray]:
    """Vectorised passes over all frames, each fixing the too-long steps it finds.

    Later passes run only on the feet that still have some. A step too long is shortened
    by moving the later frame, or, into an anchor, the earlier one (pulled towards it).

    Parameters
    ----------
    rel
        (3, F, C) the feet's middles (changed in place).
    ms
        (F, C) the limit of a move into each frame.
    jump_ok
        (F-1, C) moves into frame k + 1 that may jump.
    anc
        (F, C) anchored feet.
    passes
        At most this many passes.

    Returns
    -------
    changed : bool
        Some step was shortened.
    finished : bool
        No step is too long any more.
    cols : numpy.ndarray
        The columns still in work (those to finish frame by frame when not finished).
    """
    cols = np.arange(rel.shape[2])
    sub, m_k, j_ok, an = rel, ms[1:], jump_ok, anc      # the limit of a move into frame k is frame k's
    changed, finished = False, False
    for _ in range(passes):
        step = sub[:, 1:] - sub[:, :-1]
        dist = np.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2])
        over = (dist > m_k * 1.0001) & ~j_ok
        busy = over.any(axis=0)
        if not busy.any():
            finished = True
            break
        changed = True
        if not busy.all():              # go on with the feet that still violate
            if sub is not rel:
                rel[:, :, cols] = sub
            cols = cols[busy]
            sub, step, dist, over = rel[:, :, cols], step[:, :, busy], dist[:, busy], over[:, busy]
            m_k, j_ok, an = ms[1:, cols], jump_ok[:, cols], anc[:, cols]
        scale = m_k / np.maximum(dist, 1e-12)
        fwd = over & ~an[1:]
        bwd = over & an[1:] & ~an[:-1]
        nxt = sub[:, :-1] + step * scale
        prv = sub[:, 1:] - step * scale
        sub[:, 1:] = np.where(fwd, nxt, sub[:, 1:])
        sub[:, :-1] = np.where(bwd, prv, sub[:, :-1])
    if sub is not rel:
        rel[:, :, cols] = sub
    return changed, finished, cols


def limit_foot_turn(pose, max_deg=D.MAX_FOOT_TURN_DEG_PER_FRAME, anchors=None, passes=8):
    """Let no foot turn (yaw) more than ``max_deg`` per frame, keeping ``anchors`` (F, P, 2)
    exact (kick contacts): a kick's foot and the next kick's supporting foot may point far
    apart. A few vectorised passes, then frame by frame (forward, and backward towards the
    anchors) for the feet that still turn too fast."""
    lim = np.radians(max_deg)
    tol = lim * 1.0001
    yaw = np.unwrap(np.stack([pose["l_foot_yaw"], pose["r_foot_yaw"]], -1), axis=0)
    f = yaw.shape[0]
    if f < 2:
        return
    anc = np.zeros(yaw.shape, bool) if anchors is None else anchors
    changed = False
    for _ in range(passes):
        d = yaw[1:] - yaw[:-1]
        over = np.abs(d) > tol
        if not over.any():
            break
        changed = True
        fwd = over & ~anc[1:]
        bwd = over & anc[1:] & ~anc[:-1]
        c = np.clip(d, -lim, lim)
        yaw[1:] = np.where(fwd, yaw[:-1] + c, yaw[1:])
        yaw[:-1] = np.where(bwd, yaw[1:] - c, yaw[:-1])
    else:
        bad = (np.abs(np.diff(yaw, axis=0)) > tol).any(axis=0)          # (P, 2)
        for pi, fi in zip(*np.nonzero(bad)):
            y = yaw[:, pi, fi].tolist()
            a = anc[:, pi, fi].tolist()
            for k in range(1, f):                       # forward: lag behind, not past anchors
                st = y[k] - y[k - 1]
                if not a[k] and abs(st) > lim:
                    y[k] = y[k - 1] + (lim if st > 0 else -lim)
            for k in range(f - 1, 0, -1):               # backward: arrive at the anchors
                st = y[k] - y[k - 1]
                if not a[k - 1] and abs(st) > lim:
                    y[k - 1] = y[k] - (lim if st > 0 else -lim)
            yaw[:, pi, fi] = y
    if changed:
        pose["l_foot_yaw"], pose["r_foot_yaw"] = yaw[..., 0], yaw[..., 1]
