"""Incremental animation: chained windows against one long window, and the source +
animation pipeline on a log clock and on a live UDP feed (10 Hz, 22 players)."""
from __future__ import annotations

import time

import numpy as np
import pytest

from stimuli.animation import CONDITIONS, animate
from stimuli.errors import StimuliError
from stimuli.live.animator import STATE_DTYPE, Animator, LogSource, Pipeline, ServerSource, step_game
from stimuli.live.latest import LatestBuffer
from stimuli.live.replay import ReplayServer
from stimuli.rcg import read_game

LOG11 = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"


@pytest.fixture(scope="module")
def game11(shared_logs):
    return read_game(shared_logs / LOG11)


def test_step_game_counts_every_show(game11):
    g = step_game(game11)
    np.testing.assert_array_equal(g.time, np.arange(game11.n_frames))
    np.testing.assert_array_equal(g.kicks["time"], game11.kicks["frame"])
    assert (game11.time[1:] == game11.time[:-1]).any()      # stoppages exist in this log


@pytest.mark.parametrize("condition,hook", [("both", True), ("none", True), ("both", False)])
def test_chained_windows_match_one_window(game11, condition, hook):
    """hook: the engine takes the phase at an interior frame (phase_cycle); without it the
    animator measures the seam offset and animates twice - the same result."""
    g = step_game(game11)
    s0, n = 3000, 60
    ref = animate(g, s0, n, condition, align_kicks=False)     # as the viewer animates
    a = Animator(lambda lo, hi: g, condition)
    a._seam_hook = hook
    a.reset(s0)
    frames = []
    for s in range(s0 + 1, s0 + n + 1):               # one step per call, as live
        frames += a.advance(s, g.n_frames)
    assert len(frames) == 2 * n
    assert (a.passes > 0) == (not hook and condition != "none")
    np.testing.assert_allclose([f.step for f in frames], s0 + np.arange(2 * n) / 2)
    slots = np.flatnonzero(frames[0].present)
    assert len(slots) == 22
    joints = np.stack([f.joints for f in frames])[:, slots]
    np.testing.assert_allclose(np.stack([f.ball for f in frames]), ref.ball, atol=1e-5)
    d = np.linalg.norm(joints - ref.joints, axis=-1)
    if condition == "none":
        assert d.max() < 1e-4
    else:
        # the gait phase is carried across seams: nearly everything identical ...
        assert np.median(d) < 0.005 and np.percentile(d, 95) < 0.05
    # ... and the seams add no jumps: per-frame joint motion as in the one long window
    step = lambda x: np.linalg.norm(np.diff(x, axis=0), axis=-1)   # noqa: E731
    assert np.percentile(step(joints), 99) <= np.percentile(step(ref.joints), 99) * 1.05 + 1e-3
    assert step(joints).max() <= step(ref.joints).max() * 1.05 + 1e-3


def _known_until(game, hi):
    """The game as a live viewer has it when steps 0 .. hi-1 have arrived."""
    import dataclasses

    fields = ["time", "stoppage", "playmode", "score", "ball", "ptype", "state", "pos", "vel",
              "body", "neck", "view_quality", "view_width", "stamina", "counters", "point",
              "focus_target", "focus_point"]
    return dataclasses.replace(game, **{k: getattr(game, k)[:hi] for k in fields},
                               kicks=game.kicks[game.kicks["frame"] < hi])


def test_live_lookahead_moves_like_full_knowledge(game11):
    """With the default 0.3 s look-ahead, knowing only the past and 3 steps ahead, the
    motion moves frame to frame like the animation that knows the whole game."""
    from stimuli.live import defaults as D

    g = step_game(game11)
    s0, n, la = 3000, 100, D.LOOKAHEAD_STEPS
    ref = animate(g, s0, n, "both", align_kicks=False)
    a = Animator(lambda lo, hi: _known_until(g, hi), "both")
    a.reset(s0)
    frames = []
    for s in range(s0 + 1, s0 + n + 1):
        frames += a.advance(s, s + la)
    slots = np.flatnonzero(frames[0].present)
    joints = np.stack([f.joints for f in frames])[:, slots]
    d = np.linalg.norm(joints - ref.joints, axis=-1)
    assert np.median(d) < 0.005
    step = lambda x: np.linalg.norm(np.diff(x, axis=0), axis=-1)   # noqa: E731
    assert step(joints).max() <= step(ref.joints).max() * 1.05 + 1e-3
    assert np.percentile(step(joints), 99) <= np.percentile(step(ref.joints), 99) * 1.05


