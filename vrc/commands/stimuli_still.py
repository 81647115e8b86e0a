"""``vrc stimuli still``: render one frame of a log as a PNG."""
from __future__ import annotations

NAME = "still"
GROUP = "stimuli"
HELP = "render the frame showing one simulation cycle of a log to a PNG"
DESCRIPTION = """\
Animates a few cycles up to --cycle (so that running and kicks are under way) and renders the
frame that shows that cycle, offscreen, as in the clips.

examples:
  vrc stimuli still data/logs/g02_Passer_0-vs-HELIOS_base_49.rcg.gz --cycle 2170 --out frame.png
  vrc stimuli still LOG --cycle 2170 --camera player:l3 --condition none --out view.png"""


def _conditions() -> tuple[str, ...]:
    from formats.conditions import PAPER_CONDITIONS as CONDITIONS   # the one list of them
    return CONDITIONS


def add_arguments(parser) -> None:
    from stimuli.render import defaults as D

    parser.add_argument("log", metavar="LOG", help="a game log (.rcg, .rcg.gz)")
    parser.add_argument("--cycle", type=int, required=True, help="the simulation cycle shown")
    parser.add_argument("--camera", default=D.CAMERA,
                        help="corner (default), broadcast, free:X,Y,Z,TX,TY,TZ[,FOV], "
                             "player:ID or top")
    parser.add_argument("--condition", default="both", choices=list(_conditions()),
                        help="animation condition (default both)")
    parser.add_argument("--defender", choices=["l", "r"],
                        help="side of the defending team A (default: the side that did not "
                             "kick last)")
    parser.add_argument("--resolution", default="%dx%d" % D.RESOLUTION, metavar="WxH")
    parser.add_argument("--antialias", default=D.ANTIALIAS, choices=list(D.ANTIALIAS_MODES))
    parser.add_argument("--out", required=True, metavar="PNG", help="output image")


def run(args) -> int:
    from pathlib import Path

    from stimuli.files import save_png
    from stimuli.render.still import still
    from stimuli.stimset import parse_resolution

    res = parse_resolution(args.resolution)
    img = still(args.log, args.cycle, camera=args.camera, condition=args.condition,
                resolution=res, defender=args.defender, antialias=args.antialias)
    out = Path(args.out)
    save_png(img, out)
    print(f"{out}: {res[0]}x{res[1]}, cycle {args.cycle}, camera {args.camera}, "
          f"condition {args.condition}")
    return 0
