"""``vrc study init``: write the paper's study as a commented study file to start from."""
from __future__ import annotations

NAME = "init"
GROUP = "study"
HELP = "write the paper's study (four conditions, 20 fps corner view) as a commented TOML file"
DESCRIPTION = """\
Writes the paper's study as a study file with a comment on every key (docs/study.md explains
each): the sequences, the render defaults, one [[conditions]] table per condition and the
session's practice, breaks and grade scale. Edit it, then build a set from it with
`vrc stimuli build --study FILE LOG... --out DIR`; the session and the analysis take the design
from the set. An existing file is never overwritten (--force replaces it).

examples:
  vrc study init --out study.toml
  vrc study init --out study.toml --fps 7        # the paper's 7 frames/s presentation"""


def add_arguments(parser) -> None:
    parser.add_argument("--out", required=True, metavar="FILE", help="the study file to write")
    parser.add_argument("--fps", type=int, default=None, metavar="F",
                        help="clip frames per second in [render] (default 20)")
    parser.add_argument("--force", action="store_true", help="replace an existing file")


def run(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    from stimuli.errors import StimuliError
    from stimuli.stimset.study import check_study, loads_study, paper_study, study_toml

    study = paper_study()
    if args.fps is not None:
        study = check_study(replace(study, fps=args.fps, name="virtual-robocup-%dfps" % args.fps))
    text = study_toml(study)
    loads_study(text, str(args.out))      # what is written reads back (guards the writer)
    out = Path(args.out)
    if out.exists() and not args.force:
        raise StimuliError(f"{out}: exists; expected a new file name (or --force to replace it)")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
    except OSError as exc:
        raise StimuliError(f"{out}: cannot write ({exc.strerror or exc})") from None
    print(f"{out}: the paper's study ({len(study.conditions)} conditions: "
          f"{', '.join(study.names)}); build it with "
          f"`vrc stimuli build --study {out} LOG... --out DIR`")
    return 0
