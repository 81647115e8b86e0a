"""`vrc online import`: JATOS result data -> participant folders, as `vrc online serve` writes."""
from __future__ import annotations

from pathlib import Path

GROUP = "online"
NAME = "import"
HELP = "import the result data of a JATOS study (built with --jatos) into a data directory"
DESCRIPTION = """\
Reads the result data JATOS exported for the study (a .txt with one JSON line per post of the
page, or a results archive .zip) and writes DATA/<participant>/trials.csv, frames.csv,
session.json and debrief.json exactly as `vrc online serve` does, checking every participant's
trial order against the lab's. Importing the same export again stores no trial twice.

example:
  vrc online import jatos_results.txt --site site --data data/online
"""


def add_arguments(p) -> None:
    p.add_argument("results", type=Path, metavar="RESULTS", help="JATOS result data (.txt or .zip)")
    p.add_argument("--site", required=True, type=Path, metavar="SITE",
                   help="the site the JATOS archive was built with (`vrc online build --jatos`)")
    p.add_argument("--data", required=True, type=Path, metavar="DIR", help="data directory")


def run(args) -> int:
    from experiment.online.jatos import import_results

    import_results(args.results, args.site, args.data)
    return 0
