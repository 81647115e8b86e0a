"""Orientation: a smoothed body direction, the head direction of the log, the direction of travel.

rcssserver lets a player zig-zag with 5 direction changes or spin 5 pirouettes per second. The
drawn body direction is therefore a weighted circular mean (of unit vectors, so the -180/180 wrap
does no harm) over the cycles c-2 .. c+2 around each frame (the look-ahead); where the mean is
ill-defined (opposite directions cancel: pirouettes) the last well-defined direction is kept.
The head always follows the log's actual direction, body + neck.
"""
from __future__ import annotations

import numpy as np

from stimuli.animation import defaults as D


def wrap(a):
    """Angles (rad) wrapped into [-pi, pi)."""
    return (a + np.pi) % (2 * np.pi) - np.pi


def frames_from_cycles_angle(cyc_rad):
    """(2C-1, P) frame angles from (C, P) cycle angles: cycle frames exact, midway frames on the
    shorter arc between the two neighbours."""
    c = cyc_rad.shape[0]
    out = np.empty((2 * c - 1,) + cyc_rad.shape[1:])
    out[0::2] = cyc_rad
    out[1::2] = cyc_rad[:-1] + 0.5 * wrap(cyc_rad[1:] - cyc_rad[:-1])
    return wrap(out)


def circular_smooth(angle_rad, weights=D.HEADING_WEIGHTS, min_resultant=D.HEADING_MIN_RESULTANT):
    """Weighted circular mean over a centred window of frames (axis 0), ends clamped.

    Returns (smoothed angles (F, P) rad, resultant length (F, P) in [0, 1]). Frames whose
    resultant is below ``min_resultant`` keep the previous well-defined direction.
    """
    w = np.asarray(weights, float)
    w = w / w.sum()
    h = w.size // 2
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    cp = np.concatenate([np.repeat(c[:1], h, 0), c, np.repeat(c[-1:], h, 0)])
    sp = np.concatenate([np.repeat(s[:1], h, 0), s, np.repeat(s[-1:], h, 0)])
    f = angle_rad.shape[0]
    mc = np.zeros_like(c)
    ms = np.zeros_like(s)
    for i, wi in enumerate(w):
        mc += wi * cp[i:i + f]
        ms += wi * sp[i:i + f]
    r = np.hypot(mc, ms)
    out = np.arctan2(ms, mc)
    bad = r < min_resultant
    if bad.any():
        good = ~bad
        good[0] = True                       # the first frame always has a direction
        out[0] = np.where(bad[0], angle_rad[0], out[0])
        idx = np.where(good, np.arange(f)[:, None], 0)
        idx = np.maximum.accumulate(idx, axis=0)
        out = np.take_along_axis(out, idx, axis=0)
    return out, r


def travel(root, heading, dt=D.FRAME_DT, window=D.HEADING_WEIGHTS, teleport=D.TELEPORT_M):
    """Speed along the path (m/s), per-frame distance (m), and direction of travel (rad).

    ``root`` (F, P, 2). The speed is the windowed mean of the per-frame path length (so a
    zig-zagging player still runs); the direction is that of the windowed mean velocity, or the
    body ``heading`` where the player hardly moves. Jumps longer than ``teleport`` per cycle
    (server 'move's) count as no distance.
    """
    d = np.zeros(root.shape[:2])
    step = np.diff(root, axis=0)
    dist = np.hypot(step[..., 0], step[..., 1])
    jump = dist > teleport / 2
    dist = np.where(jump, 0.0, dist)
    step = np.where(jump[..., None], 0.0, step)
    d[1:] = dist
    v = np.zeros(root.shape)
    v[1:] = step
    if root.shape[0] > 1:            # the first frame has no predecessor: copy the second
        d[0], v[0] = d[1], v[1]
    sm_d, sm_v = _window_mean(d, window), _window_mean(v, window)
    speed = sm_d / dt
    vmag = np.hypot(sm_v[..., 0], sm_v[..., 1]) / dt
    direction = np.where(vmag > 0.2, np.arctan2(sm_v[..., 1], sm_v[..., 0]), heading)
    return speed, d, direction


def _window_mean(x, weights):
    """Weighted centred moving average along axis 0, ends padded with the edge values."""
    w = np.asarray(weights, float)
    w = w / w.sum()
    h = w.size // 2
    f = x.shape[0]
    xp = np.concatenate([np.repeat(x[:1], h, 0), x, np.repeat(x[-1:], h, 0)])
    out = np.zeros_like(x)
    for i, wi in enumerate(w):
        out += wi * xp[i:i + f]
    return out


def head_limits(head_yaw, body_yaw, limit_deg=D.NECK_LIMIT_DEG):
    """The drawn head direction: the log's, but at most ``limit_deg`` away from the body."""
    lim = np.radians(limit_deg)
    return body_yaw + np.clip(wrap(head_yaw - body_yaw), -lim, lim)
