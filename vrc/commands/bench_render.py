"""``vrc bench render``: frames per second of the renderer and of the whole clip pipeline."""
from __future__ import annotations

NAME = "render"
GROUP = "bench"
HELP = "time rendering and end-to-end clip making (render + read back + H.264 encode)"
DESCRIPTION = """\
Animates the first selected sequence of a log (real pipeline: reader, selector, animation),
then times (1) rendering alone (frames read back and dropped) and (2) end to end: rendering,
read-back and libx264 encoding into MP4s, as a build does: the --conditions of one sequence
rendered together (the ground and sky once a frame, each condition's players over them), one
encoder per clip. With --jobs N, N sequences are made at once by N processes (the aggregate
frames/s is what a build with --jobs N gets). Prints frames/s (clip frames), CPU time per
frame, peak memory, and a per-stage breakdown of the per-frame path in ms per clip frame
(CPU of the render process with its rasteriser threads, and wall; the GPU is made to finish
at every stage, which a normal frame does not do). The target on a 2-core machine with
Mesa's llvmpipe: >= 90 frames/s end to end at 1280x720 with antialiasing (a 48-clip set)."""

TARGET_FPS = 90.0
CONDITIONS = ("both", "none", "run", "kick")


def add_arguments(parser) -> None:
    from stimuli.render import defaults as D

    parser.add_argument("--log", default=None, metavar="LOG",
                        help="game log (default: data/logs/g02_*.rcg.gz)")
    parser.add_argument("--resolution", default="%dx%d" % D.RESOLUTION, metavar="WxH")
    parser.add_argument("--frames", type=int, default=400, help="frames per clip (default 400)")
    parser.add_argument("--antialias", default=D.ANTIALIAS, choices=list(D.ANTIALIAS_MODES))
    parser.add_argument("--preset", default=D.VIDEO_PRESET, help="libx264 preset")
    parser.add_argument("--camera", default=D.CAMERA)
    parser.add_argument("--jobs", default="1,2", metavar="N[,N...]",
                        help="sequences made at once (processes, each its --conditions), one "
                             "end-to-end run per value (default 1,2)")
    parser.add_argument("--output", default="auto", choices=["auto", "yuv420p", "rgba"],
                        help="frames handed to the encoder: I420 converted on the GPU, or "
                             "RGBA converted by ffmpeg (auto: yuv420p where the size allows, "
                             "as a build does)")
    parser.add_argument("--conditions", type=int, default=4, choices=[1, 2, 3, 4],
                        help="conditions of the sequence rendered together (default 4, as a "
                             "build of the paper's study; 1: one clip alone)")
    parser.add_argument("--no-stages", action="store_true",
                        help="skip the per-stage breakdown")
    parser.add_argument("--skip-render-only", action="store_true",
                        help="only time the end-to-end pipeline")
    parser.add_argument("--compare", metavar="DIR",
                        help="then run the same benchmark on the checkout in DIR (its stimuli "
                             "package, e.g. a git worktree of the previous commit), right after "
                             "this one, for before/after figures from one run")


