"""The live viewer in a real window under Xvfb: a log and the UDP monitor feed end to end,
screenshots checked for the scene (not black, both team colours, players where the log says),
keys, the vrc view command."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from stimuli.game import slot_name
from stimuli.live.replay import ReplayServer
from stimuli.rcg import read_game

pytestmark = [pytest.mark.xvfb, pytest.mark.gl]
LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"
SIZE = (640, 360)


def team_masks(img):
    """Pixels of team A (blue shirts/shorts) and team B (orange), under any shading."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    a = (b > r + 50) & (b > g + 15)
    bb = (r > b + 70) & (g > b + 30) & (r > g)
    return a, bb


def check_scene(img):
    assert img.shape == (SIZE[1], SIZE[0], 3)
    assert img.mean() > 40 and img.std() > 15                  # not black, not flat
    a, b = team_masks(img[40:-24])                              # without overlay bands
    assert a.sum() > 30 and b.sum() > 30, (a.sum(), b.sum())    # both team colours drawn
    green = (img[..., 1].astype(int) > img[..., 0] + 20).mean()
    assert green > 0.2                                          # the pitch


def players_where_the_log_says(viewer, img, game):
    """Every player of the drawn record stands where the log has him, and the pixels at
    his projected torso show his team's colour (most players; some are hidden by others)."""
    rec, vp = viewer.record, viewer.last_viewproj
    step = float(rec["step"])
    k = int(np.floor(step))
    present = np.flatnonzero(rec["present"])
    assert len(present) == 22
    pelvis = rec["joints"][present, 0, :2].astype(float)
    want = game.pos[k][present] if step == k else 0.5 * (game.pos[k] + game.pos[k + 1])[present]
    assert np.abs(pelvis - want).max() < 0.8                   # kick shifts are <= 0.5 m
    a_mask, b_mask = team_masks(img)
    h, w = img.shape[:2]
    hits = tested = 0
    for s in present:
        torso = rec["joints"][s, 0].astype(float) + [0, 0, 0.25]
        p = vp @ np.array([torso[0], -torso[1], torso[2], 1.0])   # world = (x, -y, z)
        if p[3] <= 0:
            continue
        x = int((p[0] / p[3] + 1) / 2 * w)
        y = int((1 - p[1] / p[3]) / 2 * h)
        if not (4 <= x < w - 4 and 44 <= y < h - 28):
            continue
        tested += 1
        mask = a_mask if slot_name(s)[0] == "l" else b_mask
        if mask[y - 3:y + 4, x - 3:x + 4].any():
            hits += 1
    assert tested >= 5
    assert hits >= 0.7 * tested, (hits, tested)


@pytest.fixture(scope="module")
def log_viewer(xdisplay, shared_logs):
    from stimuli.live.viewer import Viewer

    v = Viewer({"log": str(shared_logs / LOG11), "start": 2000}, size=SIZE,
               camera="broadcast", sound=True, notice=lambda m: None, adaptive=False)
    yield v
    v.close()


def test_log_in_the_window(log_viewer, shared_logs, tmp_path):
    game = read_game(shared_logs / LOG11)
    stats = log_viewer.run(frames=25, screenshot=tmp_path / "log.png", continuous=True)
    assert (tmp_path / "log.png").stat().st_size > 10000
    img = log_viewer.screenshot()
    check_scene(img)
    players_where_the_log_says(log_viewer, img, game)
    assert stats["frames_drawn"] >= 25 and stats["steps_displayed"] >= 5
    rec = log_viewer.record
    assert rec["teams"][0].decode() == game.team_names[0]
    assert rec["cycle"] >= 2000
    # the overlay band holds text (bright pixels on the dark band)
    assert (img[:40].max(axis=2) > 200).sum() > 100


def _frames(v, n):
    v.run(frames=n, continuous=True)
    return v.screenshot(), v.record


