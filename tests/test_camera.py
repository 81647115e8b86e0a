"""One camera model: the clips' camera paths and the live viewer's per-frame cameras
(:class:`stimuli.render.camera.LiveCamera`) come from the same code and agree."""
from __future__ import annotations

import ast
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from stimuli.errors import StimuliError
from stimuli.render import camera as cam
from stimuli.render import defaults as RD
from stimuli.render.scene import to_world

ROOT = Path(__file__).resolve().parents[1]


def _motion(ball, head=None, yaw=None):
    """A clip's motion with one player whose head is at ``head`` (log) looking ``yaw``."""
    F = len(ball)
    joints = np.zeros((F, 1, 3, 3))
    if head is not None:
        joints[:, 0, 2] = head
    return SimpleNamespace(ball=np.asarray(ball, float), players=np.array(["l7"]),
                           joint_names=np.array(["pelvis", "neck", "head"]), joints=joints,
                           head_yaw=np.zeros((F, 1)) if yaw is None else np.asarray(yaw, float))


@pytest.mark.parametrize("kind,side", [("corner", "l"), ("corner", "r"), ("broadcast", "l")])
def test_live_ball_cameras_equal_the_clip_cameras_on_a_still_ball(kind, side):
    ball = np.tile([[12.0, -7.5, 0.2]], (30, 1))
    path = cam.camera_path(kind, _motion(ball), side, aspect=16 / 9)
    live = cam.LiveCamera(16 / 9, side, smooth_s=0.5)
    for k in range(30):
        f = live.ball_camera(kind, ball[k], 0.05)
        np.testing.assert_allclose(f.eye, path.eye[k], atol=1e-9)
        np.testing.assert_allclose(f.target, path.target[k], atol=1e-9)
        assert f.fov == pytest.approx(float(path.fov[k]), abs=1e-9)
        np.testing.assert_allclose(f.view_projection(16 / 9), cam.view_projection(path, k, 16 / 9),
                                   atol=1e-9)


def test_live_camera_follows_a_moving_ball_without_overshoot():
    """The causal filter lags a moving ball and settles on it when it stops; the clip's
    zero-phase filter has no lag."""
    t = np.arange(200) * 0.05
    bx = np.where(t < 5, -20 + 8 * t, 20.0)
    ball = np.stack([bx, np.zeros_like(bx), np.zeros_like(bx)], axis=1)
    live = cam.LiveCamera(16 / 9, "l", smooth_s=0.5)
    xs = np.array([live.ball_camera("broadcast", b, 0.05).target[0] for b in ball])
    assert (xs[1:100] < bx[1:100]).all()                   # lags while the ball moves
    assert xs.max() <= 20.0 + 1e-9                          # never past the ball
    assert xs[-1] == pytest.approx(20.0, abs=0.01)          # settles on it
    path = cam.camera_path("broadcast", _motion(ball), "l")
    assert abs(path.target[50, 0] - bx[50]) < abs(xs[50] - bx[50])


def test_live_player_view_equals_the_clip_player_view():
    head = np.array([3.0, 4.0, 1.7])
    yaw = np.full((10, 1), 30.0)                            # log degrees, constant
    path = cam.camera_path("player:l7", _motion(np.zeros((10, 3)), head, yaw), "l")
    f = cam.LiveCamera(16 / 9).player_camera(head, 30.0, "player l7")
    np.testing.assert_allclose(f.eye, path.eye[0], atol=1e-9)
    np.testing.assert_allclose(f.target, path.target[0], atol=1e-9)
    assert f.fov == path.fov[0] == RD.CAMERA_SETTINGS["player"]["fov"]
    assert f.label == "player l7"


def test_corner_camera_changes_ends_with_hysteresis():
    live = cam.LiveCamera(16 / 9, "l", smooth_s=0.0, switch_m=10.0)
    ends = []
    for x in (0, 8, 12, 5, -5, -12, 0):
        f = live.ball_camera("corner", [x, 0, 0], 0.05)
        ends.append(live.defender)
        np.testing.assert_allclose(f.eye, cam.corner_eye(live.defender))
    assert ends == ["l", "l", "r", "r", "r", "l", "l"]
    fixed = cam.LiveCamera(16 / 9, "l", smooth_s=0.0)       # the clips' corner keeps its end
    fixed.ball_camera("corner", [40, 0, 0], 0.05)
    assert fixed.defender == "l"


def test_orbit_zoom_and_bad_input():
    f = cam.LiveCamera().orbit_camera(50.0, 90.0 - 1e-9, 0.0)
    np.testing.assert_allclose(f.eye, [0, 0, 50.0], atol=1e-6)
    assert f.label == "free orbit"
    # zoom: a target twice as far gets about half the FOV (clipped to the limits)
    eye = np.zeros(3)
    near = cam.zoom_fov(eye, np.array([40.0, 0, 0]), 16 / 9, 45.0, 1.0, 90.0)
    far = cam.zoom_fov(eye, np.array([80.0, 0, 0]), 16 / 9, 45.0, 1.0, 90.0)
    assert 0.45 < far / near < 0.55
    assert cam.zoom_fov(eye, np.array([1000.0, 0, 0]), 16 / 9, 45.0, 18.0, 50.0) == 18.0
    np.testing.assert_allclose(cam.aim_point(to_world(np.array([1.0, 2.0, 8.0]))), [1, -2, 1.5])
    with pytest.raises(StimuliError):
        cam.LiveCamera(defender_side="x")
    with pytest.raises(StimuliError):
        cam.LiveCamera().ball_camera("top", [0, 0, 0], 0.05)


def test_no_module_calls_the_cameras_private_functions():
    """The viewer (and every other module) uses the camera module's public names only."""
    offenders = []
    for path in [*ROOT.joinpath("stimuli").rglob("*.py"), *ROOT.joinpath("vrc").rglob("*.py")]:
        if path.name == "camera.py":
            continue
        tree = ast.parse(path.read_text(), str(path))
        aliases = {a.asname or a.name.split(".")[-1] for node in ast.walk(tree)
                   if isinstance(node, (ast.Import, ast.ImportFrom))
                   for a in node.names if a.name.endswith("camera")}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                    and not node.attr.startswith("__")
                    and isinstance(node.value, ast.Name) and node.value.id in aliases):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.attr}")
            if isinstance(node, ast.ImportFrom) and (node.module or "").endswith("camera"):
                offenders += [f"{path.relative_to(ROOT)}:{node.lineno} {a.name}"
                              for a in node.names if a.name.startswith("_")]
    assert not offenders, offenders


@pytest.mark.parametrize("spec, arg", [("player:l3", "l3"), ("player:R11", "r11"),
                                       ("PLAYER: l1 ", "l1")])
def test_player_ids(spec, arg):
    assert cam.parse(spec) == ("player", arg)


@pytest.mark.parametrize("spec", ["player:l0", "player:l12", "player:x3", "player:3", "player:l3b"])
def test_a_player_camera_needs_a_real_player_id(spec):
    """Checked when the study is read, not when the first clip is rendered."""
    with pytest.raises(StimuliError, match=r"is not a player; expected the side and shirt "
                                           r"number, l1\.\.l11 or r1\.\.r11"):
        cam.parse(spec)
