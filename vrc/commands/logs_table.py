"""``vrc logs table FILE...``: the standings of a set of games (the paper's Table 1)."""
import sys

GROUP = "logs"
NAME = "table"
HELP = "standings of a set of games: wins, draws, losses, goals, points, rank"
DESCRIPTION = """The standings of a competition from its game logs (3 points a win, 1 a draw;
ties broken by goal difference, then goals scored). This is the teams' objective skill used by
the stimuli and the analysis (rank 1 = best)."""


def add_arguments(p):
    p.add_argument("files", nargs="+", metavar="FILE", help="game logs of the competition")
    p.add_argument("--csv", action="store_true", help="print CSV instead of a table")
    p.add_argument("--out", metavar="FILE.csv", help="also write the table as CSV to this file")
    p.add_argument("--lenient", action="store_true", help="skip damaged lines in the logs")


def run(args) -> int:
    from stimuli.errors import StimuliError
    from stimuli.rcg import read_games
    from stimuli.standings import standings, unranked_reason

    games = read_games(args.files, lenient=args.lenient)
    table = standings(games)
    for dup, first in table.attrs.get("duplicates", []):
        print(f"note: {dup}: the same game as {first}; counted once", file=sys.stderr)
    unranked = [(g.path, why) for g in games if (why := unranked_reason(g))]
    if table.empty:        # a user error (exit 2), in one line: why, for one log
        if len(unranked) == 1 and len(games) == 1:
            raise StimuliError(f"{unranked[0][0]}: {unranked[0][1]}; nothing to rank")
        raise StimuliError("no game in these logs has two named teams; nothing to rank")
    for path, why in unranked:
        print(f"note: {path}: {why}; left out", file=sys.stderr)
    if args.out:
        table.to_csv(args.out, index=False)
    if args.csv:
        sys.stdout.write(table.to_csv(index=False))
        return 0
    shown = table.copy()
    shown["goals"] = shown["goals_for"].astype(str) + ":" + shown["goals_against"].astype(str)
    shown = shown[["rank", "team", "games", "wins", "draws", "losses", "goals", "goal_diff", "points"]]
    print(shown.to_string(index=False))
    return 0