def test_keys(log_viewer):
    from pyglet.window import key

    v = log_viewer
    img0, rec0 = _frames(v, 3)
    v._on_key(key.D, 0)                                  # detail: both -> none
    assert v.condition == "none"
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end:
        _, rec = _frames(v, 2)
        if rec["condition"] == 0:
            break
    assert rec["condition"] == 0
    v._on_key(key.C, 0)                                  # broadcast -> free orbit
    assert v.camera == "free"
    img1, _ = _frames(v, 3)
    assert np.abs(img1.astype(int) - img0).mean() > 5    # another view
    v._on_key(key.TAB, 0)                                # a player's own view
    assert v.camera == "player"
    img2, _ = _frames(v, 3)
    assert v.view_label.startswith("player ")
    v._on_key(key._2, 0)
    v._on_key(key.S, 0)                                  # stamina bars
    assert v.show_stamina
    _frames(v, 3)
    v._on_key(key.SPACE, 0)                              # pause: the step stands still
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end:
        _, rec = _frames(v, 2)
        if rec["paused"]:
            break
    s1 = rec["step"]
    time.sleep(0.5)
    _, rec = _frames(v, 2)
    assert rec["paused"] and rec["step"] == s1
    v._on_key(key.LEFT, 0)                               # seek back 5 s while paused
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end:
        _, rec = _frames(v, 2)
        if rec["step"] < s1 - 30:
            break
    assert abs(rec["step"] - (s1 - 50)) <= 2
    v._on_key(key.SPACE, 0)
    v._on_key(key.UP, 0)
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end:
        _, rec = _frames(v, 2)
        if rec["speed"] == 2.0:
            break
    assert rec["speed"] == 2.0 and not rec["paused"]
    assert not v.sound.available and v.sound.reason    # no audio device here: one notice


def test_resize(log_viewer):
    v = log_viewer
    v.window.set_size(480, 270)
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end and v.renderer.width != 480:
        v.run(frames=1, continuous=True)
        time.sleep(0.1)
    assert (v.renderer.width, v.renderer.height) == (480, 270)
    img = v.screenshot()
    assert img.shape == (270, 480, 3) and img.std() > 15
    v.window.set_size(*SIZE)                  # back, for the tests after this one
    t_end = time.monotonic() + 10
    while time.monotonic() < t_end and v.renderer.width != SIZE[0]:
        v.run(frames=1, continuous=True)
        time.sleep(0.1)


def test_monitor_feed_end_to_end(xdisplay, shared_logs, tmp_path):
    """The --server path over real UDP on 127.0.0.1 against the replay server."""
    from stimuli.live.viewer import Viewer

    game = read_game(shared_logs / LOG11)
    with ReplayServer(shared_logs / LOG11, port=0, speed=1.0, start_cycle=2000) as srv:
        srv.start(max_seconds=60)
        with Viewer({"server": ("127.0.0.1", srv.port)}, size=SIZE, camera="broadcast",
                    sound=False, notice=lambda m: None) as v:
            stats = v.run(frames=40, screenshot=tmp_path / "live.png", continuous=False,
                          wait_for_players=20)
            img = v.screenshot()
            check_scene(img)
            rec = v.record
            assert rec["live"] and rec["present"].sum() == 22
            assert tuple(t.decode() for t in rec["teams"]) == game.team_names
            first = int(np.searchsorted(game.time, 2000))
            assert rec["cycle"] == game.time[first + int(rec["step"])]
            # players where the log says: the live steps count from the first show sent
            v_game = _shifted(game, first)
            players_where_the_log_says(v, img, v_game)
            assert stats["steps_displayed"] >= 10
            assert stats["delay_s_median"] >= 0            # measured; its size is `vrc bench view`'s


def _shifted(game, first):
    from types import SimpleNamespace
    return SimpleNamespace(pos=game.pos[first:])


