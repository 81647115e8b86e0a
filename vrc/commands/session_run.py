"""`vrc session run`: one participant's PsychoPy session (or a simulated one)."""
from __future__ import annotations

from pathlib import Path

from experiment import defaults
from vrc.commands import size_arg

GROUP = "session"
NAME = "run"
HELP = "run the experiment with one participant (or a simulated participant)"
DESCRIPTION = """\
Run the paper's procedure with one participant: instructions, about 10 practice trials, the
main trials (every clip of the stimulus set once: sequences x the study's conditions, in a
random order reproducible from --seed and the participant ID), then the debrief questions. The
design comes from the stimulus set's study (docs/study.md): its conditions, practice trials,
breaks and grade scale; --practice and --break-every replace the study's values. Every trial is saved to
DATA/<participant>/trials.csv the moment it ends. Esc asks for confirmation, then saves and quits;
continue later with --resume. docs/session.md describes every file.

examples:
  vrc session run --stimuli out/stimuli --participant P01
  vrc session run --stimuli out/stimuli --participant P01 --resume
  vrc session run --stimuli out/stimuli --participant SIM1 --simulate --windowed --speed 8
  vrc session run --stimuli out/detail --participant SIM2 --simulate --windowed --speed 8 \
      --observer "weibull:threshold=0.35,slope=3,lapse=0.02"

A set built from a 2ifc or yesno study (docs/study.md, [task] and [procedure]) runs that task:
the procedure chooses each main trial's level; docs/session.md says how a set holds the levels.
"""


def add_arguments(p) -> None:
    p.add_argument("--stimuli", required=True, type=Path, metavar="DIR",
                   help="stimulus set folder (made by `vrc stimuli build`)")
    p.add_argument("--participant", required=True, metavar="ID",
                   help="participant ID, letters and digits (e.g. P01)")
    p.add_argument("--data", type=Path, default=Path(defaults.DATA_DIR), metavar="DIR",
                   help=f"data directory (default {defaults.DATA_DIR})")
    p.add_argument("--seed", type=int, default=defaults.EXPERIMENT_SEED,
                   help=f"experiment seed; the trial order comes from it and the participant ID "
                        f"(default {defaults.EXPERIMENT_SEED})")
    p.add_argument("--practice", type=int, default=None, metavar="N",
                   help=f"practice trials (default: the set's study; the paper's: "
                        f"{defaults.PRACTICE_TRIALS})")
    p.add_argument("--break-every", type=int, default=None, metavar="N",
                   help=f"a break after every N main trials, 0 = none (default: the set's study; "
                        f"the paper's: {defaults.BREAK_EVERY})")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--fullscreen", dest="fullscreen", action="store_true", default=defaults.FULLSCREEN,
                   help="full screen (default)")
    g.add_argument("--windowed", dest="fullscreen", action="store_false", help="a window instead")
    p.add_argument("--window-size", type=size_arg, default=defaults.WINDOW_SIZE, metavar="WxH",
                   help="window size when windowed (default %dx%d)" % defaults.WINDOW_SIZE)
    p.add_argument("--screen", type=int, default=defaults.SCREEN, help="screen number (default 0)")
    p.add_argument("--lang", default=defaults.LANG, choices=defaults.LANGS,
                   help=f"language of the texts (default {defaults.LANG})")
    p.add_argument("--texts", type=Path, default=None, metavar="DIR",
                   help="folder with your own texts (DIR/<lang>/ui.json, instructions.txt; "
                        "copy experiment/texts/ to start)")
    p.add_argument("--session", default=defaults.SESSION_LABEL, help="session label (default 1)")
    p.add_argument("--resume", action="store_true",
                   help="continue this participant's unfinished session (same order)")
    p.add_argument("--simulate", action="store_true",
                   help="a simulated participant answers through the window (tests, demos)")
    p.add_argument("--simulate-seed", type=int, default=defaults.SIM_SEED, metavar="S",
                   help="seed of the simulated participant's answers")
    p.add_argument("--simulate-abort-at", type=int, default=None, metavar="TRIAL",
                   help="the simulated participant presses Esc (and confirms) in this trial")
    p.add_argument("--simulate-cancel-at", type=int, default=None, metavar="TRIAL",
                   help="the simulated participant presses Esc in this trial's choice screen, "
                        "then answers No (goes on)")
    p.add_argument("--observer", default=None, metavar="SPEC",
                   help='2ifc and yesno studies, with --simulate: the simulated observer\'s '
                        'psychometric function of the distance from the reference, '
                        '"weibull:threshold=T,slope=B,lapse=L[,guess=G]" (default: threshold '
                        'halfway along the levels, slope 3, lapse 0.02)')
    p.add_argument("--speed", type=float, default=1.0, metavar="F",
                   help="play clips and waits F times faster (simulated sessions only)")
    p.add_argument("--refresh-hz", type=float, default=defaults.REFRESH_HZ, metavar="HZ",
                   help=f"nominal refresh rate where no vsync paces the flips (Xvfb, remote "
                        f"desktops); with vsync the measured rate is used (default "
                        f"{defaults.REFRESH_HZ:g})")
    p.add_argument("--late-policy", default=defaults.LATE_POLICY, choices=defaults.LATE_POLICIES,
                   help="a frame not decoded in time: 'hold' keeps every frame's full number of "
                        "flips (the clip ends later), 'catch-up' shortens the next frames; no "
                        f"frame is ever skipped (default {defaults.LATE_POLICY})")


def run(args) -> int:
    import sys
    from experiment.session import SessionConfig, StartupInterrupted, run_session
    cfg = SessionConfig(stimuli=args.stimuli, participant=args.participant, data_dir=args.data,
                        seed=args.seed, practice=args.practice, break_every=args.break_every,
                        fullscreen=args.fullscreen, window_size=args.window_size,
                        screen=args.screen, lang=args.lang, texts_dir=args.texts,
                        session=args.session, resume=args.resume, simulate=args.simulate,
                        simulate_seed=args.simulate_seed,
                        simulate_abort_at=args.simulate_abort_at,
                        simulate_cancel_at=args.simulate_cancel_at, speed=args.speed,
                        refresh_hz=args.refresh_hz, late_policy=args.late_policy,
                        observer=args.observer)
    try:
        result = run_session(cfg)
    except StartupInterrupted as exc:     # SIGTERM/Ctrl+C before the first trial: one line
        print(f"vrc: {exc}", file=sys.stderr)
        return 3
    return 0 if result.status == "complete" else 3
