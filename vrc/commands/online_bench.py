"""`vrc online bench`: clip start latency and frames shown in headless Chromium."""
from __future__ import annotations

from pathlib import Path

from vrc.commands import size_arg

GROUP = "online"
NAME = "bench"
HELP = "benchmark the online session's clip playback in headless Chromium, or its server under load"
DESCRIPTION = """\
Builds a site from each stimulus set, serves it on 127.0.0.1 and plays --clips clips of it in
headless Chromium (Debian's chromium, software rendering) at their native rate, answering every
screen at once; prints per set and window size the clip start latency after the ready screen
(median / max), the frames shown per clip (mean / min of the frames expected), the longest gap
between two shown frames and the late frames, as the page recorded them
(requestVideoFrameCallback). Speed is printed, never asserted.

With --load N: N simulated participants post to `vrc online serve` at once (a child process
on a free port of 127.0.0.1), each as its own HTTP client posting what the page posts (session,
every trial with its frame log, debrief, finish; resent after no answer or a 5xx, as the page
does), a trial every --pace seconds (default 2.5: the page's ~25 s compressed x10; 0 = flat
out), for at most --duration seconds. Prints the trial posts' latency (p50, p99, max), posts per
second, the server's CPU time and peak RSS, and every acknowledged trial against the rows on
disk (lost, duplicated). --kill-at S SIGKILLs the server S seconds in and starts it again.

examples:
  vrc online bench --stimuli set1280 set640                # each at its own clip size
  vrc online bench --stimuli set1280 --window 1280x720 640x360
  vrc online bench --stimuli set640 --load 200              # paced: a trial every 2.5 s each
  vrc online bench --stimuli set640 --load 50 --pace 0 --duration 20   # flat out
  vrc online bench --stimuli set640 --load 50 --kill-at 5 --json load.json
"""


def add_arguments(p) -> None:
    p.add_argument("--stimuli", required=True, nargs="+", type=Path, metavar="DIR",
                   help="stimulus set folder(s) (made by `vrc stimuli build`)")
    p.add_argument("--window", nargs="+", type=size_arg, default=None, metavar="WxH",
                   help="browser window size(s) (default: each set's clip size)")
    p.add_argument("--clips", type=int, default=8, help="clips per measurement (default 8)")
    g = p.add_argument_group("server under load (--load)")
    g.add_argument("--load", type=int, default=None, metavar="N",
                   help="N simulated participants posting at once (instead of the playback bench)")
    g.add_argument("--pace", type=float, default=2.5, metavar="S",
                   help="seconds between a participant's trials (default 2.5; 0: flat out)")
    g.add_argument("--duration", type=float, default=60.0, metavar="S",
                   help="no new trial after S seconds (default 60; every client stops 60 s later)")
    g.add_argument("--kill-at", type=float, default=None, metavar="S",
                   help="SIGKILL the server S seconds into the run and start it again")
    g.add_argument("--workers", type=int, default=1, metavar="N", help="server worker processes")
    g.add_argument("--url", default=None,
                   help="post to a server already running there instead (with --data, --server-pid)")
    g.add_argument("--data", type=Path, default=None, metavar="DIR",
                   help="with --url: its data folder, to count the rows on disk")
    g.add_argument("--server-pid", type=int, default=None, metavar="PID",
                   help="with --url: its process, for CPU and RSS")
    g.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the figures as JSON")


def run(args) -> int:
    if args.load is not None:
        import json

        from experiment.online.load import run_load
        from experiment.errors import SessionError
        if args.pace < 0 or args.duration <= 0 or args.duration > 3600:
            raise SessionError("--pace must be 0 or more and --duration from 0 to 3600 seconds")
        out = run_load(args.stimuli[0], args.load, pace=args.pace, duration=args.duration,
                       kill_at=args.kill_at, workers=args.workers, url=args.url, data=args.data,
                       server_pid=args.server_pid, log=lambda m: print(m, flush=True))
        if args.json:
            args.json.write_text(json.dumps(out, indent=2) + "\n")
        return 0
    from experiment.online.bench import run_bench

    run_bench(args.stimuli, args.window, max(1, args.clips), log=lambda m: print(m, flush=True))
    return 0
