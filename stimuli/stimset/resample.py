"""Clips at any frame rate from the 20 Hz animation: the motion sampled at times k / fps.

Frame k of a clip at ``fps`` frames/s shows the motion at time ``t = k / fps`` s. Between two
animation frames (0.05 s apart) positions (joints, roots, ball, camera eye and target) and the
field of view are interpolated linearly and angles (heading, head yaw) along the shorter arc;
no animation frame is simply dropped or repeated. Over 0.05 s a limb turns by a few degrees,
so straight interpolation of joint positions shortens a bone by well under 1 % mid-way.
At the animation's own rate (20) the motion is returned unchanged, frame for frame.
"""
from __future__ import annotations

import copy

import numpy as np

from stimuli.render import defaults as D


def sample_points(n_source: int, fps: float, n_out: int | None = None,
                  source_fps: float = D.FPS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For output frames k = 0..n_out-1: source frames (i0, i1) and weights a of i1.

    ``n_out`` defaults to the frames that fit in the source's duration (n_source / source_fps
    seconds); times beyond the last source frame hold it.
    """
    if n_out is None:
        n_out = int(n_source * fps // source_fps)
    u = np.arange(n_out, dtype=np.float64) * (source_fps / fps)
    i0 = np.floor(u + 1e-9).astype(np.int64)
    a = u - i0
    a[np.abs(a) < 1e-9] = 0.0
    i0 = np.clip(i0, 0, n_source - 1)
    i1 = np.minimum(i0 + 1, n_source - 1)
    a[i0 == i1] = 0.0
    return i0, i1, a


#: Per-frame fields in degrees (interpolated along the shorter arc).
ANGLE_FIELDS = ("heading", "head_yaw")
#: Fields made anew rather than sampled (time, cycle, kicks) or not per frame at all.
_OWN_FIELDS = ("time", "cycle", "kicks", "players", "joint_names", "segment_names",
               "segment_joints", "segment_size")


def _per_frame_fields(motion, n: int) -> list[str]:
    from stimuli.motion import FIELDS
    out = []
    for name in FIELDS:
        v = getattr(motion, name, None)
        if name not in _OWN_FIELDS and isinstance(v, np.ndarray) and v.ndim and v.shape[0] == n:
            out.append(name)
    return out


def _lerp(x, i0, i1, a):
    x = np.asarray(x)
    w = a.reshape((-1,) + (1,) * (x.ndim - 1))
    out = x[i0].astype(np.float64) * (1.0 - w) + x[i1].astype(np.float64) * w
    return out.astype(x.dtype) if np.issubdtype(x.dtype, np.floating) else out


def _lerp_deg(x, i0, i1, a):
    x = np.asarray(x, dtype=np.float64)
    w = a.reshape((-1,) + (1,) * (x.ndim - 1))
    d = (x[i1] - x[i0] + 180.0) % 360.0 - 180.0
    return x[i0] + w * d


def resample_motion(motion, fps: float, n_out: int | None = None):
    """The motion at ``fps`` frames/s (frame k at k / fps s); unchanged at 20."""
    n = motion.n_frames
    if fps == D.FPS and (n_out is None or n_out == n):
        return motion
    i0, i1, a = sample_points(n, fps, n_out)
    m = copy.copy(motion)
    m.time = np.arange(len(i0), dtype=np.float64) / fps
    t0 = float(np.asarray(motion.cycle, dtype=np.float64)[0]) if n else 0.0
    m.cycle = (t0 + m.time * 10.0).astype(np.asarray(motion.cycle).dtype)   # 10 cycles a second
    # every per-frame field (first axis = frames), whatever fields the motion gains:
    # angles along the shorter arc, other numbers linearly, flags from the nearer frame
    for name in _per_frame_fields(motion, n):
        x = np.asarray(getattr(motion, name))
        if name in ANGLE_FIELDS:
            setattr(m, name, _lerp_deg(x, i0, i1, a).astype(x.dtype))
        elif np.issubdtype(x.dtype, np.floating):
            setattr(m, name, _lerp(x, i0, i1, a))
        else:
            setattr(m, name, x[np.where(a < 0.5, i0, i1)])
    kicks = np.array(motion.kicks, copy=True).reshape(-1, 4)
    if len(kicks):
        kicks[:, 0] = np.clip(np.rint(kicks[:, 0] * fps / D.FPS), 0, max(len(i0) - 1, 0))
    m.kicks = kicks
    for extra in ("extended_phase", "extended_start"):
        if hasattr(m, extra):
            try:
                delattr(m, extra)
            except AttributeError:
                pass
    return m


def resample_path(path, fps: float, n_out: int | None = None):
    """A camera path (:class:`stimuli.render.camera.CameraPath`) at ``fps`` frames/s."""
    n = len(path.eye)
    if fps == D.FPS and (n_out is None or n_out == n):
        return path
    i0, i1, a = sample_points(n, fps, n_out)
    p = copy.copy(path)
    p.eye = _lerp(path.eye, i0, i1, a)
    p.target = _lerp(path.target, i0, i1, a)
    p.fov = _lerp(path.fov, i0, i1, a)
    p.params = {**path.params, "fps": fps}
    return p
