"""``vrc bench read``: how fast the log reader is, and how much memory it needs."""
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

GROUP = "bench"
NAME = "read"
HELP = "log reader speed (parse, cached re-read) and peak memory"
DESCRIPTION = """Times reading full 6000-cycle games (best of --repeat runs, one process, one
core), re-reading from the reader's cache, and the peak resident memory of a fresh process that
reads the full 11-vs-11 game. Targets: parse <= 1.5 s, cached <= 0.1 s, peak <= 300 MB."""

_ROOT = Path(__file__).resolve().parents[2]
_DEFAULT = [_ROOT / "data" / "logs" / "g01_Chaser_6-vs-Zoner_32.rcg.gz",
            _ROOT.parent / "shared" / "logs" / "rcssserver-11v11" / "g03_HELIOS_A_3-vs-HELIOS_B_6.rcg.gz",
            _ROOT.parent / "shared" / "logs" / "rcssserver-5v5" / "g09_Chaser_0-vs-HELIOS_base_48.rcg.gz",
            _ROOT.parent / "shared" / "logs" / "rcssserver-binary" / "g01_Chaser_8-vs-Zoner_28.rcg.gz",
            _ROOT.parent / "shared" / "logs" / "rcssserver-binary" / "g02_Zoner_1-vs-Passer_36.rcg.gz"]

# VmHWM, not getrusage: Linux carries ru_maxrss over fork+exec from the parent process
_PEAK = """
import sys
from stimuli.rcg import read_game
g = read_game(sys.argv[1], cache=False)
hwm = [l for l in open('/proc/self/status') if l.startswith('VmHWM')][0].split()[1]
print(int(hwm) / 1024, g.n_frames)
"""


def add_arguments(p):
    p.add_argument("files", nargs="*", metavar="FILE", help="logs to time (default: a 5v5 ULG6, the 11v11, the JSON and the two binary games)")
    p.add_argument("--repeat", type=int, default=3, help="runs per file; the best is reported (default 3)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args) -> int:
    from stimuli.rcg import read_game

    files = [Path(f) for f in args.files] or [f for f in _DEFAULT if f.exists()]
    figures = []
    with tempfile.TemporaryDirectory() as cache:
        os.environ["VRC_CACHE_DIR"] = cache
        for f in files:
            parse = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                g = read_game(f, cache=False)
                parse.append(time.perf_counter() - t)
            read_game(f)  # fill the cache
            cached = []
            for _ in range(args.repeat):
                t = time.perf_counter()
                read_game(f)
                cached.append(time.perf_counter() - t)
            out = subprocess.run([sys.executable, "-c", _PEAK, str(f)], capture_output=True, text=True,
                                 env={**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"})
            peak = float(out.stdout.split()[0]) if out.returncode == 0 else float("nan")
            figures.append({"file": f.name, "version": g.version, "frames": g.n_frames,
                            "slots_active": int(g.active.sum()), "parse_s": min(parse),
                            "cached_s": min(cached), "peak_rss_mb": peak})
    if args.json:
        print(json.dumps(figures, indent=1))
        return 0
    print(f"{'file':42s} {'ver':5s} {'frames':>6s} {'players':>7s} {'parse s':>8s} {'cached s':>8s} {'peak MB':>8s}")
    for r in figures:
        print(f"{r['file'][:42]:42s} {r['version']:5s} {r['frames']:6d} {r['slots_active']:7d} "
              f"{r['parse_s']:8.3f} {r['cached_s']:8.4f} {r['peak_rss_mb']:8.1f}")
    print("targets: parse <= 1.5 s (6000-cycle game), cached <= 0.1 s, peak <= 300 MB (11 vs 11)")
    return 0
