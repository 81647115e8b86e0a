"""``vrc stimuli select LOG... --out selection.csv``: one attack sequence per ordered team pair."""
import json
import sys

GROUP = "stimuli"
NAME = "select"
HELP = "select the attack sequences: one window per ordered (attacker, defender) pair"
DESCRIPTION = """Scores every window of --cycles simulation cycles (200 = 20 s) of continuous
play in the given games, for both attacking sides, and picks for every ordered pair of teams
(attacker, defender) the best window from the games where the two met: windows that end with
a goal by the attacker first, never two overlapping windows. Writes one row per sequence
(columns: docs/selection.md) and prints the table and the teams' standings. A pair without a
usable window (e.g. the teams never met) is reported as a warning and the exit status is 1
(0 when every ordered pair of teams got a sequence).

Example:
  vrc stimuli select data/logs/*.rcg.gz --out selection.csv --plot plots/"""


def add_arguments(p):
    p.add_argument("logs", nargs="+", metavar="LOG", help="game logs of the competition")
    p.add_argument("--out", metavar="FILE.csv", default="selection.csv",
                   help="where to write the selection (default: selection.csv)")
    p.add_argument("--cycles", type=int, default=None, metavar="N",
                   help="window length in simulation cycles (default 200 = 20 s)")
    p.add_argument("--json", action="store_true",
                   help="print the selection, the standings and the warnings as JSON")
    p.add_argument("--plot", metavar="DIR",
                   help="also draw a top-down 2D plot of every sequence, DIR/<sequence_id>.png")
    p.add_argument("--lenient", action="store_true", help="skip damaged lines in the logs")


def run(args) -> int:
    from stimuli.attacks import defaults, select_sequences
    from stimuli.rcg import read_games

    cycles = defaults.CYCLES if args.cycles is None else args.cycles
    games = read_games(args.logs, lenient=args.lenient)
    sel = select_sequences(games, cycles=cycles)
    path = sel.write_csv(args.out)
    plots = []
    if args.plot:
        from stimuli.plot2d import plot_selection
        plots = plot_selection(sel, games, args.plot)
    for w in sel.warnings:
        print(f"vrc: warning: {w}", file=sys.stderr)
    if args.json:
        d = sel.to_dict()
        d["out"] = str(path)
        d["plots"] = [str(p) for p in plots]
        print(json.dumps(d, indent=2))
    else:
        t = sel.table
        if len(t):
            shown = t[["sequence_id", "attacker", "defender", "attacker_rank", "defender_rank",
                       "log", "start_cycle", "end_cycle", "ends_in_goal", "goal_cycle",
                       "ball_progress_m", "score"]].copy()
            shown["ball_progress_m"] = shown["ball_progress_m"].map(lambda v: f"{v:.1f}")
            shown["score"] = shown["score"].map(lambda v: f"{v:.1f}")
            shown = shown.rename(columns={"attacker_rank": "a_rank", "defender_rank": "d_rank",
                                          "ball_progress_m": "progress_m"})
            print(shown.to_string(index=False))
        else:
            print("(no sequence)")
        goals = int(t["ends_in_goal"].sum()) if len(t) else 0
        print(f"\n{len(t)} sequences of {sel.cycles} cycles, {goals} ending in a goal; "
              f"written to {path}" + (f"; plots in {args.plot}" if plots else ""))
        print("\nstandings:")
        print(sel.standings[["rank", "team", "games", "wins", "draws", "losses", "goals_for",
                             "goals_against", "points"]].to_string(index=False))
    teams = len(sel.standings)
    expected = teams * (teams - 1)
    return 0 if len(sel.table) == expected else 1
