"""Renderer, scene and cameras on real logs (data/logs) and the real animation.

OpenGL work runs in a spawned child process: an EGL context in the pytest process could
disturb the PsychoPy (GLX) window tests that share it.
"""
from __future__ import annotations

import hashlib
import multiprocessing as mp
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from stimuli.errors import StimuliError
from stimuli.render import camera as cam
from stimuli.render import defaults as D
from stimuli.render import scene

ROOT = Path(__file__).resolve().parents[1]
LOG = ROOT / "data" / "logs" / "g02_Passer_0-vs-HELIOS_base_49.rcg.gz"
START = 1982          # the window the selector picks in this log (HELIOS_base attacks, goal)


def _motion(cycles=20, condition="both", start=START):
    from stimuli.animation import animate
    from stimuli.rcg import read_game
    return animate(read_game(LOG), start, cycles, condition=condition)


def _subset(motion, players):
    """The same real motion with only some players (by index)."""
    d = dict(vars(motion))
    for k in ("joints", "root", "heading", "head_yaw", "stamina", "present"):
        d[k] = np.asarray(d[k])[:, players]
    d["players"] = np.asarray(motion.players)[players]
    d["kicks"] = np.zeros((0, 4), np.int64)
    return SimpleNamespace(**d)


@pytest.fixture(scope="module")
def child():
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        yield lambda fn, *a: pool.submit(fn, *a).result(timeout=600)


# -- geometry, no OpenGL -------------------------------------------------------------------
def test_world_frame_is_log_with_y_negated():
    p = scene.to_world(np.array([[10.0, 20.0, 1.0]]))
    assert p.tolist() == [[10.0, -20.0, 1.0]]


def test_player_boxes_follow_the_joints():
    m = _motion(cycles=4)
    names = list(m.segment_names)
    boxes = scene.player_boxes(m.joints, m.heading, m.segment_joints, m.segment_size,
                               np.ones((len(m.players), len(names), 3)))
    assert boxes.shape == (len(m.time), len(m.players) * len(names), scene.INSTANCE_FLOATS)
    f, p, b = 3, 2, names.index("l_thigh")
    ja, jb = (scene.to_world(m.joints[f, p, j]) for j in m.segment_joints[b])
    box = boxes[f, p * len(names) + b]
    assert np.allclose(box[0:3], (ja + jb) / 2, atol=1e-4)          # centre between joints
    assert np.allclose(box[9:12], jb - ja, atol=1e-4)               # long axis a -> b
    w, d, u = box[3:6], box[6:9], box[9:12]
    assert abs(np.dot(w, u)) < 1e-4 and abs(np.dot(d, u)) < 1e-4 and abs(np.dot(w, d)) < 1e-4
    assert np.isclose(np.linalg.norm(w), m.segment_size[b, 0], atol=1e-5)
    assert np.isclose(np.linalg.norm(d), m.segment_size[b, 1], atol=1e-5)


def test_corner_camera_is_right_of_the_defended_goal_seen_from_behind():
    hx, hy = D.PITCH_LENGTH / 2, D.PITCH_WIDTH / 2
    for side, goal_x, look in (("l", -hx, +1.0), ("r", hx, -1.0)):
        eye = cam.corner_eye(side)
        # behind the goal line, outside the touch line, elevated
        assert (eye[0] - goal_x) * look < 0 and abs(eye[1]) > hy and eye[2] > 5
        # seen from behind the goal looking along the field (world frame, right-handed,
        # z up), "right" is forward x up
        fwd = np.array([look, 0.0, 0.0])
        right = np.cross(fwd, [0.0, 0.0, 1.0])
        assert np.dot(eye - [goal_x, 0, 0], right) > hy
        # aimed at the penalty spot, the defended goal is in the left half of the image
        spot = np.array([goal_x + look * D.PENALTY_SPOT_DIST, 0.0, 0.0])
        vp = cam.perspective(40.0, 16 / 9) @ cam.look_at(eye, spot, [0, 0, 1])
        g = vp @ np.array([goal_x, 0.0, 1.2, 1.0])
        assert g[3] > 0 and g[0] / g[3] < 0
    # in log coordinates: the left team's goal -> the corner at log y > 0 (the lower one on
    # the 2D monitor, to the right as seen from behind that goal)
    assert scene.to_world(cam.corner_eye("l"))[1] > hy


