"""``vrc bench animation``: how fast the animation engine is (targets of issue 4)."""
import json
import os
import time
from pathlib import Path

GROUP = "bench"
NAME = "animation"
HELP = "animation engine speed: a full 22-player game and a 20 s 10-player sequence"
DESCRIPTION = """Times stimuli.animation.animate (best of --repeat runs, one process pinned to one
core, condition both) on a full 6000-cycle game with 22 players (the shared 11-vs-11 log;
target <= 1.2 s, 500x real time) and on a 20 s window (200 cycles) of a 10-player game (a
bundled 5-vs-5 log; target <= 30 ms). The log reading is not timed."""

_ROOT = Path(__file__).resolve().parents[2]
FULL = _ROOT.parent / "shared" / "logs" / "rcssserver-11v11" / "g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz"
SHORT = _ROOT / "data" / "logs" / "g01_Chaser_6-vs-Zoner_32.rcg.gz"
TARGETS = {"full_game_s": 1.2, "sequence_20s_ms": 30.0}


def add_arguments(p):
    p.add_argument("--full", default=str(FULL), metavar="LOG", help="full game to animate (default: the 11-vs-11 log)")
    p.add_argument("--short", default=str(SHORT), metavar="LOG", help="log of the 20 s sequence (default: g01)")
    p.add_argument("--start", type=int, default=1000, metavar="CYCLE", help="start of the 20 s sequence (default 1000)")
    p.add_argument("--repeat", type=int, default=3, help="runs per case; the best is reported (default 3)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def _best(fn, repeat):
    best = float("inf")
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def run(args) -> int:
    from stimuli.animation import animate
    from stimuli.rcg import read_game

    if hasattr(os, "sched_setaffinity"):
        try:
            os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
        except OSError:
            pass
    full = read_game(args.full)
    short = read_game(args.short)
    first = int(full.time[full.cycle_frames()][0])
    n_full = full.last_cycle - first + 1
    res = {}
    m = animate(full, first, n_full)
    res["full_game_players"] = int(m.n_players)
    res["full_game_frames"] = int(m.n_frames)
    res["full_game_s"] = _best(lambda: animate(full, first, n_full), args.repeat)
    res["full_game_realtime_x"] = (m.n_frames * 0.05) / res["full_game_s"]
    m = animate(short, args.start, 200)
    res["sequence_players"] = int(m.n_players)
    res["sequence_20s_ms"] = _best(lambda: animate(short, args.start, 200), args.repeat * 5) * 1000
    ok = res["full_game_s"] <= TARGETS["full_game_s"] and res["sequence_20s_ms"] <= TARGETS["sequence_20s_ms"]
    res["targets"] = TARGETS
    res["meets_targets"] = bool(ok)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"full game: {res['full_game_frames']} frames x {res['full_game_players']} players "
              f"in {res['full_game_s']:.3f} s ({res['full_game_realtime_x']:.0f}x real time; "
              f"target <= {TARGETS['full_game_s']} s)")
        print(f"20 s sequence: {res['sequence_players']} players in {res['sequence_20s_ms']:.1f} ms "
              f"(target <= {TARGETS['sequence_20s_ms']} ms)")
    return 0 if ok else 1