def _clip(args_tuple):
    """One end-to-end sequence in a worker process: returns (clip frames, wall s, cpu s,
    rss MB, encoder rss MB, stage totals, writer-thread CPU s (hash, pipe), ffmpeg CPU s)."""
    import os
    import resource
    import tempfile
    import time
    from pathlib import Path

    log, start, cycles, conds, w, h, aa, preset, camera, mode, output, jobs = args_tuple
    if jobs > 1 and "LP_NUM_THREADS" not in os.environ:      # as a build with --jobs does
        os.environ["LP_NUM_THREADS"] = str(max(1, (os.cpu_count() or 1) // jobs))
    from stimuli.animation import animate
    from stimuli.rcg import read_game
    from stimuli.render.renderer import Renderer, StageTimer, yuv_ok
    from stimuli.video import VideoWriter

    game = read_game(log)
    motions = [animate(game, start, cycles, condition=c) for c in conds]
    r = Renderer(w, h, antialias=aa, goal_width=game.goal_width,
                 output=("yuv420p" if yuv_ok(w, h) else "rgba") if output == "auto" else output)
    list(r.frames(motions[0], camera, "l", frames=range(2)))   # warm up (shader compilation)
    c0 = os.times()
    t0 = time.perf_counter()
    n = 0
    stages, hash_s, pipe_s = {}, 0.0, 0.0
    if mode in ("render", "stages"):
        if mode == "stages":
            r.timer = StageTimer()
        for frames in r.frames_multi(motions, camera, "l"):
            n += len(frames)
        stages = r.timer.totals if r.timer else {}
    else:
        with tempfile.TemporaryDirectory() as tmp:
            threads = max(1, (os.cpu_count() or 1) // jobs) if jobs > 1 else None
            writers = [VideoWriter(Path(tmp) / f"bench_{c}.mp4", w, h, pix_fmt=r.output,
                                   preset=preset, threads=threads) for c in conds]
            try:
                for frames in r.frames_multi(motions, camera, "l"):
                    for vw, fr in zip(writers, frames):
                        vw.write(fr)
                        n += 1
                for vw in writers:
                    vw.close()
            except BaseException:
                for vw in writers:
                    vw.abort()
                raise
            hash_s = sum(vw.hash_cpu_s for vw in writers)
            pipe_s = sum(vw.pipe_cpu_s for vw in writers)
    wall = time.perf_counter() - t0
    c1 = os.times()
    child = (c1.children_user - c0.children_user) + (c1.children_system - c0.children_system)
    cpu = (c1.user - c0.user) + (c1.system - c0.system) + child
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    rss_c = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    return n, wall, cpu, rss, rss_c, stages, (hash_s, pipe_s), child


def _print_stages(stages: dict, frames: int, conds: int) -> None:
    print(f"per-stage breakdown, ms per clip frame ({conds} condition(s) sharing a frame; "
          "CPU of the render process with its rasteriser threads [wall]):")
    for name, (wall, cpu) in stages.items():
        print(f"  {name:58s} {1000 * cpu / frames:6.2f} [{1000 * wall / frames:6.2f}]")
    tw = sum(v[0] for v in stages.values())
    tc = sum(v[1] for v in stages.values())
    print(f"  {'all stages (GPU finished at each)':58s} {1000 * tc / frames:6.2f} "
          f"[{1000 * tw / frames:6.2f}]")


def run(args) -> int:
    """``vrc bench render``: the render alone, end to end per job count, and the stages."""
    import multiprocessing as mp
    import os
    from concurrent.futures import ProcessPoolExecutor

    if getattr(args, "compare", None):
        return _compare(args)
    w, h, job_counts = _parse(args)
    log, start, cycles = _sequence(args)
    conds = list(CONDITIONS[:args.conditions])
    runs = ([] if args.skip_render_only else [("render", 1)]) + \
        [("end-to-end", n) for n in job_counts] + \
        ([] if args.no_stages else [("stages", 1)])
    ctx = mp.get_context("spawn")
    try:
        load = "load average %.2f %.2f %.2f" % os.getloadavg()
    except OSError:
        load = "load average unknown"
    print(f"machine: {load} (other processes slow the wall-clock figures down; the CPU "
          "figure is per frame, all processes of the pipeline together)")
    for mode, jobs in runs:
        tasks = [(log, start, cycles, conds, w, h, args.antialias, args.preset,
                  args.camera, "encode" if mode == "end-to-end" else mode, args.output,
                  jobs) for i in range(jobs)]
        # an executor, not a Pool: a worker that dies ends the bench with an error (a Pool
        # waits for the lost task forever; seen once in a run of --jobs 2)
        with ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
            res = list(pool.map(_clip, tasks))
        if mode == "stages":
            _print_stages(res[0][5], res[0][0], len(conds))
            continue
        total_wall = max(r[1] for r in res)
        frames = sum(r[0] for r in res)
        fps = frames / total_wall
        cpu_ms = 1000 * sum(r[2] for r in res) / frames
        rss = max(r[3] for r in res)
        rss_c = max(r[4] for r in res)
        print(f"{mode:11s}: {fps:6.1f} frames/s ({frames} frames, {jobs} job(s), "
              f"{total_wall:.2f} s), CPU {cpu_ms:.1f} ms/frame, peak memory {rss:.0f} MB "
              f"(encoder {rss_c:.0f} MB)")
        if mode == "end-to-end":
            _print_encoder(args, res, frames, fps, cpu_ms)
    return 0


def _compare(args) -> int:
    """This checkout, then the other one (``--compare DIR``) with the same options."""
    import subprocess
    import sys
    from pathlib import Path

    from stimuli.errors import StimuliError
    other = Path(args.compare).resolve()
    if not (other / "stimuli" / "render").is_dir():
        raise StimuliError(f"--compare {args.compare}: no stimuli/render package in {other}")
    argv = [a for a in sys.argv[1:]]
    if "--compare" in argv:
        i = argv.index("--compare")
        del argv[i:i + 2]
    argv = [a for a in argv if not a.startswith("--compare=")]
    print(f"== this checkout ({Path(__file__).resolve().parents[2]})", flush=True)
    args.compare = None
    rc = run(args)
    print(f"== compare: {other}", flush=True)
    # the other checkout's packages first on the path (``-m vrc`` would put the current
    # folder first, which is usually this checkout)
    code = ("import runpy, sys; sys.path.insert(0, sys.argv[1]); sys.argv = ['vrc'] + "
            "sys.argv[2:]; runpy.run_module('vrc', run_name='__main__')")
    sub = subprocess.run([sys.executable, "-c", code, str(other)] + argv, check=False)
    return rc or sub.returncode


def _parse(args) -> tuple[int, int, list[int]]:
    """(width, height, job counts) of the options, or a one-line error."""
    from stimuli.errors import StimuliError
    from stimuli.stimset import parse_resolution
    w, h = parse_resolution(args.resolution)
    if args.frames < 2 or args.frames % 2:
        raise StimuliError(f"--frames {args.frames}: expected an even number >= 2")
    try:
        job_counts = [int(v) for v in str(args.jobs).split(",")]
    except ValueError:
        job_counts = []
    if not job_counts or min(job_counts) < 1:
        raise StimuliError(f"--jobs {args.jobs}: expected counts >= 1, e.g. 1,2")
    return w, h, job_counts


def _sequence(args) -> tuple[str, int, int]:
    """(log, start cycle, cycles) of the first attack sequence of ``--log`` (default: the
    bundled g02 game) as long as ``--frames``; prints the settings and the animation's time."""
    import glob
    import os
    import time
    from pathlib import Path

    from stimuli.attacks import select_sequences
    from stimuli.errors import StimuliError
    from stimuli.rcg import read_game
    log = args.log
    if log is None:
        found = sorted(glob.glob(str(Path(__file__).resolve().parents[2] / "data" / "logs"
                                     / "g02_*.rcg.gz")))
        if not found:
            raise StimuliError("no --log given and no data/logs/g02_*.rcg.gz")
        log = found[0]
    cycles = args.frames // 2
    game = read_game(log)
    sel = select_sequences([game], cycles=cycles)
    if not len(sel.table):
        raise StimuliError(f"{log}: no attack sequence of {cycles} cycles")
    start = int(sel.table["start_cycle"].iloc[0])
    print(f"log {Path(log).name}, cycles {start}..{start + cycles - 1}, {args.resolution}, "
          f"antialias {args.antialias}, preset {args.preset}, camera {args.camera}, "
          f"frames to the encoder: {args.output}, "
          f"{os.cpu_count()} CPUs, LP_NUM_THREADS={os.environ.get('LP_NUM_THREADS', '(unset)')}")
    from stimuli.render.gl import describe
    print(f"OpenGL: {describe()['renderer']}")
    t0 = time.perf_counter()
    from stimuli.animation import animate
    animate(game, start, cycles, condition="both")
    print(f"animation: {time.perf_counter() - t0:.3f} s for {args.frames} frames")
    return log, start, cycles


def _print_encoder(args, res: list, frames: int, fps: float, cpu_ms: float) -> None:
    """The end-to-end run's encoder figures and the target."""
    import os
    hash_ms = 1000 * sum(r[6][0] for r in res) / frames
    pipe_ms = 1000 * sum(r[6][1] for r in res) / frames
    enc_ms = 1000 * sum(r[7] for r in res) / frames
    print(f"  encoder, CPU ms per frame: ffmpeg (libx264, {args.preset}) {enc_ms:.2f}, "
          f"frame hash (SHA-256) {hash_ms:.2f}, pipe write {pipe_ms:.2f}; rendering "
          f"and the rest {cpu_ms - enc_ms - hash_ms - pipe_ms:.2f}")
    ok = fps >= TARGET_FPS
    ncpu = os.cpu_count() or 1
    print(f"  target >= {TARGET_FPS:g} frames/s end to end: {'met' if ok else 'NOT met'}; "
          f"a 48-clip set of {args.frames} frames: {48 * args.frames / fps / 60:.1f} min; "
          f"CPU-bound ceiling on {ncpu} idle cores: {1000 * ncpu / cpu_ms:.0f} frames/s")