def test_camera_tracks_the_ball_smoothly():
    m = _motion(cycles=60)
    path = cam.camera_path("corner", m, "l")
    ball = scene.to_world(m.ball)
    jerk_ball = np.abs(np.diff(ball[:, :2], 2, axis=0)).max()
    jerk_aim = np.abs(np.diff(path.target[:, :2], 2, axis=0)).max()
    assert jerk_aim < 0.2 * jerk_ball
    assert np.linalg.norm(path.target[:, :2] - ball[:, :2], axis=1).mean() < 3.0
    assert np.all((path.fov >= 18) & (path.fov <= 50))
    assert np.allclose(path.eye, path.eye[0])
    assert path.describe()["spec"] == "corner"


def test_cameras_of_every_kind_and_bad_specs():
    m = _motion(cycles=4)
    for spec in ("corner", "broadcast", "top", "free:-60,40,12,0,0,0", "free:0,-50,20,0,0,0,30",
                 f"player:{m.players[0]}"):
        path = cam.camera_path(spec, m, "r")
        assert path.eye.shape == (len(m.time), 3) and np.all(np.isfinite(path.eye))
    b = cam.camera_path("broadcast", m, "l")
    assert b.eye[0, 1] < -D.PITCH_WIDTH / 2          # world y < 0: the monitor's lower side
    with pytest.raises(StimuliError, match="unknown camera"):
        cam.camera_path("drone", m)
    with pytest.raises(StimuliError, match="no player 'l9'"):
        cam.camera_path("player:l9", m)
    with pytest.raises(StimuliError, match="free:X,Y,Z"):
        cam.camera_path("free:1,2,3", m)
    with pytest.raises(StimuliError, match="same point"):
        cam.camera_path("free:1,2,3,1,2,3", m)
    with pytest.raises(StimuliError, match="needs an argument"):
        cam.parse("player")


def test_renderer_rejects_bad_settings():
    from stimuli.render.renderer import Renderer
    with pytest.raises(StimuliError, match="resolution"):
        Renderer(8, 8)
    with pytest.raises(StimuliError, match="antialias"):
        Renderer(320, 180, antialias="fxaa16")
    with pytest.raises(StimuliError, match="divisible"):
        Renderer(322, 180, output="yuv420p")


def test_team_colours_are_by_role_and_distinct():
    from stimuli.render.renderer import clip_geometry
    a, b = scene.hex_rgb(D.TEAM_COLOURS["A"]), scene.hex_rgb(D.TEAM_COLOURS["B"])
    assert np.abs(a - b).sum() > 0.8
    # luminance differs too (tells them apart without hue)
    lum = lambda c: float(np.dot(c, [0.2126, 0.7152, 0.0722]))  # noqa: E731
    assert abs(lum(a) - lum(b)) > 0.15
    m = _motion(cycles=2)
    names = list(m.segment_names)
    torso = names.index("torso")
    for defender in ("l", "r"):
        boxes, _ = clip_geometry(m, defender)
        for p, pid in enumerate(m.players):
            colour = boxes[0, p * len(names) + torso, 12:15]
            want = a if pid[0] == defender else b
            assert np.allclose(colour, want, atol=1e-6)


