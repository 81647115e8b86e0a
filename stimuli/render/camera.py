"""Cameras: where the eye is and what it looks at, for every frame of a clip.

All positions are in the renderer's right-handed world frame (log x, -log y, z up; see
:mod:`stimuli.render.scene`). Camera specifications (strings, as on the command line):

``corner``
    The paper's camera: beyond the corner flag to the right of the defending team's goal as
    seen from behind that goal, elevated, always looking at the ball. Standing behind the
    goal at world x = -52.5 and looking along +x, "right" is world -y (= log +y); for the
    goal at +52.5, looking along -x, it is world +y.
``broadcast``
    A side camera high on the stand of the 2D monitor's lower touch line (log y > 0), so the
    left team's goal is on the left of the image, panning with the ball.
``free:X,Y,Z,TX,TY,TZ[,FOV]``
    A fixed eye and target in LOG coordinates (x, y as in the log, z up), vertical FOV in
    degrees (default 45).
``player:ID``
    A player's own view (e.g. ``player:l3``) from the head joint, looking along the head's
    yaw, slightly down.
``top``
    Straight down on the whole pitch, oriented like the 2D monitor (for checks).

The ball is tracked without jitter: the whole clip is known in advance, so the aim point is
the ball's path filtered by a zero-phase Gaussian (no lag, no overshoot); zoom follows the
smoothed distance.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.ndimage import gaussian_filter1d

from stimuli.errors import StimuliError
from stimuli.render import defaults as D
from stimuli.render.scene import to_world

KINDS = ("corner", "broadcast", "free", "player", "top")


@dataclass
class CameraPath:
    """Eye, target and vertical field of view of every frame (world frame)."""

    spec: str
    eye: np.ndarray        # (F, 3)
    target: np.ndarray     # (F, 3)
    fov: np.ndarray        # (F,) vertical, degrees
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    params: dict = field(default_factory=dict)

    def describe(self) -> dict:
        """The camera's parameters, for the manifest."""
        return {"spec": self.spec, **self.params}


def parse(spec: str) -> tuple[str, str]:
    """'player:l3' -> ('player', 'l3'); checks the kind."""
    kind, _, arg = str(spec).partition(":")
    kind = kind.strip().lower()
    if kind not in KINDS:
        raise StimuliError(f"unknown camera {spec!r}: expected one of corner, broadcast, "
                           "free:X,Y,Z,TX,TY,TZ[,FOV], player:ID, top")
    if kind in ("player", "free") and not arg:
        raise StimuliError(f"camera {spec!r} needs an argument, e.g. player:l3 or "
                           "free:-60,40,12,0,0,0")
    return kind, arg


def _smooth(x: np.ndarray, seconds: float, fps: float = D.FPS) -> np.ndarray:
    sigma = seconds * fps
    if sigma <= 0 or len(x) < 2:
        return np.array(x, dtype=np.float64)
    return gaussian_filter1d(np.asarray(x, dtype=np.float64), sigma, axis=0, mode="nearest")


def _zoom(eye, target, aspect, span, fov_min, fov_max):
    """Vertical FOV that shows about ``span`` metres across at the target's distance."""
    dist = np.linalg.norm(target - eye, axis=-1)
    hfov = 2 * np.arctan(span / 2 / np.maximum(dist, 1e-3))
    vfov = np.degrees(2 * np.arctan(np.tan(hfov / 2) / aspect))
    return np.clip(vfov, fov_min, fov_max)


def corner_eye(defender_side: str, settings: dict | None = None) -> np.ndarray:
    """World position of the corner camera for a defending team on side 'l' or 'r'."""
    s = {**D.CAMERA_SETTINGS["corner"], **(settings or {})}
    hx, hy = D.PITCH_LENGTH / 2, D.PITCH_WIDTH / 2
    if defender_side == "l":      # goal at x = -52.5, seen from behind looking +x: right = -y
        return np.array([-hx - s["back"], -hy - s["side"], s["height"]])
    if defender_side == "r":      # goal at x = +52.5, looking -x: right = +y
        return np.array([hx + s["back"], hy + s["side"], s["height"]])
    raise StimuliError(f"defending side must be 'l' or 'r', not {defender_side!r}")


