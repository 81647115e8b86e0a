"""`vrc online bench`: clip start latency and frames shown per clip in headless Chromium.

For each stimulus set a site is built (no practice trials) and served on 127.0.0.1; headless
Chromium (software rendering: --disable-gpu) opens it at a window of the given size and
Playwright answers every screen with keys at once, so that only the clips take time. Each
clip plays at its native rate; the page's own records (requestVideoFrameCallback) give, per
clip, the start latency (clip trial start, i.e. the end of the ready screen, to the first
frame shown), the frames shown of the frames expected, the longest gap between two shown
frames and the late frames. Nothing is asserted: the figures are printed (and returned).
"""
from __future__ import annotations

import statistics
import tempfile
import threading
import time
from pathlib import Path

from experiment.errors import SessionError


_SCREEN_JS = "window.VRC_SCREEN ? [window.VRC_SCREEN.kind, window.VRC_SCREEN.id] : ['', 0]"


def _answer(page, kind: str) -> None:
    if kind in ("instructions", "practice_done", "break", "resume", "debrief_intro", "end"):
        page.wait_for_selector("#vrc-btn-continue:not([disabled])")
        page.keyboard.press("Space")
    elif kind == "fullscreen":
        page.click("#jspsych-fullscreen-btn")
    elif kind == "review":
        page.keyboard.press("Space")
    elif kind == "choice":
        page.keyboard.press("a")
    elif kind in ("grade_a", "grade_b"):
        page.keyboard.press("ArrowRight")
        page.keyboard.press("Enter")
    elif kind in ("debrief_1", "debrief_2"):
        page.fill("#input-0", "bench")
        page.keyboard.press("Enter")


def bench_set(stimuli: Path, viewport: tuple[int, int], clips: int, log=print) -> dict:
    """Run ``clips`` trials of one set at one window size; returns the figures."""
    import csv

    from experiment.online.browser import chromium
    from experiment.online.server import make_server
    from experiment.online.site import build_site
    from experiment.stimset import load_stimulus_set

    sset = load_stimulus_set(stimuli)
    with tempfile.TemporaryDirectory(prefix="vrc-online-bench-") as tmp:
        site = build_site(stimuli, Path(tmp) / "site", practice=0, break_every=0, log=lambda m: None)
        srv = make_server(site, Path(tmp) / "data", port=0, log=lambda m: None)
        th = threading.Thread(target=srv.serve_forever, daemon=True)
        th.start()
        path = Path(tmp) / "data" / "BENCH" / "trials.csv"
        t0 = time.monotonic()
        try:
            with chromium(viewport) as (_b, ctx):
                page = ctx.new_page()
                page.goto(srv.url + "?participant=BENCH")
                seen = None
                deadline = time.monotonic() + 60 + clips * 30
                while time.monotonic() < deadline:
                    scr = page.evaluate(_SCREEN_JS)
                    if scr[1] != seen:
                        seen = scr[1]
                        _answer(page, scr[0])
                    rows = _read(path, csv)
                    if len(rows) >= clips:
                        break
                    time.sleep(0.02)
        finally:
            srv.shutdown()
            srv.server_close()
        rows = _read(path, csv)[:clips]
    if not rows:
        raise SessionError(f"{stimuli}: no trial finished in the browser")
    lat = [float(r["clip_start_latency_ms"]) for r in rows if r["clip_start_latency_ms"]]
    shown = [int(r["frames_shown"]) for r in rows]
    expected = [int(r["frames_expected"]) for r in rows]
    gaps = [float(r["longest_gap_ms"]) for r in rows if r["longest_gap_ms"]]
    c0 = sset.clips[0]
    return {"stimuli": str(stimuli), "clip": f"{c0.width}x{c0.height}", "fps": c0.fps,
            "viewport": "%dx%d" % viewport, "clips": len(rows),
            "latency_ms_median": statistics.median(lat), "latency_ms_max": max(lat),
            "frames_shown_mean": statistics.mean(shown), "frames_shown_min": min(shown),
            "frames_expected": statistics.mean(expected),
            "longest_gap_ms_max": max(gaps) if gaps else float("nan"),
            "frames_late_mean": statistics.mean(int(r["frames_late"] or 0) for r in rows),
            "refresh_estimate_hz": rows[0]["refresh_estimate_hz"],
            "wall_s": time.monotonic() - t0}


def _read(path: Path, csv) -> list[dict]:
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def run_bench(sets: list[Path], viewports: list[tuple[int, int]] | None, clips: int,
              log=print) -> list[dict]:
    """Every set at its own clip size (or at each of ``viewports``); prints one line each."""
    from experiment.stimset import load_stimulus_set

    results = []
    log("set | clip | window | clips | start latency ms (median / max) | frames shown "
        "(mean / min of expected) | longest gap ms (max) | late frames (mean) | refresh Hz")
    for s in sets:
        c0 = load_stimulus_set(s).clips[0]
        for vp in viewports or [(c0.width, c0.height)]:
            r = bench_set(Path(s), vp, clips, log=log)
            results.append(r)
            log(f"{Path(s).name} | {r['clip']} @ {r['fps']:g} fps | {r['viewport']} | {r['clips']} | "
                f"{r['latency_ms_median']:.1f} / {r['latency_ms_max']:.1f} | "
                f"{r['frames_shown_mean']:.1f} / {r['frames_shown_min']} of {r['frames_expected']:.0f} | "
                f"{r['longest_gap_ms_max']:.1f} | {r['frames_late_mean']:.1f} | {r['refresh_estimate_hz']}")
    return results
