"""``vrc logs info FILE...``: what is in a game log."""
import json

GROUP = "logs"
NAME = "info"
HELP = "version, teams, score, cycles, players, goals and kicks of game logs"
DESCRIPTION = """Summarise rcssserver game logs (.rcg or .rcg.gz; text ULG4/5/6, JSON, binary v2/v3).

Prints per file: log version, teams, final score, cycles and show frames, active players per
side, goals with their cycles, successful kicks per team and a play-mode summary.
With --json: one JSON object per file and line (keys version, teams, score, last_cycle, frames,
goals [{cycle, side, scorer}], kicks {l, r}, ...)."""


def add_arguments(p):
    p.add_argument("files", nargs="+", metavar="FILE", help="game logs (.rcg, .rcg.gz)")
    p.add_argument("--json", action="store_true", help="one JSON object per file")
    p.add_argument("--lenient", action="store_true",
                   help="skip damaged lines in the middle of a log (and say how many) instead of stopping")


def run(args) -> int:
    from stimuli.rcg import read_game
    from stimuli.summary import format_summary, game_summary

    for i, f in enumerate(args.files):
        s = game_summary(read_game(f, lenient=args.lenient))
        if args.json:
            print(json.dumps(s))
        else:
            print(("\n" if i else "") + format_summary(s))
    return 0
