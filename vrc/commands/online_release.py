"""`vrc online release`: hand a participant's online session to another browser or device."""
from __future__ import annotations

from pathlib import Path

GROUP = "online"
NAME = "release"
HELP = "release a participant's online session so that another browser or device can go on"
DESCRIPTION = """\
A session of `vrc online serve` can only be written by the browser that started it (it keeps
the session's secret). A participant who moves to another browser or device is told there
that the session is open elsewhere; this command removes the session's owner, so that the next
page opened with the ID takes it over (the page that was told waits and goes on by itself).
The release is recorded in session.json ("releases": when, by whom, the trials stored).

example:
  vrc online release --data data/online 5f3c9a0b1d2e4f6a7b8c9d0e
"""


def add_arguments(p) -> None:
    p.add_argument("--data", required=True, type=Path, metavar="DIR",
                   help="the data directory of `vrc online serve`")
    p.add_argument("participant", metavar="ID", help="the participant ID")


def run(args) -> int:
    from experiment.online.records import release

    release(args.data, args.participant, log=lambda m: print(m, flush=True))
    return 0
