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
import viewer_states as vs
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


# -- the overlay's layout ---------------------------------------------------------------------
def drawn_texts(v):
    """Every text the overlay draws now: (strip, text, ink box in window px (x0, y0, x1, y1),
    the strip's rectangle), measured with the strip's own font as TextStrip draws it."""
    out = []
    for strip, top in v.strips():
        rect = (0, top, strip.w, top + strip.h)
        for text, x, _ in strip.text or ():
            l, t, r, b = strip.font.getbbox(text, anchor="lm")
            y = top + strip.h // 2
            out.append((strip, text, (x + l, y + t, x + r, y + b), rect))
    return out


def _overlaps(a, b, gap=2):
    return not (a[2] + gap <= b[0] or b[2] + gap <= a[0] or a[3] <= b[1] or b[3] <= a[1])


@pytest.mark.parametrize("size", vs.SIZES, ids=lambda s: f"{s[0]}x{s[1]}")
def test_the_overlay_never_overlaps_nor_is_cut(xdisplay, shared_logs, tmp_path, size):
    """Every state of the overlay (tests/viewer_states.py) at 1280x720 and 1024x576: each
    text inside its strip and the window, no two texts overlapping, no two strips either;
    and what the state is about is there to read."""
    from stimuli.live.viewer import Viewer

    w, h = size
    with Viewer({"log": str(shared_logs / LOG11), "start": 2000}, size=size,
                camera="broadcast", sound=False, notice=lambda m: None, adaptive=False) as v:
        v.run(frames=3, continuous=True)
        base = v.record.copy()
        for help_on in (False, True):
            v.show_help = help_on
            for name, fields in vs.STATES.items():
                rec = vs.record(base, fields)
                vs.show_state(v, rec)
                where = f"{w}x{h} {name!r}{' with help' if help_on else ''}"
                texts = drawn_texts(v)
                rects = [(0, top, s.w, top + s.h) for s, top in v.strips()]
                for i, a in enumerate(rects):
                    assert a[0] >= 0 and a[1] >= 0 and a[2] <= w and a[3] <= h, (where, a)
                    assert not any(_overlaps(a, b, 0) for b in rects[i + 1:]), (where, rects)
                for strip, text, box, rect in texts:
                    assert (box[0] >= rect[0] and box[1] >= rect[1] and box[2] <= rect[2]
                            and box[3] <= rect[3]), (where, text, box, rect)
                for i, (_, ta, a, _) in enumerate(texts):
                    for _, tb, b, _ in texts[i + 1:]:
                        assert not _overlaps(a, b), (where, ta, a, tb, b)
                _check_said(v, rec, texts, where)
        v.screenshot(tmp_path / "last.png")


def _check_said(v, rec, texts, where):
    """What the state is about is on the screen: the state's text (its start, if shortened),
    the flags, the clock, real team names whole."""
    every = " ".join(t for _, t, _, _ in texts)
    state = rec["state_text"].decode()
    status = v.bottom.text[0][0]
    assert status.startswith(state[:40]), (where, status)
    if rec["paused"]:
        assert "PAUSED" in every, where
    if rec["live"] and rec["behind_s"] >= 0.5:
        assert f"{float(rec['behind_s']):.1f} s behind the server" in every, where
    if not rec["live"] and rec["speed"] != 1.0:
        assert f"x{float(rec['speed']):g}" in every, where
    if rec["step"] >= 0:
        mins, secs = divmod(int(rec["cycle"]) // 10, 60)
        assert f"{mins:02d}:{secs:02d}" in every, where
    for team in rec["teams"]:
        if team.decode() in ("HELIOS_A", "HELIOS_B"):
            assert team.decode() in [t for _, t, _, _ in texts], (where, team)
    if rec["message"] and len(state) < 60:
        assert rec["message"].decode()[:20] in status, (where, status)


def test_the_delay_is_shown_only_while_the_game_is_live(xdisplay, shared_logs):
    """The status line's delay: in the live states only; never while waiting for players
    after a restart, never in a log, when silent or when the game is over."""
    from stimuli.live.viewer import Viewer

    with Viewer({"log": str(shared_logs / LOG11), "start": 2000}, size=(1280, 720),
                camera="broadcast", sound=False, notice=lambda m: None, adaptive=False) as v:
        v.run(frames=3, continuous=True)
        base = v.record.copy()
        order = ["live", "restart, waiting for players", "restart", "server silent", "live",
                 "game over", "behind the server"] + list(vs.STATES)
        for name in order:
            vs.show_state(v, vs.record(base, vs.STATES[name]), delay=19.76)
            status = v.bottom.text[0][0]
            assert ("delay 19.76 s" in status) == (name in vs.LIVE_STATES), (name, status)


def test_a_mid_game_restart_in_the_terminal_and_the_overlay(xdisplay, shared_logs):
    """A server stopped in the middle of a game and a new one started on its port (over UDP,
    the monitor protocol): the terminal prints every text the overlay shows, in the same
    words and order; the old game's delay is not shown while the new one waits for players."""
    import re

    from stimuli.live.viewer import Viewer

    def headline(text):                              # without the counting seconds
        return re.sub(r"\b\d+ s\b", "N s", text)

    notices = []
    seen = []                                        # (state text, status line) drawn

    def watch(v, seconds, until=lambda: False):
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            v.run(seconds=0.05)
            if v.record is not None and v.bottom.text:
                seen.append((v.record["state_text"].decode(), v.bottom.text[0][0]))
                if until():
                    return True
        return False

    first = ReplayServer(shared_logs / LOG11, port=0, start_cycle=2000)
    port = first.port
    first.start(max_seconds=60)
    second = None
    try:
        with Viewer({"server": ("127.0.0.1", port)}, size=(1280, 720), camera="broadcast",
                    sound=False, notice=notices.append) as v:
            assert watch(v, 40, lambda: "delay" in seen[-1][1] and seen[-1][0] == "live")
            first.stop()                              # mid-game
            assert watch(v, 10, lambda: seen[-1][0].startswith("server silent"))
            second = ReplayServer(shared_logs / LOG11, port=port, lifecycle=True,
                                  start_cycle=2000, end_cycle=2100, no_players_s=1.0,
                                  pre_kickoff_s=1.0)
            second.start(max_seconds=60)
            assert watch(v, 20, lambda: "a new game" in seen[-1][0])
            assert watch(v, 20, lambda: seen[-1][0] == "live")
    finally:
        first.stop()
        if second is not None:
            second.stop()
    texts = [t for t, _ in seen]
    assert "reconnected: a new game - waiting for players" in texts, texts
    for text, status in seen:
        if "waiting for players" in text:
            assert "delay" not in status, (text, status)
    heads = [headline(t) for t in texts if t]
    shown = [t for i, t in enumerate(heads) if i == 0 or t != heads[i - 1]]
    said = [headline(n[len("vrc view: "):]) for n in notices if n.startswith("vrc view: ")]
    it = iter(said)
    assert all(s in it for s in shown), (shown, said)      # each, in this order
    assert "reconnected: a new game" in said, said
