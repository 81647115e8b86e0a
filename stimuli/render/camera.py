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

One camera model, two variants. :func:`camera_path` computes a whole clip at once: the whole
clip is known in advance, so the aim point is the ball's path filtered by a zero-phase
Gaussian (no lag, no overshoot); zoom follows the smoothed distance. :class:`LiveCamera` is
the per-frame variant of the same code for the live viewer (only the past is known): the same
eye positions (:func:`corner_eye`, :func:`broadcast_eye`, :func:`player_view`), aim point
(:func:`aim_point`) and zoom (:func:`zoom_fov`), with the ball followed by a causal
exponential filter instead of the Gaussian.
"""
from __future__ import annotations

import re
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
    if kind == "player":
        arg = arg.strip().lower()
        if not re.fullmatch(r"[lr](?:[1-9]|1[01])", arg):
            raise StimuliError(f"camera {spec!r}: {arg!r} is not a player; expected the side "
                               "and shirt number, l1..l11 or r1..r11 (e.g. player:l3)")
    return kind, arg


def _smooth(x: np.ndarray, seconds: float, fps: float = D.FPS) -> np.ndarray:
    sigma = seconds * fps
    if sigma <= 0 or len(x) < 2:
        return np.array(x, dtype=np.float64)
    return gaussian_filter1d(np.asarray(x, dtype=np.float64), sigma, axis=0, mode="nearest")


def zoom_fov(eye, target, aspect, span, fov_min, fov_max):
    """Vertical FOV (degrees) that shows about ``span`` metres across at the target's
    distance, clipped to ``fov_min .. fov_max``; ``eye``/``target`` (..., 3)."""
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


def broadcast_eye(settings: dict | None = None) -> np.ndarray:
    """World position of the broadcast camera: on the stand of the 2D monitor's lower touch
    line (log y > 0, world y < 0), so the left team's goal is on the left of the image."""
    s = {**D.CAMERA_SETTINGS["broadcast"], **(settings or {})}
    return np.array([s["x"], -(D.PITCH_WIDTH / 2 + s["distance"]), s["height"]])


def aim_point(ball_world: np.ndarray) -> np.ndarray:
    """Where the ball cameras look for a (smoothed) ball position (world, (..., 3)): the ball,
    its height halved and capped (a lofted ball does not tilt the view to the sky)."""
    target = np.array(ball_world, dtype=np.float64, copy=True)
    target[..., 2] = np.clip(target[..., 2], 0.0, 3.0) * 0.5
    return target


def player_view(head_world: np.ndarray, yaw_world: np.ndarray, pitch_deg: float):
    """A player's own view: (eye, target) from the head joint (world, (..., 3)) along the
    head's yaw (world radians, (...)), pitched ``pitch_deg`` down; the eye sits 12 cm in front
    of the face so that the own head is not in the picture."""
    yaw = np.asarray(yaw_world, dtype=np.float64)
    pitch = np.radians(pitch_deg)
    fwd = np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch),
                    np.broadcast_to(np.sin(pitch), yaw.shape)], axis=-1)
    eye = np.asarray(head_world, dtype=np.float64) + 0.12 * fwd * np.array([1.0, 1.0, 0.0])
    return eye, eye + fwd * 10.0


