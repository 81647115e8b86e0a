"""Orientation: a smoothed body direction, the head direction of the log, the direction of travel.

rcssserver lets a player zig-zag with 5 direction changes or spin 5 pirouettes per second. The
drawn body direction is therefore a weighted circular mean over the cycles c-2 .. c+2 around
each frame (the look-ahead), taken on the angle unwrapped along time so that the -180/180 wrap
does no harm and a sudden half turn becomes a quick turn rather than a jump.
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


def circular_smooth(angle_rad, weights=D.HEADING_WEIGHTS):
    """Weighted mean direction over a centred window of frames (axis 0), ends clamped.

    The angles are first unwrapped along time (each step taken the short way round, so the
    -180/180 wrap does no harm), then averaged with ``weights``: a sudden 180 deg turn of the
    log becomes a turn over the window (at most 36 deg per frame with the default weights)
    instead of a jump. Returns (smoothed angles (F, P) rad in [-pi, pi), resultant length
    (F, P) of the unit vectors in the window: 1 = all agree, ~0 = pirouettes/zig-zags).
    """
    w = np.asarray(weights, float)
    w = w / w.sum()
    un = np.unwrap(angle_rad, axis=0)
    mean = _window_mean(un, w)
    r = np.hypot(_window_mean(np.cos(angle_rad), w), _window_mean(np.sin(angle_rad), w))
    return wrap(rate_limit(mean)), r


def rate_limit(angle_rad, max_deg_per_frame=D.MAX_TURN_DEG_PER_FRAME):
    """Follow an (unwrapped) angle sequence turning at most ``max_deg_per_frame`` per frame.

    Each frame lags behind as little as the limit allows (a forward pass along axis 0). Where
    the input turns slowly enough the output is the input, so the pass only walks the episodes
    from a too-fast step until the output has caught up again (a few frames each, found with
    numpy), not whole columns."""
    lim = np.radians(max_deg_per_frame)
    tol = lim * 1.0001
    x = np.asarray(angle_rad, dtype=np.float64)
    out = np.array(x, copy=True)
    f = x.shape[0]
    if f < 2:
        return out
    over = np.abs(np.diff(x, axis=0)) > tol
    cols, rows = np.nonzero(over.reshape(f - 1, -1).T)    # sorted by column, then frame
    if rows.size == 0:
        return out
    xt, ot = x.reshape(f, -1).T, out.reshape(f, -1).T       # views: a column is contiguous-ish
    bounds = np.searchsorted(cols, np.arange(xt.shape[0] + 1))
    for c in np.unique(cols).tolist():
        xs, o = xt[c], ot[c]
        done = 0                                   # frames before this are final
        for k in (rows[bounds[c]:bounds[c + 1]] + 1).tolist():
            if k < done:
                continue
            prev = float(o[k - 1])
            while k < f:
                step = xs[k] - prev
                if step > tol:
                    prev += lim
                elif step < -tol:
                    prev -= lim
                else:
                    break                          # caught up: the output is the input again
                o[k] = prev
                k += 1
            done = k + 1
    return out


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
