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
bundled 5-vs-5 log; target <= 30 ms). The log reading is not timed.

--compare DIR times another checkout of the project (e.g. a `git worktree` of the previous
commit) in the same run: each round times both trees, one after the other, each in its own
process on the same core, so that a busy machine slows both alike; the best of the rounds is
reported for each, with the ratio."""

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
    p.add_argument("--compare", metavar="DIR", help="also time the checkout in DIR (its stimuli "
                   "package), alternating with this one, and print both with the ratio")
    p.add_argument("--rounds", type=int, default=3, help="with --compare: rounds of both trees (default 3)")


def _best(fn, repeat):
    best = float("inf")
    for _ in range(max(1, repeat)):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


_WORKER = """
import json, sys, time
sys.path.insert(0, sys.argv[1])
from stimuli.animation import animate
from stimuli.rcg import read_game
full, short = read_game(sys.argv[2]), read_game(sys.argv[3])
start, repeat = int(sys.argv[4]), int(sys.argv[5])
first = int(full.time[full.cycle_frames()][0])
n = full.last_cycle - first + 1
def best(fn, k):
    b = float("inf")
    for _ in range(k):
        t = time.perf_counter(); fn(); b = min(b, time.perf_counter() - t)
    return b
animate(full, first, n)
print(json.dumps({"full_game_s": best(lambda: animate(full, first, n), repeat),
                  "sequence_20s_ms": 1000 * best(lambda: animate(short, start, 200), 5 * repeat)}))
"""


def _compare(args) -> int:
    import subprocess
    import sys

    trees = {"this": str(_ROOT), "compare": str(Path(args.compare).resolve())}
    for name, d in trees.items():
        if not (Path(d) / "stimuli" / "animation").is_dir():
            from stimuli.errors import StimuliError
            raise StimuliError(f"--compare {args.compare}: no stimuli/animation package in {d}")
    best = {k: {"full_game_s": float("inf"), "sequence_20s_ms": float("inf")} for k in trees}
    core = sorted(os.sched_getaffinity(0))[0] if hasattr(os, "sched_getaffinity") else None
    for _ in range(max(1, args.rounds)):
        for name, d in trees.items():
            env = dict(os.environ, PYTHONPATH=d)
            cmd = [sys.executable, "-c", _WORKER, d, args.full, args.short, str(args.start),
                   str(max(1, args.repeat))]
            if core is not None:
                cmd = ["taskset", "-c", str(core)] + cmd
            out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
            if out.returncode != 0:
                print(out.stderr.strip().splitlines()[-1] if out.stderr.strip() else "worker failed")
                return 1
            r = json.loads(out.stdout.strip().splitlines()[-1])
            for k, v in r.items():
                best[name][k] = min(best[name][k], v)
    if args.json:
        print(json.dumps({"trees": trees, "best": best}, indent=2))
        return 0
    for name, d in trees.items():
        b = best[name]
        print(f"{name:8s} {d}: full game {b['full_game_s']:.3f} s, 20 s sequence "
              f"{b['sequence_20s_ms']:.1f} ms")
    for k in ("full_game_s", "sequence_20s_ms"):
        print(f"{k}: this / compare = {best['this'][k] / best['compare'][k]:.3f}")
    return 0


def run(args) -> int:
    from stimuli.animation import animate
    from stimuli.rcg import read_game

    if args.compare:
        return _compare(args)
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
