"""``vrc bench select [LOG...]``: how long scoring every window of a game takes."""
import glob
import statistics
import sys
import time
from pathlib import Path

GROUP = "bench"
NAME = "select"
HELP = "time the attack detector: scoring all windows of each game, and the whole selection"
DESCRIPTION = """Reads the games (timed apart), then times stimuli.attacks.score_windows on each
game (every window start, both attacking sides) and select_sequences on all of them, --repeat
times each, and prints the best and median wall times. The goal is <= 1 s per full game once the
game is read. Default logs: data/logs/*.rcg.gz."""

GOAL_S = 1.0


def add_arguments(p):
    p.add_argument("logs", nargs="*", metavar="LOG", help="game logs (default: data/logs/*.rcg.gz)")
    p.add_argument("--cycles", type=int, default=200, metavar="N", help="window length (200)")
    p.add_argument("--repeat", type=int, default=5, metavar="K", help="timed runs each (5)")


def run(args) -> int:
    from stimuli.attacks import score_windows, select_sequences
    from stimuli.errors import StimuliError
    from stimuli.rcg import read_game

    logs = args.logs or sorted(glob.glob(str(Path(__file__).resolve().parents[2]
                                             / "data" / "logs" / "*.rcg.gz")))
    if not logs:
        raise StimuliError("no logs given and none in data/logs/; expected LOG files")
    if args.repeat < 1:
        raise StimuliError(f"--repeat: expected a count >= 1, got {args.repeat}")
    t0 = time.perf_counter()
    games = [read_game(p) for p in logs]
    read_s = time.perf_counter() - t0
    print(f"read {len(games)} games in {read_s:.2f} s (cache on)")
    print(f"{'log':44s} {'cycles':>6s} {'windows':>7s} {'best_s':>7s} {'median_s':>8s}")
    worst = 0.0
    for g in games:
        times = []
        for _ in range(args.repeat):
            t = time.perf_counter()
            w = score_windows(g, args.cycles)
            times.append(time.perf_counter() - t)
        worst = max(worst, statistics.median(times))
        print(f"{Path(g.path).name:44s} {g.cycle_frames().size:6d} {len(w) // 2:7d} "
              f"{min(times):7.3f} {statistics.median(times):8.3f}")
    times = []
    for _ in range(args.repeat):
        t = time.perf_counter()
        sel = select_sequences(games, args.cycles)
        times.append(time.perf_counter() - t)
    print(f"select_sequences on {len(games)} games ({len(sel.table)} sequences): best "
          f"{min(times):.3f} s, median {statistics.median(times):.3f} s")
    ok = worst <= GOAL_S
    print(f"slowest game (median): {worst:.3f} s per game -> "
          f"{'OK' if ok else 'TOO SLOW'} (goal <= {GOAL_S:g} s)")
    sys.stdout.flush()
    return 0 if ok else 1