def test_vrc_view_command(xdisplay, shared_logs, tmp_path):
    png = tmp_path / "cli.png"
    env = {**os.environ, "DISPLAY": xdisplay}
    out = subprocess.run([sys.executable, "-m", "vrc", "view", str(shared_logs / LOG11),
                          "--start", "3000", "--frames", "8", "--size", "320x180",
                          "--screenshot", str(png), "--no-sound", "--detail", "kick"],
                         capture_output=True, text=True, timeout=180, env=env)
    assert out.returncode == 0, out.stderr
    stats = json.loads(out.stdout.strip().splitlines()[-1])
    assert stats["frames_drawn"] >= 8 and png.stat().st_size > 2000
    bad = subprocess.run([sys.executable, "-m", "vrc", "view"], capture_output=True,
                         text=True, timeout=60, env=env)
    assert bad.returncode == 2 and "exactly one of" in bad.stderr
    nodisp = {k: v for k, v in env.items() if k != "DISPLAY"}
    bad = subprocess.run([sys.executable, "-m", "vrc", "view", str(shared_logs / LOG11)],
                         capture_output=True, text=True, timeout=60, env=nodisp)
    assert bad.returncode == 2 and "X display" in bad.stderr


def test_waiting_for_a_server_and_mouse_orbit(xdisplay):
    """No server yet: the window says so (and keeps asking); the mouse orbits the free camera."""
    from stimuli.live.viewer import Viewer

    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    with Viewer({"server": ("127.0.0.1", port)}, size=SIZE, sound=False,
                notice=lambda m: None) as v:
        t_end = time.monotonic() + 30             # (the process may start slowly under load)
        while time.monotonic() < t_end and v.record is None:
            v.run(seconds=0.5)
        v.run(seconds=0.5)
        assert v.record is not None and v.record["step"] < 0
        assert v.record["state_text"].decode() == f"connecting to 127.0.0.1:{port}"
        img = v.screenshot()
        assert img[-24:].max() > 200                       # the status line says why
        az, dist = v.orbit["azimuth"], v.orbit["distance"]
        v._on_drag(100, 100, 40, -10, 1, 0)
        v._on_scroll(100, 100, 0, 2)
        assert v.camera == "free"
        assert v.orbit["azimuth"] != az and v.orbit["distance"] < dist


def test_vrc_view_bad_input(xdisplay, tmp_path):
    env = {**os.environ, "DISPLAY": xdisplay}
    for argv, text in ((["/nonexistent.rcg"], "no such file"),
                       (["--server", "localhost:99999"], "port"),
                       (["x.rcg", "--lookahead", "9"], "lookahead")):
        out = subprocess.run([sys.executable, "-m", "vrc", "view", *argv], capture_output=True,
                             text=True, timeout=120, env=env)
        assert out.returncode == 2 and text in out.stderr, out.stderr
        assert "Traceback" not in out.stderr


def test_the_goal_is_as_wide_as_the_server_says(xdisplay, shared_logs, tmp_path):
    """The goal width comes from the server_param message (live) and from the log's header
    (log playback), not the default."""
    import gzip

    from stimuli.live.viewer import Viewer

    lines = gzip.open(shared_logs / LOG11, "rt").read().split("\n")[:400]
    wide = tmp_path / "wide_goal.rcg"
    wide.write_text("\n".join(ln.replace("(goal_width 14.02)", "(goal_width 20)")
                              for ln in lines) + "\n")
    assert "(goal_width 20)" in wide.read_text()
    with ReplayServer(wide, port=0, speed=1.0, start_cycle=100) as srv:
        srv.start(max_seconds=60)
        with Viewer({"server": ("127.0.0.1", srv.port)}, size=(320, 180), sound=False,
                    notice=lambda m: None) as v:
            v.run(frames=3, wait_for_players=60)
            assert float(v.record["goal_width"]) == 20.0
            assert v.goal_width == 20.0 and v.renderer.goal_width == 20.0
    with Viewer({"log": str(wide), "start": 100}, size=(320, 180), sound=False,
                notice=lambda m: None) as v:
        v.run(frames=3, continuous=True)
        assert v.renderer.goal_width == 20.0