def test_animator_rejects_unknown_condition(game11):
    with pytest.raises(StimuliError):
        Animator(lambda lo, hi: game11, "dance")


def _run(pipe, seconds, check=None):
    t_end = time.monotonic() + seconds
    while time.monotonic() < t_end:
        pipe.tick(0.005)
        if check is not None and check():
            return True
    return False


def test_log_pipeline_clock_and_controls(shared_logs, game11):
    buf = LatestBuffer(STATE_DTYPE)
    try:
        src = LogSource(shared_logs / LOG11, start_cycle=2000, speed=2.0)
        first = int(np.searchsorted(game11.time, 2000))
        pipe = Pipeline(src, buf, "both")
        _run(pipe, 1.5)
        seq, rec = buf.read()
        assert seq > 10
        # 1.5 s at speed 2 = about 30 steps after the start; the clock is followed closely
        assert first + 20 <= rec["step"] <= first + 40
        assert rec["cycle"] == game11.time[int(rec["step"])]
        assert rec["present"].sum() == 22
        assert rec["teams"][0].decode() == game11.team_names[0]
        # players stand where the log says at step frames (kick shifts are at most 0.5 m)
        k = int(rec["step"])
        if rec["step"] == k:
            pel = rec["joints"][:, 0, :2]
            assert np.abs(pel - game11.pos[k]).max() < 0.8
        pipe.control(("pause",))
        _run(pipe, 0.3)
        s1 = buf.read()[1]["step"]
        _run(pipe, 0.5)
        assert buf.read()[1]["step"] == s1 and buf.read()[1]["paused"]
        pipe.control(("pause",))
        pipe.control(("seek", -5.0))                # 5 s back = 50 steps
        _run(pipe, 0.3)
        assert abs(buf.read()[1]["step"] - (s1 - 50)) < 12
        pipe.control(("condition", "none"))
        _run(pipe, 0.5)
        assert CONDITIONS[buf.read()[1]["condition"]] == "none"
        pipe.control(("speed", 4.0))
        _run(pipe, 0.3)
        assert buf.read()[1]["speed"] == 4.0
    finally:
        buf.close()


def test_live_pipeline_keeps_up_with_a_10hz_stream(shared_logs, game11):
    buf = LatestBuffer(STATE_DTYPE)
    with ReplayServer(shared_logs / LOG11, port=0, speed=1.0, start_cycle=3000) as srv:
        srv.start(max_seconds=30)
        src = ServerSource("127.0.0.1", srv.port)
        pipe = Pipeline(src, buf, "both")            # look-ahead 3 steps (0.3 s)
        try:
            delays, lags, steps = [], [], set()
            t_end = time.monotonic() + 4.0
            last = None
            while time.monotonic() < t_end:
                pipe.tick(0.01)
                seq, rec = buf.read()
                if seq and rec["step"] >= 0 and rec["step"] != last:
                    last = rec["step"]
                    steps.add(float(rec["step"]))
                    lags.append(rec["newest_step"] - rec["step"])
                    if rec["step"] == int(rec["step"]):
                        delays.append(time.monotonic() - rec["arrival"])
            assert rec["present"].sum() == 22
            # rates and delays are measured by `vrc bench view`, not asserted here
            assert len(steps) > 10 and len(delays) > 0
            assert max(lags[5:]) <= 6              # never behind the input (3 = look-ahead)
            pipe.control(("pause",))               # live pause: the picture stands ...
            _run(pipe, 1.2)
            held = buf.read()[1]
            _run(pipe, 0.8)
            now = buf.read()[1]
            assert now["paused"] and now["step"] == held["step"]
            assert now["newest_step"] > held["newest_step"]      # ... the input goes on
            pipe.control(("pause",))
            _run(pipe, 0.5)
            assert not buf.read()[1]["paused"] and buf.read()[1]["step"] > held["step"]
            n = src.n_steps
            first = int(np.searchsorted(game11.time, 3000))
            np.testing.assert_array_equal(src.game.cycle[:n], game11.time[first:first + n])
        finally:
            src.close()
            buf.close()


