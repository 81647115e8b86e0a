"""`vrc online build`: the study as a static jsPsych site (and a JATOS study archive)."""
from __future__ import annotations

from pathlib import Path

from experiment import defaults

GROUP = "online"
NAME = "build"
HELP = "build the online (jsPsych) version of the study from a stimulus set"
DESCRIPTION = """\
Writes a static web site that runs the lab session's procedure in the browser (jsPsych 8, no
internet needed at run time): browser and screen check, full screen, the instructions, the
practice trials, the main trials in the lab's order for the participant ID (from the URL:
?participant=ID or Prolific's ?PROLIFIC_PID=...), breaks, "watch again?", the forced choice,
the two grades, the debrief questions. Serve it with `vrc online serve`, which also receives
the data; --jatos also writes SITE.jzip for JATOS. docs/online.md describes everything.

examples:
  vrc online build --stimuli demo-out/stimuli --out site
  vrc online build --stimuli demo-out/stimuli --out site-de --lang de --jatos
  # unattended test run in a browser: http://127.0.0.1:8000/?participant=T1&simulate=1&speed=10
"""


def add_arguments(p) -> None:
    p.add_argument("--stimuli", required=True, type=Path, metavar="DIR",
                   help="stimulus set folder (made by `vrc stimuli build`)")
    p.add_argument("--out", required=True, type=Path, metavar="SITE", help="folder for the site")
    p.add_argument("--study", type=Path, default=None, metavar="FILE",
                   help="study file (TOML) whose [session] settings to use (default: the study "
                        "recorded in the set's manifest, else the paper's)")
    p.add_argument("--lang", default=defaults.LANG, choices=defaults.LANGS,
                   help=f"language of the texts (default {defaults.LANG})")
    p.add_argument("--jatos", action="store_true", help="also write SITE.jzip, a JATOS study archive")
    p.add_argument("--seed", type=int, default=defaults.EXPERIMENT_SEED,
                   help=f"experiment seed, as `vrc session run --seed` (default {defaults.EXPERIMENT_SEED})")
    p.add_argument("--practice", type=int, default=None, metavar="N",
                   help=f"practice trials (default: the study's, else {defaults.PRACTICE_TRIALS})")
    p.add_argument("--break-every", type=int, default=None, metavar="N",
                   help=f"a break after every N main trials (default: the study's, else "
                        f"{defaults.BREAK_EVERY})")
    p.add_argument("--completion-url", default=None, metavar="URL",
                   help="where the page sends the participant at the end, e.g. Prolific's "
                        "completion link")


def run(args) -> int:
    from experiment.online.site import build_site

    build_site(args.stimuli, args.out, study=args.study, lang=args.lang, jatos=args.jatos,
               seed=args.seed, practice=args.practice, break_every=args.break_every,
               completion_url=args.completion_url)
    print(f"serve it: vrc online serve {args.out} --data data/online")
    return 0
