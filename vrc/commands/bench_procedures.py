"""``vrc bench procedures``: the per-trial cost of each procedure's update."""
import statistics
import sys
import time

GROUP = "bench"
NAME = "procedures"
HELP = "time the per-trial update of the constant method, the staircase and QUEST+"
DESCRIPTION = """Runs each procedure of experiment.procedures (constant, staircase, quest_plus) on
a 2ifc study over --levels levels of detail (0 ... 1) for --trials trials, answered by a seeded
Weibull observer (threshold 0.35, slope 3, lapse 0.02), --repeat times with other participants,
and prints the median and the largest time per update in ms: the answer in (add_response), the
row's fields out (row_fields, with the running estimate) and the next trial chosen
(next_trial), what the session does between two trials: as wall time and as the process' CPU
time. The goal is < 5 ms per update, so a trial's timing is not disturbed; it is judged on the
median CPU time, which is the wall time of a lab PC that runs nothing else (on a shared machine
the wall time also counts the waits for a core). The set-up (once per session, before the first
trial) is timed apart. --study FILE times that study's own procedure (its task, levels, priors
and trials) instead of the three generated ones: e.g. studies/detail_threshold_2ifc.toml."""

GOAL_MS = 5.0


def add_arguments(p):
    p.add_argument("--trials", type=int, default=60, metavar="N", help="trials per run (60)")
    p.add_argument("--levels", type=int, default=11, metavar="K", help="levels 0 ... 1 (11)")
    p.add_argument("--repeat", type=int, default=3, metavar="R", help="runs per procedure (3)")
    p.add_argument("--study", default=None, metavar="FILE",
                   help="time this study's [procedure] (its levels and trials) instead")


def study(kind: str, trials: int, levels: int) -> dict:
    """A one-condition 2ifc study of ``kind`` over ``levels`` levels (checked by the parser)."""
    from stimuli.stimset.study import loads_study
    lv = ", ".join(repr(round(k / (levels - 1), 10)) for k in range(levels))
    extra = {"constant": "repeats = %d" % max(1, -(-trials // (levels * 12))),
             "staircase": f"trials = {trials}\nmax_trials = {trials}",
             "quest_plus": f"trials = {trials}"}[kind]
    text = (f'[study]\nname = "bench"\n[[conditions]]\nname = "c"\nrun = true\nkick = true\n'
            f'[task]\nkind = "2ifc"\n[procedure]\nkind = "{kind}"\nlevels = [{lv}]\n{extra}\n')
    return loads_study(text, "bench.toml").to_dict()


def run_once(st: dict, participant: str, trials: int) -> tuple[float, list[float], list[float]]:
    from experiment.procedures import Weibull, WeibullObserver, make_procedure, task_of
    seqs = [f"s{i:02d}" for i in range(1, 13)]
    t = time.perf_counter()
    proc = make_procedure(st, seqs, 1234, participant)
    pick = proc.next_trial()
    setup = time.perf_counter() - t
    guess = 0.5 if task_of(st)["kind"] == "2ifc" else 0.05
    obs = WeibullObserver(Weibull(0.35, 3.0, 0.02, guess), 7)
    times, cpu = [], []
    while pick is not None and len(times) < trials:
        r = obs.respond(pick.distance)
        t, c = time.perf_counter(), time.process_time()
        proc.add_response(r)
        proc.row_fields(pick, r)
        pick = proc.next_trial()
        times.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return setup, times, cpu


def _studies(args) -> list[tuple[str, dict]]:
    """(kind, study dict) to time: --study FILE's procedure, else the three generated ones."""
    if args.study:
        from experiment.errors import SessionError
        from stimuli.stimset.study import load_study
        st = load_study(args.study).to_dict()
        proc = st.get("procedure")
        if proc is None:
            raise SessionError(f"{args.study}: no [procedure]; expected a 2ifc or yesno study")
        print(f"{args.study}: {st['task']['kind']}, {len(proc['levels'])} levels of "
              f"{proc['axis']}, {proc.get('trials', 'all')} trials, {args.repeat} runs")
        return [(proc["kind"], st)]
    print(f"2ifc, {args.levels} levels, {args.trials} trials, {args.repeat} runs each")
    return [(kind, study(kind, args.trials, args.levels))
            for kind in ("constant", "staircase", "quest_plus")]


def run(args) -> int:
    from experiment.errors import SessionError
    if args.trials < 1 or args.levels < 2 or args.repeat < 1:
        raise SessionError("--trials, --levels and --repeat: expected counts >= 1 (levels >= 2)")
    studies = _studies(args)
    print(f"{'procedure':12s} {'setup_s':>8s} {'updates':>7s} {'median_ms':>9s} {'max_ms':>7s} "
          f"{'cpu_median_ms':>13s} {'cpu_max_ms':>10s}")
    worst = 0.0
    for kind, st in studies:
        setups, times, cpu = [], [], []
        for r in range(args.repeat):
            s, t, c = run_once(st, f"B{r:02d}", args.trials if not args.study else 10 ** 6)
            setups.append(s)
            times += t
            cpu += c
        med, cmed = statistics.median(times) * 1e3, statistics.median(cpu) * 1e3
        worst = max(worst, cmed)
        print(f"{kind:12s} {statistics.median(setups):8.3f} {len(times):7d} {med:9.3f} "
              f"{max(times) * 1e3:7.3f} {cmed:13.3f} {max(cpu) * 1e3:10.3f}")
    ok = worst < GOAL_MS
    print(f"slowest median update (CPU): {worst:.3f} ms -> {'OK' if ok else 'TOO SLOW'} "
          f"(goal < {GOAL_MS:g} ms)")
    sys.stdout.flush()
    return 0 if ok else 1
