"""``vrc stimuli fidelity motion.npz [--log LOG]``: the measured fidelity of a motion."""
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

Example:
  vrc stimuli fidelity motion.npz --log data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz"""


def add_arguments(p):
    p.add_argument("motion", metavar="MOTION.npz", help="motion file of `vrc stimuli animate`")
    p.add_argument("--log", metavar="LOG", help="the game log the motion was made from (root vs log)")
    p.add_argument("--json", action="store_true", help="print the figures as JSON")


def run(args) -> int:
    import json

    from stimuli.animation.fidelity import check, format_figures, measure
    from stimuli.motion import Motion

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
