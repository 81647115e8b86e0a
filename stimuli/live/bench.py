"""Benchmark of the live viewer: render rate, animation rate under a 10 Hz stream, delay.

``vrc bench view`` prints (and returns as a dict):

1. render frames per second of the viewer window at 1280x720 (the animation process running
   beside it, as in use), per antialiasing setting held fixed, and with the viewer's default
   adaptive quality (4x MSAA asked for; a step down while frames miss the 33 ms budget);
2. the animation rate under a live 10 Hz stream of 22 players (the replay server on
   127.0.0.1 -> UDP -> monitor client -> incremental animation -> shared buffer), without a
   window: frames published per second, milliseconds per animation call, the largest lag
   behind the input;
3. the delay from a show message's arrival to its first display, with the window drawing.
"""
from __future__ import annotations

import time

import numpy as np

from stimuli.xdisplay import x_display


def render_rate(log, size=(1280, 720), antialias="msaa4", seconds=8.0, start=2000,
                camera="corner", adaptive=False) -> dict:
    from stimuli.live.viewer import Viewer

    with Viewer({"log": str(log), "start": start}, size=size, camera=camera, sound=False,
                antialias=antialias, notice=lambda m: None, adaptive=adaptive) as v:
        v.run(frames=5, continuous=True)             # warm up (shaders, first frames)
        v.rendered, v.render_times, v.delays = 0, [], []
        return v.run(seconds=seconds, continuous=True)


def animation_rate(log, seconds=10.0, start=2000, lookahead=None) -> dict:
    from stimuli.live.animator import STATE_DTYPE, Pipeline, ServerSource
    from stimuli.live.latest import LatestBuffer
    from stimuli.live.replay import ReplayServer

    from stimuli.live import defaults as D

    lookahead = D.LOOKAHEAD_STEPS if lookahead is None else lookahead
    buf = LatestBuffer(STATE_DTYPE)
    with ReplayServer(log, port=0, speed=1.0, start_cycle=start) as srv:
        srv.start(max_seconds=seconds + 10)
        src = ServerSource("127.0.0.1", srv.port)
        pipe = Pipeline(src, buf, "both", lookahead=lookahead)
        try:
            t0 = None
            lags, pub0, steps0 = [], 0, 0
            t_end = time.monotonic() + seconds + 5
            while time.monotonic() < t_end:
                pipe.tick(0.01)
                if t0 is None and pipe.published:
                    t0, pub0, steps0 = time.monotonic(), pipe.published, src.n_steps
                    calls0, sec0 = pipe.anim.calls, pipe.anim.seconds
                    t_end = t0 + seconds
                seq, rec = buf.read()
                if seq and rec["step"] >= 0:
                    lags.append(float(rec["newest_step"] - rec["step"]))
            el = time.monotonic() - t0
            players = int(rec["present"].sum())
            calls = pipe.anim.calls - calls0
            return {"players": players, "seconds": el,
                    "input_hz": (src.n_steps - steps0) / el,
                    "anim_fps": (pipe.published - pub0) / el,
                    "anim_ms_per_call": 1000 * (pipe.anim.seconds - sec0) / max(calls, 1),
                    "anim_calls_per_s": calls / el,
                    "cpu_share_of_one_core": (pipe.anim.seconds - sec0) / el,
                    "lag_steps_max": float(np.max(lags[10:])) if len(lags) > 10 else None,
                    "lag_steps_median": float(np.median(lags)) if lags else None}
        finally:
            src.close()
            buf.close()


def _serve(log, port, start, seconds):
    from stimuli.live.replay import ReplayServer

    srv = ReplayServer(log, port=port, speed=1.0, start_cycle=start)
    try:
        srv.run(max_seconds=seconds)
    finally:
        srv.stop()


def _free_port() -> int:
    import socket
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


def delay(log, size=(1280, 720), seconds=10.0, start=2000, antialias="msaa4",
          adaptive=True) -> dict:
    """The server in its own process (as rcssserver is), the viewer drawing as in use."""
    import multiprocessing as mp

    from stimuli.live.viewer import Viewer

    port = _free_port()
    server = mp.get_context("spawn").Process(target=_serve, daemon=True,
                                             args=(str(log), port, start, seconds + 60))
    server.start()
    try:
        with Viewer({"server": ("127.0.0.1", port)}, size=size, camera="corner",
                    sound=False, antialias=antialias, notice=lambda m: None,
                    adaptive=adaptive, wait=True) as v:      # the server may start slowly
            v.run(frames=5, wait_for_players=30)
            v.rendered, v.render_times, v.delays = 0, [], []
            return v.run(seconds=seconds)
    finally:
        server.terminate()
        server.join(timeout=10)


def run_all(log, seconds=8.0, size=(1280, 720), antialias=("msaa4", "none"), out=print) -> dict:
    import os

    with x_display():
        res = {"log": str(log), "size": f"{size[0]}x{size[1]}",
               "load_before": [round(v, 2) for v in os.getloadavg()]}
        out(f"machine load (1, 5, 15 min) before: {res['load_before']} on {os.cpu_count()} cores")
        for aa, adaptive in [(a, False) for a in antialias] + [(antialias[0], True)]:
            r = render_rate(log, size, aa, seconds, adaptive=adaptive)
            name = f"render_{aa}" + ("_adaptive" if adaptive else "")
            res[name] = r
            out(f"render {size[0]}x{size[1]} {aa}{' adaptive' if adaptive else ''}: "
                f"{r['render_fps']:.1f} frames/s (draw {r['draw_ms_median']:.1f} ms median; "
                f"animation beside it {r['anim_fps']:.1f} fps; drawn at {r['quality']})")
        a = animation_rate(log, seconds)
        res["animation"] = a
        out(f"animation under a 10 Hz stream, {a['players']} players: {a['anim_fps']:.1f} "
            f"frames/s published, input {a['input_hz']:.1f} Hz, {a['anim_ms_per_call']:.1f} ms "
            f"per call ({a['anim_calls_per_s']:.1f} calls/s, {100 * a['cpu_share_of_one_core']:.0f}% "
            f"of a core), lag behind input max {a['lag_steps_max'] or 0:.1f} steps")
        d = delay(log, size, seconds, antialias=antialias[0])
        res["delay"] = d
        out(f"show arrival -> first display ({antialias[0]} adaptive, {d['quality']}, window "
            f"drawing at {d['render_fps']:.1f} fps): median {d['delay_s_median']:.3f} s, p95 "
            f"{d['delay_s_p95']:.3f} s, max {d['delay_s_max']:.3f} s over "
            f"{d['steps_displayed']} displayed frames (goal < 0.5 s)")
        res["load_after"] = [round(v, 2) for v in os.getloadavg()]
        out(f"machine load (1, 5, 15 min) after: {res['load_after']}")
        return res
