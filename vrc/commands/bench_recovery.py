"""``vrc bench recovery``: how often the fitted thresholds' 95 % intervals cover the truth."""
from __future__ import annotations

GROUP = "bench"
NAME = "recovery"
HELP = "parameter recovery: coverage of the psignifit intervals per procedure and threshold"
DESCRIPTION = """For each procedure (constant, staircase, quest_plus) and true threshold, writes
--runs sessions of simulated observers "weibull:threshold=T,slope=--slope,lapse=--lapse" with
'vrc simulate' (analysis.simulate.simulate_task_sessions; staircases and QUEST+ are the
session's own, experiment.procedures) for the study --study with its [procedure] kind replaced,
fits each with the analysis' psignifit fit (analysis.tasks.psychometric_fits) and prints how
many 95 % intervals cover the true threshold, the median estimate and the median interval
width. Each run is one participant (sim01, sim02, ...: its own trial order and answers) of one
--seed. The issue's goal: at least 9 of 10 covered per procedure."""


def add_arguments(p):
    p.add_argument("--study", default="studies/detail_threshold_2ifc.toml", metavar="FILE",
                   help="a 2ifc or yesno study (default studies/detail_threshold_2ifc.toml)")
    p.add_argument("--procedures", nargs="+", default=["constant", "staircase", "quest_plus"],
                   choices=["constant", "staircase", "quest_plus"])
    p.add_argument("--thresholds", nargs="+", type=float, default=[0.2, 0.35, 0.5])
    p.add_argument("--slope", type=float, default=3.0)
    p.add_argument("--lapse", type=float, default=0.02)
    p.add_argument("--guess", type=float, default=None, help="yes/no: the false-alarm rate")
    p.add_argument("--runs", type=int, default=10, metavar="N", help="runs per cell (10)")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--repeats", type=int, default=1,
                   help="constant: trials per level and sequence (1: 11 levels x 12 = 132)")
    p.add_argument("--data-range", action="store_true",
                   help="psignifit's priors over the distances shown (its default), not over "
                        "the procedure's levels (the analysis'): for comparison")


def _study(path: str, kind: str, repeats: int) -> dict:
    from stimuli.stimset.study import load_study
    st = load_study(path).to_dict()
    proc = {k: v for k, v in st["procedure"].items()
            if k in ("axis", "levels", "trials")}
    proc["kind"] = kind
    if kind == "constant":
        proc["repeats"] = repeats
    st["procedure"] = proc
    return _resolved(st)


def _resolved(st: dict) -> dict:
    """The [procedure] with the session's defaults, as a build writes it into the set."""
    from experiment.procedures import procedure_of, task_of
    st = dict(st)
    st["task"] = task_of(st)
    st["procedure"] = procedure_of(st)
    return st


def cell(study: dict, spec: str, runs: int, seed: int, tmp, data_range: bool = False
         ) -> list[dict]:
    """Simulate ``runs`` participants and fit each: the fits (with ``true_threshold``)."""
    from pathlib import Path

    from analysis.load import load_trials, read_teams_csv, task_trials
    from analysis.simulate import simulate_task_sessions
    from analysis.tasks import psychometric_fits, true_observers
    from experiment.procedures import make_procedure
    teams = Path(tmp) / "teams.csv"
    teams.write_text("team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n")
    ranks = read_teams_csv(teams)
    procs = None if study["procedure"]["kind"] == "constant" else make_procedure
    simulate_task_sessions(Path(tmp) / "data", runs, ranks, study, spec, seed=seed,
                           practice=0, procedures=procs)
    data = load_trials(Path(tmp) / "data", ranks)
    fits, failed = psychometric_fits(task_trials(data.trials), study["task"]["kind"],
                                     None if data_range else study["procedure"],
                                     float(study["task"].get("reference", 1.0)),
                                     true_observers(data.files))
    return [f for cc in fits.values() for f in cc.values()] + \
        [{"failed": why} for cc in failed.values() for why in cc.values()]


def run(args) -> int:
    import statistics
    import tempfile
    import time

    from analysis.errors import AnalysisError
    if args.runs < 1 or not all(t > 0 for t in args.thresholds) or args.slope <= 0:
        raise AnalysisError("--runs, --thresholds, --slope: expected runs >= 1, thresholds > 0 "
                            "and slope > 0")
    print(f"study {args.study}, slope {args.slope}, lapse {args.lapse}, {args.runs} runs per "
          f"cell, seed {args.seed}" + (", priors over the data's range" if args.data_range
                                       else ", priors over the procedure's levels"))
    print(f"{'procedure':11s} {'threshold':>9s} {'covered':>8s} {'median':>7s} "
          f"{'ci_width':>8s} {'trials':>6s} {'s/fit':>6s}")
    for kind in args.procedures:
        study = _study(args.study, kind, args.repeats)
        for t in args.thresholds:
            spec = f"weibull:threshold={t:g},slope={args.slope:g},lapse={args.lapse:g}" + (
                "" if args.guess is None else f",guess={args.guess:g}")
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory() as tmp:
                fits = cell(study, spec, args.runs, args.seed, tmp, args.data_range)
            ok = [f for f in fits if "threshold" in f]
            cov = sum(f["ci_low"] <= t <= f["ci_high"] for f in ok)
            med = statistics.median(f["threshold"] for f in ok) if ok else float("nan")
            wid = statistics.median(f["ci_high"] - f["ci_low"] for f in ok) if ok else float("nan")
            n = statistics.median(f["n_trials"] for f in ok) if ok else 0
            print(f"{kind:11s} {t:9.2f} {cov:>4d}/{len(fits):<3d} {med:7.3f} {wid:8.3f} "
                  f"{n:6.0f} {(time.perf_counter() - t0) / max(1, len(fits)):6.1f}", flush=True)
    return 0
