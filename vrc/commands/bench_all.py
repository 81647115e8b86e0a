"""``vrc bench all``: every benchmark with its defaults, one after another."""
import pkgutil

import vrc.commands as _commands

GROUP = "bench"
NAME = "all"
HELP = "run every benchmark (read, select, animation, render, ...) with default settings"


def add_arguments(p):
    pass


def run(args) -> int:
    import subprocess
    import sys

    names = sorted(i.name[len("bench_"):] for i in pkgutil.iter_modules(_commands.__path__)
                   if i.name.startswith("bench_") and i.name != "bench_all")
    worst = 0
    for name in names:
        print(f"\n== vrc bench {name} ==", flush=True)
        # each benchmark in its own process: no state (GL contexts, pyglet's display) carries over
        worst = max(worst, subprocess.call([sys.executable, "-m", "vrc", "bench", name]))
    return worst
