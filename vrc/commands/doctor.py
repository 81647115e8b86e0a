"""``vrc doctor``: is this machine ready? Says what is missing and how to fix it."""
from pathlib import Path

NAME = "doctor"
HELP = "check this machine (Python, PsychoPy, OpenGL/EGL, display/Xvfb, ffmpeg, write access)"
DESCRIPTION = """Checks everything the platform needs on this machine and prints one line per
check with OK or MISSING, and for each problem the command that fixes it. Exit status 1 when
something is missing."""


def add_arguments(p):
    p.add_argument("--data", type=Path, default=None, help="session data folder to check (default data/sessions)")


def run(args) -> int:
    from vrc.doctor import run_checks

    checks = run_checks(args.data)
    width = max(len(c.name) for c in checks)
    for c in checks:
        print(f"{'OK     ' if c.ok else 'MISSING'} {c.name:{width}s}  {c.detail}")
        if not c.ok and c.fix:
            print(f"        {'':{width}s}  fix: {c.fix}")
    bad = [c for c in checks if not c.ok]
    print(f"\n{len(checks) - len(bad)} of {len(checks)} checks passed" + ("" if not bad else "; see the fixes above"))
    return 1 if bad else 0
