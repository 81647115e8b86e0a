"""``vrc stimuli fidelity motion.npz [--log LOG]``: the measured fidelity of a motion;
``vrc stimuli fidelity --log LOG --start C --detail 0,0.25,...``: per graded-detail level."""
GROUP = "stimuli"
NAME = "fidelity"
HELP = "measure a motion .npz: root vs log, toe-ball contact, foot sliding, steps/s, ..."
DESCRIPTION = """Prints the fidelity figures of a motion written by `vrc stimuli animate` with their
limits: root vs log at simulation-cycle frames outside kicks (needs --log: 0 cm), kicking toe to
ball surface at every contact (<= 3 cm), stance-foot sliding per frame in the running
conditions: median (<= 2 cm), 95th percentile (<= 3 cm) and 99th (<= 8 cm), also in the worst
20 s window of a longer motion, steps per second (<= 5), the largest joint move relative to the pelvis between two
frames (<= 0.6 m), feet below the ground (<= 1 cm), and the condition invariants (none: pose
constant relative to root and heading; run: no kick contacts; kick: pose constant outside
kicks). Absent players (disconnected: not drawn) count in no figure while absent. Exit status 1
when a limit fails. Definitions: stimuli/animation/fidelity.py.

With --detail LEVELS (and --log, --start) it animates the window at each graded-detail level
itself (condition --condition, default both) and prints one row of the main figures per level
(level 0 is the neutral pose of 'none' and is checked as 'none').

Examples:
  vrc stimuli fidelity motion.npz --log data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz
  vrc stimuli fidelity --log data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz --start 1000 \\
      --detail 0,0.25,0.5,0.75,1"""


def add_arguments(p):
    p.add_argument("motion", metavar="MOTION.npz", nargs="?",
                   help="motion file of `vrc stimuli animate` (not with --detail)")
    p.add_argument("--log", metavar="LOG", help="the game log the motion was made from (root vs log)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")
    p.add_argument("--detail", metavar="LEVELS",
                   help="comma-separated graded-detail levels in [0, 1]: animate --log at each")
    p.add_argument("--start", type=int, metavar="CYCLE", help="with --detail: first cycle")
    p.add_argument("--cycles", type=int, default=200, metavar="N",
                   help="with --detail: cycles to animate (default 200)")
    p.add_argument("--condition", default="both", help="with --detail: condition (default both)")


def _levels(text: str) -> list[float]:
    from stimuli.errors import StimuliError
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise StimuliError(f"--detail {text!r}: expected comma-separated numbers in [0, 1], "
                           "e.g. 0,0.25,0.5,0.75,1") from None


ROW_KEYS = ("slide_cm_median", "slide_cm_p95", "slide_cm_p99", "toe_ball_cm_max",
            "steps_per_s_max", "joint_jump_m_max", "below_ground_cm_max")


def _per_level(args) -> int:
    import json

    from stimuli.animation import animate
    from stimuli.animation.fidelity import check, measure
    from stimuli.errors import StimuliError
    from stimuli.rcg import read_game

    if args.motion or not args.log or args.start is None:
        raise StimuliError("--detail: expected --log LOG and --start CYCLE and no MOTION.npz "
                           "(the levels are animated from the log)")
    levels = _levels(args.detail)
    game = read_game(args.log)
    rows = []
    for d in levels:
        fig = measure(animate(game, args.start, args.cycles, args.condition, detail=d), game)
        rows.append({"detail": d, "figures": fig, "failed": check(fig)})
    if args.json:
        print(json.dumps(rows, indent=2))
    else:
        print(f"{'detail':>6s} " + " ".join(f"{k:>20s}" for k in ROW_KEYS))
        for r in rows:
            print(f"{r['detail']:6.3g} " + " ".join(f"{r['figures'].get(k, 0.0):20.3f}"
                                                    for k in ROW_KEYS))
        for r in rows:
            for b in r["failed"]:
                print(f"FAIL detail {r['detail']:g}: {b}")
        if not any(r["failed"] for r in rows):
            print("all limits hold at every level")
    return 1 if any(r["failed"] for r in rows) else 0


def run(args) -> int:
    import json

    from stimuli.animation.fidelity import check, format_figures, measure
    from stimuli.errors import StimuliError
    from stimuli.motion import Motion

    if args.detail is not None:
        return _per_level(args)
    if not args.motion:
        raise StimuliError("expected MOTION.npz (or --detail LEVELS with --log and --start)")
    motion = Motion.load(args.motion)
    game = None
    if args.log:
        from stimuli.rcg import read_game
        game = read_game(args.log)
    fig = measure(motion, game)
    bad = check(fig)
    if args.json:
        print(json.dumps({"figures": fig, "failed": bad}, indent=2))
    else:
        print(format_figures(fig))
        print(f"stance-foot sliding (cm/frame): median {fig['slide_cm_median']:.2f}, "
              f"p95 {fig['slide_cm_p95']:.2f}, p99 {fig['slide_cm_p99']:.2f} "
              f"(limits 2, 3, 8; {fig['slide_frames_checked']} foot-frames on the ground)")
        if game is None:
            print("root_error_cm_max: not measured (give --log)")
        for b in bad:
            print(f"FAIL {b}")
        if not bad:
            print("all limits hold")
    return 1 if bad else 0
