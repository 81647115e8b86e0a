"""experiment.player in a real PsychoPy window under Xvfb, on real H.264 clips made with PyAV.

Each test clip's frame i is grey level ``10 + 6 i`` on the top of its left half and ``250 - 6 i``
below (noise on the right, so the decoder has work), so the pixels read back from the window's
back buffer just before every flip tell which frame really is on screen, the right way up; the
flip log must say the same.
"""
from __future__ import annotations

import numpy as np
import pytest

import forkserver
from experiment.errors import SessionError
from experiment.player import (ClipPlayer, check_rate, first_flip, flips_per_frame,
                               frame_at_flip, refresh_from_rate, summarize)

pytestmark = [pytest.mark.xvfb]
W, H = 1280, 720


def _level(i: int) -> int:
    return 10 + 6 * i


def write_clip(path, frames: int = 40, fps: int = 20, size=(W, H)) -> bytes:
    """An H.264 clip whose frame i has grey level 10 + 6 i on its left half; returns its bytes."""
    import av
    w, h = size
    rng = np.random.default_rng(7)
    with av.open(str(path), "w") as out:
        st = out.add_stream("libx264", rate=fps)
        st.width, st.height, st.pix_fmt = w, h, "yuv420p"
        st.options = {"preset": "ultrafast", "qp": "0"}
        for i in range(frames):
            img = np.empty((h, w, 3), np.uint8)
            img[: h // 2, : w // 2] = _level(i)
            img[h // 2:, : w // 2] = 260 - _level(i)
            img[:, w // 2:] = rng.integers(0, 255, (h, w - w // 2, 3), dtype=np.uint8)
            for pkt in st.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                out.mux(pkt)
        for pkt in st.encode():
            out.mux(pkt)
    return path.read_bytes()


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    return {"c20": write_clip(d / "c20.mp4", 40, 20), "c7": write_clip(d / "c7.mp4", 14, 7),
            "path20": d / "c20.mp4"}


@pytest.fixture(scope="module")
def win(xdisplay):
    import pyglet
    pyglet.options["shadow_window"] = False
    from psychopy import visual
    w = visual.Window((640, 360), units="height", checkTiming=False, winType="pyglet",
                      color=(-1, -1, -1))
    yield w
    w.close()


def _flipper(win, seen: list):
    """The flip callback: draw, read the frame's grey level from the back buffer, pace, flip."""
    import time
    from psychopy import core
    from pyglet import gl as GL

    def flip(stim, not_before):
        stim.draw()
        top, low = (GL.GLubyte * 3)(), (GL.GLubyte * 3)()
        x = int(win.size[0] * 0.25)
        GL.glReadPixels(x, int(win.size[1] * 0.75), 1, 1, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, top)
        GL.glReadPixels(x, int(win.size[1] * 0.25), 1, 1, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, low)
        i = int(round((top[0] - 10) / 6))
        seen.append(i if abs(low[0] - (260 - _level(i))) <= 3 else -1)   # -1: upside down
        if not_before is not None:
            wait = not_before - core.getTime()
            if wait > 0:
                time.sleep(wait)
        return win.flip()
    return flip


def _play(win, source, fps, frames, ahead=False, slow=None, **kw):
    """Play once; ``ahead``: decode the whole clip first (as during a long ready screen), so
    that a busy test machine cannot make a frame late and the schedule itself is tested.

    ``slow`` {frame i: flip k}: a slow decoder (the player's test hook) that delivers frame i
    only once k flips have been made, whatever the speed of the machine.
    """
    import time
    seen: list[int] = []
    if ahead:
        kw["queue_frames"] = frames + 1
    if slow:
        def delay(i):
            end = time.monotonic() + 10.0
            while len(seen) < slow.get(i, 0) and time.monotonic() < end:
                time.sleep(0.001)
            return 0.0
        kw["decode_delay"] = delay
    p = ClipPlayer(win, source, refresh_from_rate(None, 60.0), fps=fps, frames=frames, **kw)
    try:
        p.prepare()
        while ahead and not p.decoder_done and p.buffered < frames:
            time.sleep(0.01)
        log = p.play(_flipper(win, seen))
        return log, seen, summarize(log, p)
    finally:
        p.close()


def _runs(log):
    """[(frame, number of consecutive flips)] of a flip log."""
    out = []
    for f in log:
        if out and out[-1][0] == f.frame:
            out[-1][1] += 1
        else:
            out.append([f.frame, 1])
    return [tuple(r) for r in out]


def test_schedule_arithmetic():
    assert [flips_per_frame(i, 60, 20) for i in range(5)] == [3] * 5
    assert [flips_per_frame(i, 72, 7) for i in range(7)] == [10, 10, 10, 11, 10, 10, 11]
    assert sorted({flips_per_frame(i, 144, 20) for i in range(20)}) == [7, 8]
    assert [flips_per_frame(i, 60, 7) for i in range(7)] == [8, 9, 8, 9, 8, 9, 9]
    assert all(frame_at_flip(first_flip(i, 60, 7), 60, 7) == i for i in range(30))
    assert frame_at_flip(first_flip(5, 60, 7) - 1, 60, 7) == 4
    with pytest.raises(SessionError, match="at least 40 Hz"):
        check_rate(30, 20, "s01_none.mp4")
    check_rate(40, 20)
    r = refresh_from_rate(1900.0, 60)
    assert r.paced and r.hz == 60 and "no vsync" in r.reason
    r = refresh_from_rate(59.94, 60)
    assert not r.paced and r.hz == 60 and r.to_dict()["pacing"] == "vsync"
    assert not refresh_from_rate(143.9, 60, again=144.1).paced            # vsync at 144 Hz
    r = refresh_from_rate(150.0, 60, again=171.0)                          # busy, no vsync
    assert r.paced and r.hz == 60 and "differ" in r.reason
    assert refresh_from_rate(None, 72).hz == 72
    # a software renderer has no vsync, however steady its flips (two Xvfb windows side by side)
    r = refresh_from_rate(125.04, 60, again=125.1, renderer="llvmpipe (LLVM 15.0.6, 256 bits)")
    assert r.paced and r.hz == 60 and "software OpenGL (llvmpipe" in r.reason
    assert not refresh_from_rate(143.9, 60, again=144.1, renderer="NVIDIA GeForce RTX 4070").paced


def test_a_software_renderer_is_paced_by_the_player(win):
    """The window's GL_RENDERER is read; under Xvfb (Mesa's llvmpipe) the flips are never
    taken for vsync, however steady they are."""
    from experiment.player import gl_renderer, is_software_renderer, measure_refresh
    name = gl_renderer()
    assert isinstance(name, str) and name
    calls = []
    real = win.getActualFrameRate

    def counted(**kw):
        calls.append(kw)
        return real(**kw)
    win.getActualFrameRate = counted
    try:
        r = measure_refresh(win, 60)
    finally:
        del win.getActualFrameRate
    if is_software_renderer(name):
        assert r.paced and r.hz == 60 and f"software OpenGL ({name})" in r.reason
        assert len(calls) == 1          # a second measurement could not change the pacing


def test_every_frame_for_its_flips_and_replay(win, clips, monkeypatch):
    for source in (clips["c20"], clips["path20"]):          # verified bytes, or a path
        log, seen, st = _play(win, source, 20, 40, ahead=True)
        assert _runs(log) == [(i, 3) for i in range(40)]  # in order, 3 flips each, the last too
        assert seen == [f.frame for f in log]              # what is on screen is what is logged
        assert [f.scheduled for f in log] == [f.frame for f in log] and st.frames_late == 0
        assert st.frames_shown == 40 and st.flips == 120
        assert all(abs(f.pts - f.frame / 20) < 1e-6 for f in log)
    # where the GL has no framebuffer blit, the fallback (a textured quad) shows the same
    monkeypatch.setattr("experiment.player._Textures._blit", lambda self, slot: self._quad(slot))
    log, seen, st = _play(win, clips["c20"], 20, 40, ahead=True)
    assert seen == [f.frame for f in log] and _runs(log) == [(i, 3) for i in range(40)]
    monkeypatch.undo()
    # a replay (a new presentation from the same bytes) starts with frame 0 on its first flip
    log, seen, _ = _play(win, clips["c20"], 20, 40, ahead=True)
    assert log[0].frame == 0 and seen[0] == 0 and _runs(log)[-1] == (39, 3)


def test_7fps_at_nominal_60hz(win, clips):
    log, seen, st = _play(win, clips["c7"], 7, 14, ahead=True)
    assert _runs(log) == [(i, flips_per_frame(i, 60, 7)) for i in range(14)]
    assert {n for _, n in _runs(log)} == {8, 9} and st.flips == first_flip(14, 60, 7) == 120
    assert seen == [f.frame for f in log] and st.frames_late == 0


def test_slow_decoder_holds_never_skips(win, clips):
    # frame 10 is due on flip 30, frame 25 on flip 75 (plus the flips held before it)
    slow = {10: 33, 25: 85}
    log, seen, st = _play(win, clips["c20"], 20, 40, slow=slow, queue_frames=2)
    runs = _runs(log)
    assert [f for f, _ in runs] == list(range(40))          # every frame, in order, none skipped
    assert seen == [f.frame for f in log]
    late = [f for f in log if f.late]
    assert st.frames_late == len(late) >= 3 + 3
    assert {f.frame for f in late} >= {9, 24}
    assert all(f.frame == f.scheduled - 1 for f in late)  # the previous frame held
    # hold policy: every frame still gets its full 3 flips, plus the late ones held
    n = dict(runs)
    assert all(n[i] - 3 == sum(1 for f in late if f.frame == i) for i in range(40))
    assert st.flips == 120 + st.frames_late
    # catch-up policy: frames after a late one are shortened (>= 1 flip), never skipped
    log, seen, st = _play(win, clips["c20"], 20, 40, slow=slow, queue_frames=2,
                          policy="catch-up")
    runs = _runs(log)
    assert [f for f, _ in runs] == list(range(40)) and seen == [f.frame for f in log]
    assert st.frames_late >= 6 and all(c >= 1 for _, c in runs)
    assert min(c for _, c in runs[10:]) < 3          # frames after a late one were shortened
    assert all(f.late == int(f.frame != f.scheduled) for f in log)
    assert log[-1].scheduled == 39 and st.flips >= 120


def test_refuses_slow_display_and_bad_clip(win, clips, tmp_path):
    p = ClipPlayer(win, clips["c20"], refresh_from_rate(None, 30.0), fps=20, frames=40,
                   name="s01_none.mp4")
    try:
        with pytest.raises(SessionError, match="s01_none.mp4: 20 frames per second need a "
                                               "display of at least 40 Hz"):
            p.prepare()
    finally:
        p.close()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video")
    p = ClipPlayer(win, bad.read_bytes(), refresh_from_rate(None, 60.0), name="bad.mp4")
    try:
        with pytest.raises(SessionError, match="bad.mp4: decoding failed at frame 0"):
            p.prepare()
    finally:
        p.close()
    with pytest.raises(SessionError, match="late policy"):
        ClipPlayer(win, clips["c20"], refresh_from_rate(None, 60.0), policy="skip")


@pytest.mark.parametrize("after_start", [False, True])
def test_close_after_an_interrupted_start(clips, monkeypatch, after_start):
    """Ctrl+C or SIGTERM inside the decoder's start(): close() must neither raise (which would
    hide the interrupt and fail the session's saving) nor leave the thread decoding."""
    import threading
    from experiment import player as mod
    real_start = threading.Thread.start
    started = []

    def interrupted(self):
        if after_start:
            real_start(self)
            started.append(self)
        raise KeyboardInterrupt

    monkeypatch.setattr(mod._Decoder, "start", interrupted)
    p = ClipPlayer(None, clips["c20"], refresh_from_rate(None, 60.0), fps=20, frames=40)
    with pytest.raises(KeyboardInterrupt):
        p.prepare()
    p.close()
    for t in started:
        t.join(timeout=5)
        assert not t.is_alive()


def test_session_honours_the_manifest_fps(tmp_path, xdisplay):
    """`vrc session run` on a set of 7 fps clips (manifest fps 7): 8/9 flips per frame at 60 Hz."""
    import csv
    import hashlib
    import json
    import sys
    from pathlib import Path

    from stimset_fixture import make_synthetic_set
    stim = make_synthetic_set(tmp_path / "stim", frames=14, n_sequences=1)
    man = json.loads((stim / "manifest.json").read_text())
    man["settings"]["fps"] = 7
    for c in man["clips"]:
        data = write_clip(stim / c["file"], 14, 7, size=(320, 180))
        c.update(fps=7, duration_s=2.0, sha256=hashlib.sha256(data).hexdigest())
    (stim / "manifest.json").write_text(json.dumps(man, indent=2))
    root = Path(__file__).resolve().parents[1]
    r = forkserver.run([sys.executable, "-m", "vrc", "session", "run", "--stimuli", str(stim),
                        "--participant", "F7", "--data", str(tmp_path / "data"), "--windowed",
                        "--window-size", "480x270", "--simulate", "--practice", "0"],
                       cwd=root, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    folder = tmp_path / "data" / "F7"
    rows = list(csv.DictReader(open(folder / "trials.csv")))
    frames = list(csv.DictReader(open(folder / "frames.csv")))
    assert len(rows) == 4
    for row in rows:
        first = [f for f in frames if f["trial"] == row["trial"] and f["viewing"] == "0"]
        n = {}
        for f in first:
            if f["late"] == "0":
                n[int(f["video_frame"])] = n.get(int(f["video_frame"]), 0) + 1
        assert n == {i: flips_per_frame(i, 60, 7) for i in range(14)}   # late flips aside
        assert int(row["frames_shown"]) == 14 and row["refresh_hz"] == "60"
        assert int(row["flips"]) == first_flip(14, 60, 7) + int(row["frames_late"])
