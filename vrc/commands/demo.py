"""``vrc demo``: the whole study on the bundled logs, from logs to report."""
from pathlib import Path

NAME = "demo"
HELP = "run the whole study on the bundled logs: stimuli, a simulated session, analysis, report"
DESCRIPTION = """Builds the 48-clip stimulus set from data/logs, runs one simulated participant
through the real PsychoPy session (under Xvfb when there is no display; accelerated playback),
adds simulated observers to eight in total, runs the analysis and prints where everything is
and the headline statistics. Finished work is reused when run again."""

ROOT = Path(__file__).resolve().parents[2]


def add_arguments(p):
    p.add_argument("--out", type=Path, default=ROOT / "demo-out", help="output folder (default demo-out/)")
    p.add_argument("--logs", type=Path, nargs="+", default=None, help="game logs (default data/logs/*.rcg.gz)")
    p.add_argument("--observers", type=int, default=8, help="observers in total (default 8, as in the paper)")
    p.add_argument("--speed", type=float, default=10.0, help="playback speed-up of the simulated session (default 10)")
    p.add_argument("--jobs", type=int, default=None, help="render processes (default: all cores)")
    p.add_argument("--resolution", default="1280x720", help="clip resolution WxH (default 1280x720)")


def run(args) -> int:
    from vrc.demo import run_demo

    logs = args.logs or sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))
    return run_demo(args.out, logs=logs, observers=args.observers, speed=args.speed,
                    jobs=args.jobs, resolution=args.resolution)
