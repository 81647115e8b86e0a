"""``vrc bench view``: the live viewer's render rate, animation rate and display delay."""
from __future__ import annotations

import json
from pathlib import Path

NAME = "view"
GROUP = "bench"
HELP = "time the live viewer: render fps, animation rate at 10 Hz input, show-to-display delay"
DESCRIPTION = """\
Measures the live 3D viewer on this machine (under Xvfb when there is no DISPLAY):
(1) render frames per second of the window at 1280x720, with 4x MSAA and without
antialiasing; (2) the animation rate under a live 10 Hz stream of 22 players (the 11-vs-11
log served over UDP on 127.0.0.1 by the replay server); (3) the delay from a show message's
arrival to its first display (goal: under 0.5 s, as in the paper)."""

DEFAULT_LOG = "rcssserver-11v11/g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"


def add_arguments(p):
    p.add_argument("--log", help="log to stream (default: the shared 11-vs-11 log)")
    p.add_argument("--seconds", type=float, default=8.0, help="seconds per measurement")
    p.add_argument("--size", default="1280x720", help="window size (default 1280x720)")
    p.add_argument("--json", action="store_true", help="also print all figures as JSON")


def run(args) -> int:
    from stimuli.errors import StimuliError
    from stimuli.live.bench import run_all
    from vrc.commands.view import _size

    log = args.log
    if log is None:
        import os
        root = Path(__file__).resolve().parents[2]
        shared = Path(os.environ.get("VRC_SHARED", root.parent / "shared"))
        log = shared / "logs" / DEFAULT_LOG
        if not log.exists():
            raise StimuliError(f"{log}: the default 11-vs-11 log is missing; give --log")
    res = run_all(log, args.seconds, _size(args.size))
    if args.json:
        print(json.dumps(res))
    return 0
