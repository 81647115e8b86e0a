"""``vrc demo``: the whole study on the bundled logs, from logs to report."""
from pathlib import Path

NAME = "demo"
HELP = "run the whole study on the bundled logs: stimuli, a simulated session, analysis, report"
DESCRIPTION = """Builds the stimulus set from data/logs (the paper's 48 clips, or the clips of
the study given with --study FILE; docs/study.md), runs one simulated participant
through the real PsychoPy session (under Xvfb when there is no display; accelerated playback),
adds simulated observers to eight in total, runs the analysis and prints where everything is
and the headline statistics. Finished work is reused when run again.

examples:
  vrc demo
  vrc demo --study studies/top_vs_corner.toml       # into demo-out/top_vs_corner/"""

ROOT = Path(__file__).resolve().parents[2]


def add_arguments(p):
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default demo-out/, with --study demo-out/<study file name>/)")
    p.add_argument("--study", type=Path, default=None, metavar="FILE",
                   help="study file (default: the paper's study; see studies/)")
    p.add_argument("--logs", type=Path, nargs="+", default=None, help="game logs (default data/logs/*.rcg.gz)")
    p.add_argument("--observers", type=int, default=8, help="observers in total (default 8, as in the paper)")
    p.add_argument("--speed", type=float, default=10.0, help="playback speed-up of the simulated session (default 10)")
    p.add_argument("--jobs", type=int, default=None, help="render processes (default: all cores)")
    p.add_argument("--resolution", default="1280x720", help="clip resolution WxH (default 1280x720)")


def run(args) -> int:
    from vrc.demo import run_demo

    logs = args.logs or sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))
    out = args.out or (ROOT / "demo-out" / args.study.stem if args.study else ROOT / "demo-out")
    return run_demo(out, logs=logs, observers=args.observers, speed=args.speed,
                    jobs=args.jobs, resolution=args.resolution, study=args.study)