# -- rendering (child process) ---------------------------------------------------------------
def _render_top_single():
    """Top view of one real player: (centroid px, expected px, log position)."""
    from stimuli.render.renderer import Renderer, rgb
    m = _motion(cycles=2)
    ys = np.asarray(m.root)[0, :, 1]
    p = int(np.argmax(np.abs(ys)))            # the player farthest from the halfway axis
    one, none = _subset(m, [p]), _subset(m, [])
    none.ball = one.ball = np.asarray(m.ball) + [0.0, 0.0, -50.0]   # ball out of sight
    W, H = 640, 360
    r = Renderer(W, H)
    img = rgb(next(iter(r.frames(one, "top", "l", frames=[0]))), W, H).astype(int)
    empty = rgb(next(iter(r.frames(none, "top", "l", frames=[0]))), W, H).astype(int)
    yy, xx = np.nonzero(np.abs(img - empty).sum(-1) > 30)
    # where the 2D monitor would show him: x right, y DOWN, origin at the image centre
    s = D.CAMERA_SETTINGS["top"]
    scale = (H / 2) / (s["height"] * np.tan(np.radians(s["fov"]) / 2))
    x, y = np.asarray(one.root)[0, 0]
    return (float(xx.mean()), float(yy.mean()), len(xx)), (W / 2 + x * scale, H / 2 + y * scale), \
        (float(x), float(y))


@pytest.mark.gl
def test_top_view_is_not_mirrored(child):
    (cx, cy, n), (ex, ey), (x, y) = child(_render_top_single)
    assert n >= 1
    assert abs(y) > 3
    assert np.sign(cy - 180) == np.sign(y)     # log y > 0 -> lower half, as on the monitor
    assert abs(cx - ex) < 5 and abs(cy - ey) < 5


def _render_clip_twice():
    from stimuli.render.renderer import Renderer, rgb, yuv420_to_rgb
    m = _motion(cycles=20)
    out = []
    for _ in range(2):
        r = Renderer(320, 180, output="yuv420p")
        h = hashlib.sha256()
        n = 0
        for fr in r.frames(m, "corner", "l"):
            h.update(fr)
            n += 1
            if n == 20:
                mid = yuv420_to_rgb(fr, 320, 180)
        out.append((n, h.hexdigest()))
    r = Renderer(320, 180, output="rgba")
    fr = list(r.frames(m, "corner", "l", frames=[19]))[0]
    diff = np.abs(rgb(fr, 320, 180).astype(int) - mid.astype(int)).mean()
    return out, float(diff), r.describe()


@pytest.mark.gl
def test_frames_are_deterministic_and_both_formats_agree(child):
    ((n1, h1), (n2, h2)), diff, desc = child(_render_clip_twice)
    assert n1 == n2 == 40
    assert h1 == h2
    assert diff < 3.0                       # I420 round trip of the same frame
    assert desc["antialias"] == "msaa4"


def _render_top_lines():
    from stimuli.render.renderer import Renderer, rgb
    m = _subset(_motion(cycles=2), [])
    W, H = 640, 360
    r = Renderer(W, H)
    return rgb(next(iter(r.frames(m, "top", "l", frames=[0]))), W, H).astype(int)


@pytest.mark.gl
def test_pitch_lines_are_unbroken_even_when_thinner_than_a_pixel(child):
    img = child(_render_top_lines)
    lum = img.sum(-1)
    s = D.CAMERA_SETTINGS["top"]
    scale = 180 / (s["height"] * np.tan(np.radians(s["fov"]) / 2))   # px per metre
    assert 0.12 * scale < 0.5                                        # the line is sub-pixel
    y0, y1 = int(180 - 33 * scale), int(180 + 33 * scale)
    cols = lum[y0:y1, 318:323]                                       # around the halfway line
    grass = np.median(lum[y0:y1, 300:310], axis=1)
    lift = cols.max(axis=1) - grass
    assert lift.min() > 12                  # brighter than the grass in EVERY row: no gaps
    # and the touch line (y = 34 m) along x
    ty = 180 + 34 * scale
    rows = lum[int(ty) - 2:int(ty) + 3, int(320 - 50 * scale):int(320 + 50 * scale)]
    assert (rows.max(axis=0) - np.median(lum[int(ty) - 12:int(ty) - 8, int(320 - 50 * scale):
                                             int(320 + 50 * scale)], axis=0)).min() > 12


def _render_aa_pair():
    from stimuli.render.renderer import Renderer, rgb
    m = _motion(cycles=20)
    out = {}
    for aa in ("msaa4", "none"):
        r = Renderer(640, 360, antialias=aa)
        out[aa] = rgb(list(r.frames(m, "corner", "l", frames=[30]))[0], 640, 360).astype(int)
        if aa == "msaa4":
            rects = r.last_rects
    return out, rects


