"""``vrc demo``: the whole study on the bundled logs, from logs to report."""
import sys
from pathlib import Path

NAME = "demo"
HELP = "run the whole study on the bundled logs: stimuli, a simulated session, analysis, report"
DESCRIPTION = """Builds the stimulus set from data/logs (the paper's 48 clips, or the clips of
the study given with --study FILE; docs/study.md), runs one simulated participant
through the real PsychoPy session (under Xvfb when there is no display; accelerated playback),
adds simulated observers to eight in total, runs the analysis and prints where everything is
and the headline statistics. Finished work is reused when run again.

A 2ifc or yes/no study (a [task] and a [procedure]) gets a small, fast set by default
(320x180, 3 s sequences, at every level of the procedure), then three simulated observers of
known thresholds (0.2, 0.35 and 0.5 of the largest distance from the reference; or --observer
SPEC ...), each through the real session with the study's procedure, and the psychometric fits:
the recovered thresholds are printed beside the true ones.

examples:
  vrc demo
  vrc demo --study studies/top_vs_corner.toml       # into demo-out/top_vs_corner/
  vrc demo --study studies/detail_threshold_2ifc.toml
  vrc demo --study studies/detail_yesno.toml --observer "weibull:threshold=0.3,slope=3,lapse=0.02,guess=0.05\""""

ROOT = Path(__file__).resolve().parents[2]


def add_arguments(p):
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (default demo-out/, with --study demo-out/<study file name>/)")
    p.add_argument("--study", type=Path, default=None, metavar="FILE",
                   help="study file (default: the paper's study; see studies/)")
    p.add_argument("--logs", type=Path, nargs="+", default=None, help="game logs (default data/logs/*.rcg.gz)")
    p.add_argument("--observers", type=int, default=None,
                   help="observers in total (default 8, as in the paper; a 2ifc/yesno study: 3)")
    p.add_argument("--observer", nargs="+", default=None, metavar="SPEC",
                   help='a 2ifc/yesno study: the observers, "weibull:threshold=T,slope=B,'
                        'lapse=L[,guess=G]" each (default: --observers of spread thresholds)')
    p.add_argument("--speed", type=float, default=10.0, help="playback speed-up of the simulated session (default 10)")
    p.add_argument("--jobs", type=int, default=None, help="render processes (default: all cores)")
    p.add_argument("--resolution", default=None,
                   help="clip resolution WxH (default 1280x720; a 2ifc/yesno study: 320x180)")
    p.add_argument("--cycles", type=int, default=None,
                   help="sequence length in cycles of 0.1 s (default: the study's; a "
                        "2ifc/yesno study: 30)")
    p.add_argument("--practice", type=int, default=None,
                   help="a 2ifc/yesno study: practice trials per session (default 2)")


def run(args) -> int:
    from vrc.demo import run_demo

    logs = args.logs or sorted((ROOT / "data" / "logs").glob("*.rcg.gz"))
    out = args.out or (ROOT / "demo-out" / args.study.stem if args.study else ROOT / "demo-out")
    if args.observers is not None and args.observers < 1:
        print(f"vrc: error: --observers {args.observers}: expected at least 1", file=sys.stderr)
        return 2
    return run_demo(out, logs=logs, observers=args.observers, speed=args.speed,
                    jobs=args.jobs, resolution=args.resolution, study=args.study,
                    cycles=args.cycles, observer=args.observer, practice=args.practice)
