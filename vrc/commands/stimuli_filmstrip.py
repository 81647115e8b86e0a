"""``vrc stimuli filmstrip``: consecutive frames of one player tiled on one sheet."""
from __future__ import annotations

NAME = "filmstrip"
GROUP = "stimuli"
HELP = "tile N consecutive frames of one player (close follow camera) with foot contact"
DESCRIPTION = """\
Animates the log around --start and renders --frames consecutive frames (20 per second) of
one player with a close camera that follows him from the side, tiled row by row. Under each
tile: the frame number, the cycle it shows, and each foot's state: down (with how far a
planted foot slid since the previous frame; red above 3 cm), air or absent. For judging the
gait by eye: dash starts, sharp turns, kicks.

examples:
  vrc stimuli filmstrip data/logs/g02_Passer_0-vs-HELIOS_base_49.rcg.gz --start 2000 --player r4 --out strip.png
  vrc stimuli filmstrip LOG --start 1510.5 --player l3 --frames 32 --condition run --out turn.png
  vrc stimuli filmstrip LOG --start 2000 --player r4 --frames 8 --detail 0,0.25,0.5,0.75,1 --out levels.png

With --detail LEVELS (comma-separated, 0 ... 1) one sheet per graded-detail level, stacked."""


def add_arguments(parser) -> None:
    from formats.conditions import PAPER_CONDITIONS as CONDITIONS
    from stimuli.render import defaults as D

    parser.add_argument("log", metavar="LOG", help="a game log (.rcg, .rcg.gz)")
    parser.add_argument("--start", type=float, required=True, metavar="C",
                        help="the cycle of the first frame (.5: the frame between two cycles)")
    parser.add_argument("--player", required=True, metavar="ID", help="player id, e.g. l3 or r10")
    parser.add_argument("--frames", type=int, default=24, help="consecutive frames (default 24)")
    parser.add_argument("--condition", default="both", choices=list(CONDITIONS),
                        help="animation condition (default both)")
    parser.add_argument("--detail", default="1", metavar="LEVELS",
                        help="graded detail level(s), comma-separated (default 1: full)")
    parser.add_argument("--columns", type=int, default=8, help="tiles per row (default 8)")
    parser.add_argument("--antialias", default=D.ANTIALIAS, choices=list(D.ANTIALIAS_MODES))
    parser.add_argument("--out", required=True, metavar="PNG", help="output image")


def run(args) -> int:
    from pathlib import Path

    from stimuli.errors import StimuliError
    from stimuli.files import save_png
    from stimuli.render.filmstrip import filmstrip

    if args.columns < 1:
        raise StimuliError(f"--columns {args.columns}: expected at least 1")
    import numpy as np
    try:
        levels = [float(v) for v in args.detail.split(",") if v.strip()]
    except ValueError:
        raise StimuliError(f"--detail {args.detail!r}: expected comma-separated numbers in "
                           "[0, 1], e.g. 0,0.5,1") from None
    sheets = [filmstrip(args.log, args.start, args.player, frames=args.frames,
                        condition=args.condition, columns=args.columns,
                        antialias=args.antialias, detail=d) for d in levels]
    img = np.concatenate(sheets, axis=0) if len(sheets) > 1 else sheets[0]
    out = Path(args.out)
    save_png(img, out)
    print(f"{out}: {img.shape[1]}x{img.shape[0]}, {args.frames} frames of {args.player} from "
          f"cycle {args.start:g}, condition {args.condition}, detail {args.detail}")
    return 0