def test_slow_reader_gets_the_newest_frame(shared_logs, game11):
    """The viewer's process layout: the pipeline in its own process, a reader that takes
    0.3 s per frame: it always gets the newest frame (others dropped), never a queued one."""
    import multiprocessing as mp

    from stimuli.live.animator import run_pipeline

    ctx = mp.get_context("spawn")
    buf = LatestBuffer(STATE_DTYPE)
    control, child = ctx.Pipe()
    spec = {"log": str(shared_logs / LOG11), "start": 4000, "speed": 1.0}
    p = ctx.Process(target=run_pipeline, args=(spec, buf.name, child))
    p.start()
    try:
        assert control.poll(120) and control.recv() == "ok"
        t_end = time.monotonic() + 30
        while buf.sequence == 0 and time.monotonic() < t_end:
            time.sleep(0.05)
        reads = []
        for _ in range(10):
            time.sleep(0.3)                     # a slow renderer
            seq, rec = buf.read()
            reads.append((time.monotonic(), seq, float(rec["step"]), float(rec["arrival"])))
        seqs = np.array([r[1] for r in reads])
        steps = np.array([r[2] for r in reads])
        # frames were dropped (6 published per 0.3 s), the reader never queued them
        assert np.median(np.diff(seqs)) >= 2
        # the frames follow the playback clock of 10 steps/s (how late each read is, is a
        # figure of `vrc bench view`, not asserted here)
        elapsed = reads[-1][0] - reads[0][0]
        assert abs((steps[-1] - steps[0]) - elapsed / 0.1) <= 10
        assert (np.diff(steps) > 0).all()
        control.send(("condition", "kick"))
        t_end = time.monotonic() + 10
        while time.monotonic() < t_end and buf.read()[1]["condition"] != CONDITIONS.index("kick"):
            time.sleep(0.05)
        assert buf.read()[1]["condition"] == CONDITIONS.index("kick")
    finally:
        control.send(("stop",))
        p.join(timeout=20)
        buf.close()
    assert p.exitcode == 0


def test_pipeline_process_reports_bad_input(tmp_path):
    import multiprocessing as mp

    from stimuli.live.animator import run_pipeline

    ctx = mp.get_context("spawn")
    buf = LatestBuffer(STATE_DTYPE)
    control, child = ctx.Pipe()
    p = ctx.Process(target=run_pipeline,
                    args=({"log": str(tmp_path / "none.rcg")}, buf.name, child))
    p.start()
    try:
        assert control.poll(120)
        assert "no such file" in control.recv()
    finally:
        p.join(timeout=20)
        buf.close()
    assert p.exitcode == 0


def test_pipeline_process_ends_when_the_viewer_is_gone(shared_logs):
    """The viewer's end of the pipe closing (the viewer killed, however) ends the process."""
    import multiprocessing as mp

    from stimuli.live.animator import run_pipeline

    ctx = mp.get_context("spawn")
    buf = LatestBuffer(STATE_DTYPE)
    control, child = ctx.Pipe()
    p = ctx.Process(target=run_pipeline,
                    args=({"log": str(shared_logs / LOG11), "start": 100}, buf.name, child))
    p.start()
    child.close()
    try:
        assert control.poll(120) and control.recv() == "ok"
        control.close()
        p.join(timeout=20)
        assert p.exitcode == 0
    finally:
        if p.is_alive():
            p.kill()
        buf.close()
