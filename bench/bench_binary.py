"""Benchmark of the binary rcg reader (versions 2 and 3) on the two real binary logs.

Run: ``.venv/bin/python bench/bench_binary.py [LOG.rcg.gz ...]`` (default: the files in
``../shared/logs/rcssserver-binary/``). For each file it prints the show records, the time to
decompress, the time of :func:`stimuli.rcg.binary.parse_binary` alone and of the whole
``read_game`` (decompress + parse + events, no cache), best of ``--repeat`` runs on one core,
and the peak memory that Python allocated while parsing (tracemalloc).
"""
from __future__ import annotations

import argparse
import gzip
import os
import sys
import time
import tracemalloc
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from stimuli.rcg import read_game  # noqa: E402
from stimuli.rcg.binary import parse_binary  # noqa: E402

SHARED = Path(os.environ.get("VRC_SHARED", ROOT.parent / "shared"))


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("logs", nargs="*", type=Path)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    logs = args.logs or sorted((SHARED / "logs" / "rcssserver-binary").glob("*.rcg.gz"))
    if not logs:
        print("no binary logs found (set VRC_SHARED or name the files)", file=sys.stderr)
        return 2
    print(f"{'file':40s} {'ver':5s} {'frames':>6s} {'gunzip s':>9s} {'parse s':>8s} "
          f"{'read_game s':>11s} {'peak MB':>8s}")
    for path in logs:
        raw_gz = path.read_bytes()
        gz = raw_gz[:2] == b"\x1f\x8b"
        data = gzip.decompress(raw_gz) if gz else raw_gz
        t_gz = best(lambda: gzip.decompress(raw_gz), args.repeat) if gz else 0.0
        t_parse = best(lambda: parse_binary(data, str(path)), args.repeat)
        t_read = best(lambda: read_game(path, cache=False), args.repeat)
        tracemalloc.start()
        raw = parse_binary(data, str(path))
        peak = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()
        print(f"{path.name:40s} {raw['version']:5s} {len(raw['frames']['time']):6d} {t_gz:9.3f} "
              f"{t_parse:8.3f} {t_read:11.3f} {peak:8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
