"""`vrc online bench`: clip start latency and frames shown in headless Chromium."""
from __future__ import annotations

from pathlib import Path

from vrc.commands import size_arg

GROUP = "online"
NAME = "bench"
HELP = "benchmark the online session's clip playback in headless Chromium"
DESCRIPTION = """\
Builds a site from each stimulus set, serves it on 127.0.0.1 and plays --clips clips of it in
headless Chromium (Debian's chromium, software rendering) at their native rate, answering every
screen at once; prints per set and window size the clip start latency after the ready screen
(median / max), the frames shown per clip (mean / min of the frames expected), the longest gap
between two shown frames and the late frames, as the page recorded them
(requestVideoFrameCallback). Speed is printed, never asserted.

examples:
  vrc online bench --stimuli set1280 set640                # each at its own clip size
  vrc online bench --stimuli set1280 --window 1280x720 640x360
"""


def add_arguments(p) -> None:
    p.add_argument("--stimuli", required=True, nargs="+", type=Path, metavar="DIR",
                   help="stimulus set folder(s) (made by `vrc stimuli build`)")
    p.add_argument("--window", nargs="+", type=size_arg, default=None, metavar="WxH",
                   help="browser window size(s) (default: each set's clip size)")
    p.add_argument("--clips", type=int, default=8, help="clips per measurement (default 8)")


def run(args) -> int:
    from experiment.online.bench import run_bench

    run_bench(args.stimuli, args.window, max(1, args.clips), log=lambda m: print(m, flush=True))
    return 0