def orbit_eye(distance: float, elevation_deg: float, azimuth_deg: float,
              centre=(0.0, 0.0, 0.0)) -> np.ndarray:
    """World eye of an orbit around ``centre`` (a ``free`` camera given by angles)."""
    az, el = np.radians(azimuth_deg), np.radians(elevation_deg)
    return np.asarray(centre, dtype=np.float64) + distance * np.array(
        [np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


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
        target = aim_point(_smooth(ball, s["smooth_s"]))
        one = corner_eye(defender_side, s) if kind == "corner" else broadcast_eye(s)
        eye = np.broadcast_to(one, (F, 3)).copy()
        fov = zoom_fov(eye, target, aspect, s["view_span"], s["fov_min"], s["fov_max"])
        params = {"kind": kind, "eye": [round(float(v), 3) for v in eye[0]], **s,
                  "defender_side": defender_side, "frame": "world = (log x, -log y, z)"}
        return CameraPath(spec, eye, target, fov, params=params)
    if kind == "top":
        eye = np.broadcast_to([0.0, 0.0, s["height"]], (F, 3)).copy()
        target = np.zeros((F, 3))
        return CameraPath(spec, eye, target, np.full(F, s["fov"]), up=np.array([0.0, 1.0, 0.0]),
                          params={"kind": kind, **s})
    if kind == "free":
        return _free_camera(spec, arg, F, s)
    return _player_camera(spec, arg, motion, F, s)


def _free_camera(spec: str, arg: str, F: int, s: dict) -> CameraPath:
    """A fixed eye and target given as ``X,Y,Z,TX,TY,TZ[,FOV]`` in log coordinates.

    Parameters
    ----------
    spec
        The whole specification (for messages).
    arg
        Its argument after ``free:``.
    F
        Frames.
    s
        The kind's settings (``fov``: the default FOV).

    Raises
    ------
    StimuliError
        Not 6 or 7 numbers, a FOV outside 1..170 degrees, or the eye on the target.
    """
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
                      params={"kind": "free", "eye_log": vals[0:3], "target_log": vals[3:6],
                              "fov": fov})


def _player_camera(spec: str, arg: str, motion, F: int, s: dict) -> CameraPath:
    """A player's own view from his head joint, along the head's (smoothed) yaw.

    Parameters
    ----------
    spec
        The whole specification (for messages).
    arg
        The player id after ``player:`` (e.g. ``l3``).
    motion
        The clip's motion.
    F
        Frames.
    s
        The kind's settings (``smooth_s``, ``pitch``, ``fov``).

    Raises
    ------
    StimuliError
        The player is not in the clip.
    """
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
    eye, target = player_view(eye, yaw, s["pitch"])
    return CameraPath(spec, eye, target, np.full(F, s["fov"]),
                      params={"kind": "player", "player": arg, **s})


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


# ---------------------------------------------------------------------------------------
@dataclass
class CameraFrame:
    """Eye, target and vertical field of view of one frame (world frame)."""

    eye: np.ndarray
    target: np.ndarray
    fov: float
    up: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    label: str = ""

    def view_projection(self, aspect: float) -> np.ndarray:
        """Projection @ view of this frame."""
        return perspective(self.fov, aspect) @ look_at(self.eye, self.target, self.up)


class LiveCamera:
    """The per-frame variant of :func:`camera_path` for the live viewer.

    The same eyes, aim point and zoom as the clips; the ball is followed by a causal
    exponential filter (time constant ``smooth_s``) since the future is not known, and the
    corner camera may change ends when the ball is ``switch_m`` metres into the other half
    (the clips' corner camera keeps the defending team's end).

    Parameters
    ----------
    aspect : width / height of the image.
    defender_side : 'l' or 'r': the end of the corner camera at the start.
    smooth_s : time constant of the ball filter (seconds).
    switch_m : corner camera: change ends past this many metres into the other half
        (``None``: never).
    settings : {kind: overrides of :data:`stimuli.render.defaults.CAMERA_SETTINGS`}.
    """

    def __init__(self, aspect: float = 16 / 9, defender_side: str = "l", smooth_s: float = 0.5,
                 switch_m: float | None = None, settings: dict | None = None):
        corner_eye(defender_side)                  # checks the side
        self.aspect = float(aspect)
        self.defender = defender_side
        self.smooth_s = float(smooth_s)
        self.switch_m = switch_m
        self.settings = {k: {**v, **(settings or {}).get(k, {})}
                         for k, v in D.CAMERA_SETTINGS.items()}
        self._ball = None

    def reset(self):
        """Forget the filtered ball (a seek, a new game)."""
        self._ball = None

    def follow(self, ball_log, dt: float) -> np.ndarray:
        """Advance the ball filter by ``dt`` seconds to ``ball_log``; the world aim point."""
        ball = to_world(np.asarray(ball_log, dtype=np.float64))
        if self._ball is None or self.smooth_s <= 0:
            self._ball = ball
        else:
            a = 1.0 - np.exp(-max(float(dt), 0.0) / self.smooth_s)
            self._ball = self._ball + a * (ball - self._ball)
        return aim_point(self._ball)

    def ball_camera(self, kind: str, ball_log, dt: float) -> CameraFrame:
        """A ``corner`` or ``broadcast`` frame looking at the (filtered) ball."""
        target = self.follow(ball_log, dt)
        s = self.settings[kind]
        if kind == "corner":
            bx = float(np.asarray(ball_log)[0])
            if self.switch_m is not None:
                if self.defender == "l" and bx > self.switch_m:
                    self.defender = "r"
                elif self.defender == "r" and bx < -self.switch_m:
                    self.defender = "l"
            eye = corner_eye(self.defender, s)
            label = f"corner ({'left' if self.defender == 'l' else 'right'} goal)"
        elif kind == "broadcast":
            eye, label = broadcast_eye(s), "broadcast"
        else:
            raise StimuliError(f"ball camera {kind!r}: expected corner or broadcast")
        fov = float(zoom_fov(eye, target, self.aspect, s["view_span"], s["fov_min"], s["fov_max"]))
        return CameraFrame(eye, target, fov, label=label)

    def player_camera(self, head_log, head_yaw_log: float, label: str = "player") -> CameraFrame:
        """A player's own view from his head joint (log coordinates) and head yaw (log degrees)."""
        s = self.settings["player"]
        eye, target = player_view(to_world(np.asarray(head_log, dtype=np.float64)),
                                  -np.radians(float(head_yaw_log)), s["pitch"])
        return CameraFrame(eye, target, float(s["fov"]), label=label)

    def orbit_camera(self, distance: float, elevation_deg: float, azimuth_deg: float,
                     fov: float | None = None, centre=(0.0, 0.0, 0.0)) -> CameraFrame:
        """A free camera orbiting ``centre`` (world)."""
        eye = orbit_eye(distance, elevation_deg, azimuth_deg, centre)
        return CameraFrame(eye, np.asarray(centre, dtype=np.float64),
                           float(self.settings["free"]["fov"] if fov is None else fov),
                           label="free orbit")
