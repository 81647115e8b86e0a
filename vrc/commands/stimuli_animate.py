"""``vrc stimuli animate LOG --start CYCLE --out motion.npz``: 3D player motion of one window."""
GROUP = "stimuli"
NAME = "animate"
HELP = "animate a window of a game log: articulated 3D players at 20 Hz (.npz, optional BVH)"
DESCRIPTION = """Animates --cycles simulation cycles (default 200 = 20 s) from --start at 20 frames
per second: players run, walk, stand and kick (paper sections 2-4), in one of the four
conditions none | run | kick | both. Writes a numpy .npz with exactly the fields of
stimuli.motion.Motion (time, cycle, players, joint_names, joints (F,P,J,3), root, heading,
head_yaw, ball, ball_radius, kicks, condition, segment_names, segment_joints, segment_size,
stamina) and prints a summary line. --bvh DIR also writes DIR/<player>.bvh (Blender: File >
Import > Motion Capture). --check prints the fidelity figures (vrc stimuli fidelity) too.

Example:
  vrc stimuli animate data/logs/g01_Chaser_6-vs-Zoner_32.rcg.gz --start 1000 --out motion.npz --bvh bvh/"""


def _conditions() -> tuple[str, ...]:
    from formats.conditions import PAPER_CONDITIONS as CONDITIONS   # the one list of them
    return CONDITIONS


def add_arguments(p):
    p.add_argument("log", metavar="LOG", help="game log (.rcg or .rcg.gz)")
    p.add_argument("--start", type=int, required=True, metavar="CYCLE", help="first simulation cycle")
    p.add_argument("--cycles", type=int, default=200, metavar="N", help="cycles to animate (default 200)")
    p.add_argument("--condition", default="both", choices=list(_conditions()),
                   help="animation condition (default both)")
    p.add_argument("--detail", type=float, default=1.0, metavar="D",
                   help="graded detail 0.0 (neutral pose) .. 1.0 (full animation, default)")
    p.add_argument("--out", default="motion.npz", metavar="FILE.npz", help="output (default motion.npz)")
    p.add_argument("--bvh", metavar="DIR", help="also write one BVH file per player into DIR")
    p.add_argument("--check", action="store_true", help="print the fidelity figures; exit 1 if a limit fails")
    p.add_argument("--lenient", action="store_true", help="skip damaged lines in the log")


def run(args) -> int:
    import time

    from stimuli.animation import animate
    from stimuli.rcg import read_game

    game = read_game(args.log, lenient=args.lenient)
    t0 = time.perf_counter()
    motion = animate(game, args.start, args.cycles, args.condition, detail=args.detail)
    dt = time.perf_counter() - t0
    path = motion.save(args.out)
    print(f"{path}: {motion.n_frames} frames x {motion.n_players} players x "
          f"{len(motion.joint_names)} joints, {motion.kicks.shape[0]} kicks, condition "
          f"{motion.condition}" + (f", detail {motion.detail:g}" if motion.detail != 1.0 else "")
          + f", animated in {dt * 1000:.0f} ms")
    if args.bvh:
        paths = motion.write_bvh(args.bvh)
        print(f"{args.bvh}: {len(paths)} BVH files ({', '.join(p.name for p in paths[:4])}"
              f"{', ...' if len(paths) > 4 else ''})")
    if args.check:
        from stimuli.animation.fidelity import check, format_figures, measure
        fig = measure(motion, game)
        print(format_figures(fig))
        bad = check(fig)
        for b in bad:
            print(f"FAIL {b}")
        return 1 if bad else 0
    return 0
