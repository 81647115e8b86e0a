"""How many frames of each clip reach the screen: MovieStim (before) and the frame-locked player.

    python bench/session_playback.py STIMULUS_DIR [--clips 6] [--fullscreen] [--size 1280x720]
                                     [--refresh-hz 60] [--only movie|locked]

Plays clips of a stimulus set at their native rate in one PsychoPy window, through the session's
experiment.screens.Display: first each clip with PsychoPy's MovieStim, the way the session played
clips before issue 13 (frame picked by the wall clock, flips capped at MAX_FLIP_HZ), then with
the frame-locked player of experiment/player.py exactly as the session does now (verified bytes,
ready screen, flips paced to --refresh-hz where no vsync paces them). Prints per clip and player:
distinct frames shown / expected, late flips (frame-locked only: MovieStim skips instead), the
longest flip interval, decode ms per frame (frame-locked only), the process's CPU share and
resident memory, then a summary. No participant data is written. Run it on the lab computer, or
under Xvfb: ``xvfb-run -a -s "-screen 0 1280x720x24" python bench/session_playback.py DIR``.
"""
from __future__ import annotations

import argparse
import gc
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _rss_mib() -> float:
    for line in open("/proc/self/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def _play_moviestim(disp, clip):
    """The session's clip playback before issue 13 (PsychoPy 2026.2.5 MovieStim, ffpyplayer)."""
    from psychopy.visual.movies import MovieStim
    w, h = disp.win.size
    mov = MovieStim(disp.win, str(clip.path), noAudio=True, autoStart=False, units="height",
                    loop=False)
    fw, fh = mov.frameSize
    aspect = w / h
    mov.size = (aspect, aspect * fh / fw) if fw / fh >= aspect else (fw / fh, 1.0)
    disp.ready(None)
    disp.begin("clip")
    c0, w0 = _cpu(), time.perf_counter()
    mov.play()
    log = []
    while not mov.isFinished:
        mov.draw()
        log.append((disp.frame(), float(mov.pts)))
    end = log[0][0] + mov.duration if log else 0.0
    while log and log[-1][0] < end:      # the old session held the last drawn frame this long
        mov.draw()
        log.append((disp.frame(), float(mov.pts)))
    cpu = (_cpu() - c0) / (time.perf_counter() - w0)
    mov.unload()
    ts = [t for t, _ in log]
    return {"shown": len({round(p * clip.fps) for _, p in log}), "late": None,
            "longest_ms": 1000 * max(b - a for a, b in zip(ts, ts[1:])), "decode_ms": None,
            "cpu": cpu, "dur": ts[-1] - ts[0], "flips": len(log)}


def _play_locked(disp, clip):
    """The session's clip playback now: verified bytes, first frame before the ready screen."""
    from experiment.player import summarize
    from experiment.stimset import read_clip
    disp.load_clip(read_clip(clip), fps=clip.fps, frames=clip.frames, name=clip.file)
    disp.ready(None)
    c0, w0 = _cpu(), time.perf_counter()
    log = disp.play_clip(None, 0)
    cpu = (_cpu() - c0) / (time.perf_counter() - w0)
    st = summarize(log, disp.last_player)
    disp.unload_clip()
    return {"shown": st.frames_shown, "late": st.frames_late, "longest_ms": st.max_flip_interval_ms,
            "decode_ms": st.decode_ms_per_frame, "cpu": cpu, "dur": st.duration_s,
            "flips": st.flips}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stimuli", type=Path)
    ap.add_argument("--clips", type=int, default=6)
    ap.add_argument("--fullscreen", action="store_true")
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--refresh-hz", type=float, default=60.0)
    ap.add_argument("--only", choices=("movie", "locked"), default=None)
    a = ap.parse_args()
    from experiment.stimset import load_stimulus_set
    sset = load_stimulus_set(a.stimuli)
    import pyglet
    pyglet.options["shadow_window"] = False
    from psychopy import logging, visual
    logging.console.setLevel(logging.ERROR)
    from experiment.player import measure_refresh
    from experiment.responders import HumanResponder
    from experiment.screens import Display, load_texts
    w, h = (int(v) for v in a.size.split("x"))
    win = visual.Window((w, h), fullscr=a.fullscreen, units="height", checkTiming=False)
    refresh = measure_refresh(win, a.refresh_hz)
    print(f"window {[int(v) for v in win.size]} fullscreen={a.fullscreen}; {refresh.reason}")
    disp = Display(win, load_texts("en"), HumanResponder(), sset.colours, refresh=refresh)
    clips = sset.clips[: a.clips]
    print(f"{len(clips)} clips of {sset.folder} ({clips[0].width}x{clips[0].height}, "
          f"{clips[0].frames} frames at {clips[0].fps:g} fps)")
    modes = [("MovieStim", _play_moviestim), ("frame-locked", _play_locked)]
    if a.only:
        modes = [m for m in modes if m[0].startswith({"movie": "Movie", "locked": "frame"}[a.only])]
    results = {name: [] for name, _ in modes}
    print(f"{'clip':24s} {'player':12s} {'shown':>9s} {'late':>5s} {'flips':>6s} {'longest':>9s} "
          f"{'decode':>11s} {'CPU':>5s} {'duration':>9s} {'RSS':>8s}")
    for clip in clips:
        for name, play in modes:
            r = play(disp, clip)
            results[name].append(r)
            dec = "" if r["decode_ms"] is None else f"{r['decode_ms']:.2f} ms/f"
            late = "n/a" if r["late"] is None else str(r["late"])
            print(f"{clip.file:24s} {name:12s} {r['shown']:>4d}/{clip.frames:<4d} {late:>5s} "
                  f"{r['flips']:>6d} {r['longest_ms']:>6.1f} ms {dec:>11s} "
                  f"{100 * r['cpu']:>4.0f}% {r['dur']:>7.3f} s {_rss_mib():>5.0f} MiB")
    print()
    for name, rs in results.items():
        shares = [r["shown"] / c.frames for r, c in zip(rs, clips)]
        full = sum(r["shown"] == c.frames for r, c in zip(rs, clips))
        late = "" if rs[0]["late"] is None else f", late flips {sum(r['late'] for r in rs)} " \
                                                  f"(clips with 0 late: {sum(not r['late'] for r in rs)})"
        print(f"{name}: mean {100 * sum(shares) / len(shares):.1f} % of frames shown, worst "
              f"{100 * min(shares):.1f} %, every frame in {full} of {len(rs)} clips{late}, "
              f"longest flip {max(r['longest_ms'] for r in rs):.1f} ms, mean CPU "
              f"{100 * sum(r['cpu'] for r in rs) / len(rs):.0f} %")
    disp = None
    gc.collect()
    win.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
