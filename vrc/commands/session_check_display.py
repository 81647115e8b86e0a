"""`vrc session check-display`: is this computer ready to show the clips frame-exactly?"""
from __future__ import annotations

from pathlib import Path

from experiment import defaults

GROUP = "session"
NAME = "check-display"
HELP = "play clips exactly as the session does and say whether every frame is on schedule"
DESCRIPTION = """\
Run this on the lab computer before the first participant. It opens the session's window,
measures the refresh rate, plays N clips of the stimulus set with the session's frame-locked
player and prints the refresh rate, the flips per frame, the late flips, the longest flip
interval, the decode time per frame and a verdict: READY for data collection, or NOT READY and
why. No participant data is written. Exit status 0 ready, 1 not ready.

examples:
  vrc session check-display --stimuli out/stimuli --fullscreen
  vrc session check-display --stimuli out/stimuli --clips 8
"""


def add_arguments(p) -> None:
    from vrc.commands import size_arg
    p.add_argument("--stimuli", required=True, type=Path, metavar="DIR",
                   help="stimulus set folder (made by `vrc stimuli build`)")
    p.add_argument("--clips", type=int, default=4, metavar="N", help="clips to play (default 4)")
    p.add_argument("--fullscreen", action="store_true",
                   help="full screen, as in a session (default: a window)")
    p.add_argument("--window-size", type=size_arg, default=defaults.WINDOW_SIZE, metavar="WxH",
                   help="window size when windowed (default %dx%d)" % defaults.WINDOW_SIZE)
    p.add_argument("--screen", type=int, default=defaults.SCREEN, help="screen number (default 0)")
    p.add_argument("--refresh-hz", type=float, default=defaults.REFRESH_HZ, metavar="HZ",
                   help=f"nominal rate where no vsync paces the flips (default "
                        f"{defaults.REFRESH_HZ:g})")
    p.add_argument("--late-policy", default=defaults.LATE_POLICY, choices=defaults.LATE_POLICIES,
                   help=f"as in `vrc session run` (default {defaults.LATE_POLICY})")


def run(args) -> int:
    from experiment.displaycheck import check_display, format_report
    dc = check_display(args.stimuli, clips=args.clips, fullscreen=args.fullscreen,
                       window_size=args.window_size, screen=args.screen,
                       refresh_hz=args.refresh_hz, late_policy=args.late_policy)
    for line in format_report(dc):
        print(line)
    return 0 if dc.ready else 1