@pytest.mark.gl
def test_antialiasing_smooths_geometry_edges_only(child):
    out, rects = child(_render_aa_pair)
    assert rects
    changed = np.abs(out["msaa4"] - out["none"]).sum(-1) > 0
    assert changed.sum() > 50                       # edges were smoothed ...
    inside = np.zeros_like(changed)
    for x, y, w, h in rects:                        # ... and only inside the AA rectangles
        inside[y:y + h, x:x + w] = True             # (framebuffer rows = image rows: flipped)
    assert not (changed & ~inside).any()
    # a smoothed edge has intermediate values the unsmoothed image lacks
    assert len(np.unique(out["msaa4"][changed].reshape(-1, 3), axis=0)) > \
        len(np.unique(out["none"][changed].reshape(-1, 3), axis=0))


@pytest.mark.gl
def test_still_command_writes_a_png(tmp_path):
    from PIL import Image
    out = tmp_path / "frame.png"
    for camera in ("corner", "player:l2"):
        res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "still", str(LOG),
                              "--cycle", "2100", "--camera", camera, "--resolution", "320x180",
                              "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
        assert res.returncode == 0, res.stderr
        img = np.asarray(Image.open(out))
        assert img.shape == (180, 320, 3) and img.std() > 5
    res = subprocess.run([sys.executable, "-m", "vrc", "stimuli", "still", str(LOG), "--cycle",
                          "999999", "--out", str(out)], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 2 and "outside the log" in res.stderr and "Traceback" not in res.stderr


def test_bodies_are_not_mirrored_in_the_world_frame():
    # a player's left hip must be on his left in the (right-handed) world the renderer draws
    m = _motion(cycles=20)
    names = list(m.joint_names)
    w = scene.to_world(m.joints)
    side = w[:, :, names.index("l_hip"), :2] - w[:, :, names.index("r_hip"), :2]
    h = np.radians(m.heading)
    left = np.stack([np.sin(h), np.cos(h)], -1)      # world left of log heading h
    assert (np.sum(side * left, -1) > 0).mean() > 0.99


def _render_shadow_close():
    """One player seen from straight above, close, with and without him: the ground's
    darkening ratio (H, W), and where his body is not (nor a pixel beside it)."""
    from stimuli.render.renderer import Renderer, rgb
    m = _motion(cycles=2)
    one, none = _subset(m, [3]), _subset(m, [])
    none.ball = one.ball = np.asarray(m.ball) + [0.0, 0.0, -50.0]
    x, y = np.asarray(one.root)[0, 0]
    spec = f"free:{x + 0.4},{y + 0.4},14,{x + 0.4},{y + 0.41},0,12"
    r = Renderer(480, 270)

    def shot(motion):
        return rgb(next(iter(r.frames(motion, spec, "l", frames=[0]))), 480, 270).astype(float)

    img, empty = shot(one), shot(none)
    r.p_shadow["u_strength"].value = 0.0                       # the body alone
    body = np.abs(shot(one) - empty).sum(-1) > 0
    body[1:] |= body[:-1]
    body[:-1] |= body[1:]
    body[:, 1:] |= body[:, :-1]
    body[:, :-1] |= body[:, 1:]
    ratio = ((img + 1) / (empty + 1)).mean(-1)
    return ratio, ~body


@pytest.mark.gl
def test_shadows_are_soft_without_jagged_edges(child):
    """The shadow darkens the ground by at most the shadow strength and fades out smoothly:
    no step between neighbouring pixels larger than a small fraction of it (a hard shadow
    polygon steps by the full strength at its edge)."""
    ratio, ground = child(_render_shadow_close)
    shade = ground & (ratio < 0.99)
    assert shade.sum() > 300                                    # there is a shadow
    assert ratio[shade].min() > 1 - D.SHADOW_STRENGTH - 0.03
    both = shade[:, 1:] & shade[:, :-1]
    step = np.abs(np.diff(ratio, axis=1))[both]
    assert step.max() < 0.25 * D.SHADOW_STRENGTH
    assert len(np.unique(np.round(ratio[shade], 2))) > 15      # a gradient, not one tone


def test_absent_players_have_no_boxes():
    from stimuli.render.renderer import clip_geometry
    m = _motion(cycles=4)
    m.present = m.present.copy()
    m.present[2:, 1] = False
    boxes, _ = clip_geometry(m)
    b = len(m.segment_names)
    size = np.abs(boxes[..., 3:12]).sum(-1).reshape(m.n_frames, m.n_players, b)
    assert (size[2:, 1] == 0).all() and (size[:2, 1] > 0).all() and (size[:, 0] > 0).all()


# -- the shared layer: conditions rendered together --------------------------------------
REFERENCE = ROOT / "tests" / "fixtures" / "render_reference"


def _reference_jobs():
    import json

    from stimuli.stimset.clip import ClipJob
    ref = json.loads((REFERENCE / "reference.json").read_text())
    s = dict(ref["settings"])
    log = ROOT / "data" / "logs" / s["log"]
    return [ClipJob(log_path=str(log), condition=c, **s) for c in ref["clips"]], ref


def _render_reference_set(out_dir):
    """The reference clips' four conditions made as a build makes them: one job, the shared
    layer drawn once a frame; returns the records."""
    from stimuli.stimset.clip import render_clips
    jobs, _ = _reference_jobs()
    return render_clips(jobs, str(out_dir))


def _decoded(path):
    """Every frame of a clip as its decoded Y, U and V planes (what the encoder was given)."""
    import av
    with av.open(str(path)) as box:
        return [[np.asarray(p) for p in _planes(f)] for f in box.decode(video=0)]


def _planes(frame):
    a = frame.to_ndarray(format="yuv420p")          # (H * 3 / 2, W): Y, then U and V
    h, w = frame.height, frame.width
    return a[:h], a[h:h + h // 4].reshape(h // 2, w // 2), a[h + h // 4:].reshape(h // 2, w // 2)


def plane_ssim(old, new) -> float:
    """The lowest SSIM of the three planes of a decoded frame (scikit-image), in float32 (a
    third less CPU than its float64 default; the planes are 8-bit, and the means and variances
    of its 7x7 windows lose nothing at the 0.995 the test asks)."""
    import numpy as np
    from skimage.metrics import structural_similarity
    return min(structural_similarity(a.astype(np.float32), b.astype(np.float32), data_range=255)
               for a, b in zip(old, new))


@pytest.mark.gl
def test_frames_match_the_reference_renderer(child, tmp_path):
    """Every decoded frame of the paper's study (1280x720, msaa4, corner camera; the four
    conditions of a sequence rendered together) against the clips of the renderer before the
    shared layer (tests/fixtures/render_reference, made by bench/make_render_reference.py
    from commit 55ad563): SSIM >= 0.995 (scikit-image) in each of the Y, U and V planes."""
    recs = child(_render_reference_set, tmp_path)
    _, ref = _reference_jobs()
    worst = {}
    for rec in recs:
        cond = rec["condition"]
        new = _decoded(tmp_path / rec["file"])
        old = _decoded(REFERENCE / ref["clips"][cond]["file"])
        assert len(new) == len(old) == ref["clips"][cond]["frames"] == 40
        worst[cond] = min(plane_ssim(a, b) for a, b in zip(old, new))
    assert set(worst) == {"none", "run", "kick", "both"}
    assert min(worst.values()) >= 0.995, worst


def _shared_vs_alone():
    """Frames of three conditions rendered together, and of each rendered alone."""
    from stimuli.render.renderer import Renderer
    motions = [_motion(cycles=20, condition=c) for c in ("none", "both", "kick")]
    r = Renderer(320, 180, output="yuv420p")
    path = cam.camera_path("corner", motions[0], "l", r.aspect)
    together = [[hashlib.sha256(f).hexdigest() for f in frs]
                for frs in r.frames_multi(motions, path, "l")]
    alone = []
    for m in motions:
        r2 = Renderer(320, 180, output="yuv420p")
        alone.append([hashlib.sha256(f).hexdigest() for f in r2.frames(m, path, "l")])
    rgba = Renderer(320, 180, output="rgba")
    rgba_frames = [list(frs) for frs in rgba.frames_multi(motions, path, "l", frames=[10])][0]
    return together, alone, [hashlib.sha256(f).hexdigest() for f in rgba_frames]


@pytest.mark.gl
def test_a_condition_rendered_with_others_is_byte_identical_to_it_alone(child):
    # what makes a resumed build (some conditions of a sequence left to do) byte-identical
    together, alone, rgba = child(_shared_vs_alone)
    assert len(together) == 40 and all(len(fr) == 3 for fr in together)
    for c in range(3):
        assert [fr[c] for fr in together] == alone[c]
    assert together[10][0] != together[10][1]          # the conditions differ
    assert len(set(rgba)) == 3


def test_conditions_share_a_pass_only_with_the_same_camera_path():
    from stimuli.stimset.clip import ClipJob, shared_groups
    base = dict(log_path="x.rcg", log="x.rcg", sequence_id="s01", start_cycle=10, cycles=20,
                defender_side="l", width=320, height=180, camera="corner", antialias="msaa4",
                preset="superfast", crf=18, sound=False, mux_sound=False)
    jobs = [ClipJob(condition=c, **base) for c in ("none", "run")] + [
        ClipJob(condition="kick", **{**base, "camera": "player:l2"}),
        ClipJob(condition="both", **{**base, "fps": 30})]
    f = 4
    same = cam.CameraPath("corner", np.zeros((f, 3)), np.ones((f, 3)), np.full(f, 30.0))
    other = cam.CameraPath("player:l2", np.full((f, 3), 2.0), np.ones((f, 3)), np.full(f, 30.0))
    assert shared_groups(jobs, [same, same, other, same]) == [[0, 1], [2], [3]]
    # a camera that follows a player differs with the player's animation: nothing shared
    moved = cam.CameraPath("corner", np.zeros((f, 3)) + 1e-9, np.ones((f, 3)), np.full(f, 30.0))
    assert shared_groups(jobs[:2], [same, moved]) == [[0], [1]]


def test_rectangles_hold_every_shadow_quad_and_keep_the_i420_alignment():
    from stimuli.render.renderer import FLIP_Y, clip_geometry, edge_rects, shadow_quads
    m = _motion(cycles=4)
    boxes, ball = clip_geometry(m, "l")
    statics = scene.goal_boxes(D.GOAL_WIDTH)
    path = cam.camera_path("corner", m, "l", 16 / 9)
    sun = np.asarray(D.SUN_DIRECTION) / np.linalg.norm(D.SUN_DIRECTION)
    W, H = 1280, 720
    for k in (0, 5):
        vp = FLIP_Y @ cam.view_projection(path, k, 16 / 9)
        allb = np.concatenate([statics, boxes[k]])
        rects = edge_rects(vp, allb, ball[k], sun, W, H, 16, align=(8, 4))
        assert rects and len(rects) <= 16
        assert all(x % 8 == 0 and y % 4 == 0 and w % 8 == 0 and h % 4 == 0
                   for x, y, w, h in rects)
        quads = shadow_quads(np.concatenate([allb, scene.ball_box(ball[k])]), sun)
        hq = np.concatenate([quads.reshape(-1, 3), np.ones((quads.size // 3, 1))], 1) @ vp.T
        px = (hq[:, 0] / hq[:, 3] + 1) * W / 2
        py = (hq[:, 1] / hq[:, 3] + 1) * H / 2
        on = (px >= 0) & (px < W) & (py >= 0) & (py < H) & (hq[:, 3] > 0)
        inside = np.zeros(len(px), bool)
        for x, y, w, h in rects:
            inside |= (px >= x) & (px <= x + w) & (py >= y) & (py <= y + h)
        assert inside[on].all()