def camera_path(spec: str, motion, defender_side: str = "l", aspect: float = 16 / 9,
                settings: dict | None = None) -> CameraPath:
    """The camera of every frame of ``motion`` (a :class:`stimuli.motion.Motion`).

    Parameters
    ----------
    spec : camera specification (see the module docstring).
    motion : the clip's motion (log coordinates).
    defender_side : 'l' or 'r', the defending team (team A) - places the corner camera.
    aspect : width / height of the image.
    settings : overrides of :data:`stimuli.render.defaults.CAMERA_SETTINGS` for this kind.
    """
    kind, arg = parse(spec)
    s = {**D.CAMERA_SETTINGS[kind], **(settings or {})}
    ball = to_world(np.asarray(motion.ball, dtype=np.float64))
    F = ball.shape[0]
    if kind in ("corner", "broadcast"):
        target = _smooth(ball, s["smooth_s"])
        target[:, 2] = np.clip(target[:, 2], 0.0, 3.0) * 0.5
        if kind == "corner":
            eye = np.broadcast_to(corner_eye(defender_side, s), (F, 3)).copy()
        else:
            eye = np.broadcast_to([s["x"], -(D.PITCH_WIDTH / 2 + s["distance"]), s["height"]],
                                  (F, 3)).copy()
        fov = _zoom(eye, target, aspect, s["view_span"], s["fov_min"], s["fov_max"])
        params = {"kind": kind, "eye": [round(float(v), 3) for v in eye[0]], **s,
                  "defender_side": defender_side, "frame": "world = (log x, -log y, z)"}
        return CameraPath(spec, eye, target, fov, params=params)
    if kind == "top":
        eye = np.broadcast_to([0.0, 0.0, s["height"]], (F, 3)).copy()
        target = np.zeros((F, 3))
        return CameraPath(spec, eye, target, np.full(F, s["fov"]), up=np.array([0.0, 1.0, 0.0]),
                          params={"kind": kind, **s})
    if kind == "free":
        try:
            vals = [float(v) for v in arg.split(",")]
        except ValueError:
            vals = []
        if len(vals) not in (6, 7):
            raise StimuliError(f"camera {spec!r}: expected free:X,Y,Z,TX,TY,TZ[,FOV] "
                               "(log coordinates, metres; FOV in degrees)")
        fov = vals[6] if len(vals) == 7 else s["fov"]
        if not 1.0 <= fov <= 170.0:
            raise StimuliError(f"camera {spec!r}: FOV {fov} is not between 1 and 170 degrees")
        eye = to_world(np.array(vals[0:3]))
        target = to_world(np.array(vals[3:6]))
        if np.linalg.norm(target - eye) < 1e-6:
            raise StimuliError(f"camera {spec!r}: eye and target are the same point")
        return CameraPath(spec, np.broadcast_to(eye, (F, 3)).copy(),
                          np.broadcast_to(target, (F, 3)).copy(), np.full(F, fov),
                          params={"kind": kind, "eye_log": vals[0:3], "target_log": vals[3:6],
                                  "fov": fov})
    # player's own view
    players = [str(p) for p in motion.players]
    if arg not in players:
        raise StimuliError(f"camera {spec!r}: no player {arg!r} in this clip "
                           f"(players: {', '.join(players)})")
    p = players.index(arg)
    names = [str(n) for n in motion.joint_names]
    head = names.index("head") if "head" in names else 0
    eye = to_world(np.asarray(motion.joints[:, p, head, :], dtype=np.float64))
    yaw_log = np.unwrap(np.asarray(motion.head_yaw[:, p], dtype=np.float64), period=360.0)
    yaw = -np.radians(yaw_log)                             # log -> world angle
    yaw = _smooth(yaw, s["smooth_s"])
    pitch = np.radians(s["pitch"])
    fwd = np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch),
                    np.full(F, np.sin(pitch))], axis=-1)
    eye = eye + 0.12 * fwd * np.array([1, 1, 0])       # in front of the face: skip own head
    return CameraPath(spec, eye, eye + fwd * 10.0, np.full(F, s["fov"]),
                      params={"kind": kind, "player": arg, **s})


# ---------------------------------------------------------------------------------------
def look_at(eye, target, up) -> np.ndarray:
    """View matrix (4x4, column vectors) of an eye looking at a target."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    s = np.cross(f, up)
    if np.linalg.norm(s) < 1e-8:                       # looking straight along 'up'
        s = np.cross(f, [0.0, 1.0, 0.0])
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float = D.NEAR, far: float = D.FAR):
    """OpenGL perspective projection (4x4)."""
    f = 1.0 / np.tan(np.radians(fov_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def view_projection(path: CameraPath, k: int, aspect: float) -> np.ndarray:
    """Projection @ view of frame ``k``."""
    return perspective(float(path.fov[k]), aspect) @ look_at(path.eye[k], path.target[k], path.up)
