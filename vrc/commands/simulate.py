"""``vrc simulate``: sessions of simulated observers in the trials.csv format."""
from __future__ import annotations

NAME = "simulate"
HELP = "write sessions of simulated observers (trials.csv per participant) to exercise the analysis"
DESCRIPTION = """\
Writes DATA_DIR/<participant>/trials.csv (and session.json; with --stimuli its 'stimuli' entry
names the set, as a lab session's does, so that 'vrc analyze' can check it) for N simulated
observers, in exactly the format of 'vrc session run': 10 practice trials (phase=practice) then the main trials
(every sequence in every condition: 12 x 4 = 48 in the paper; with --stimuli a set built from a
study file gives that study's conditions and grade scale, docs/study.md) in a random order. Observer model (analysis/simulate.py):
grade = 6 + observer offset + skill slope x centred team skill + E x condition pattern
        + observer x condition deviation + noise, rounded and clipped to 0..12;
the forced choice names the team with the higher grade. E = the difference both - none in grade
points; 'paper' (default) = the effect that reproduces the paper's F(3, 21) = 3.28 on average.
Sequences come from the stimulus set (--stimuli DIR: team A = defender, team B = attacker) or are
the 12 ordered pairs of the teams in --teams teams.csv.
--observer "weibull:threshold=T,slope=B,lapse=L" (one, or one per participant, cycled) simulates
a 2ifc or yesno study instead (its [task] and [procedure] from --study FILE or the --stimuli set):
2ifc P(correct) of the distance |reference - level|, yesno P("reduced") with guess= the
false-alarm rate (default 0), the observer of 'vrc session run --simulate --observer'; the
method of constant stimuli is drawn by analysis/simulate.py, staircases and QUEST+ are the
session's own (experiment.procedures), answered trial by trial, without a window."""


def add_arguments(parser) -> None:
    parser.add_argument("data_dir", metavar="DATA_DIR", help="folder to write the participants into")
    parser.add_argument("--participants", "-n", type=int, required=True, metavar="N")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--stimuli", metavar="DIR", help="stimulus set (manifest.json sequences and teams)")
    src.add_argument("--teams", metavar="CSV", help="teams.csv with columns team, rank")
    parser.add_argument("--effect", default="paper", metavar="E",
                        help="both - none in grade points, or 'paper' (default)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: fixed)")
    parser.add_argument("--practice", type=int, default=None, help="practice trials per session (default 10; 2 with --observer)")
    parser.add_argument("--prefix", default="sim", help="participant ID prefix (default 'sim': sim01, ...)")
    parser.add_argument("--observer", nargs="+", default=None, metavar="SPEC",
                        help='a 2ifc/yesno study\'s observers: "weibull:threshold=T,slope=B,'
                             'lapse=L[,guess=G]", one or one per participant')
    parser.add_argument("--study", default=None, metavar="FILE",
                        help="with --observer: the study file (default: the --stimuli set's)")


def run(args) -> int:
    from analysis import defaults
    from analysis.load import read_ranks
    from analysis.simulate import resolve_effect, simulate_sessions

    ranks = read_ranks(teams=args.teams, stimuli=args.stimuli)
    seed = defaults.SIM_SEED if args.seed is None else args.seed
    if args.observer is not None or args.study is not None:
        return _run_task(args, ranks, seed)
    practice = defaults.SIM_PRACTICE_TRIALS if args.practice is None else args.practice
    paths = simulate_sessions(args.data_dir, args.participants, ranks, effect=args.effect, seed=seed,
                              practice=practice, prefix=args.prefix)
    print(f"wrote {len(paths)} simulated session(s) to {args.data_dir} (seed {seed}, effect both - none "
          f"= {resolve_effect(args.effect):.3f} grade points)")
    return 0


def _run_task(args, ranks, seed: int) -> int:
    """--observer: sessions of a 2ifc / yesno study (analysis.simulate.simulate_task_sessions)."""
    from analysis.errors import AnalysisError
    from analysis.simulate import simulate_task_sessions
    from analysis.study import study_of_manifest_file

    if args.observer is None:
        raise AnalysisError("--study: give the observers with --observer \"weibull:threshold=T,"
                            "slope=B,lapse=L\" (a 2ifc or yesno study)")
    if args.study is not None:
        from stimuli.stimset.study import load_study
        study = load_study(args.study).to_dict()
    else:
        study = study_of_manifest_file(ranks.source)[0] if ranks.source.endswith("manifest.json") \
            else None
        if study is None:
            raise AnalysisError("--observer: no study; give --study FILE or a --stimuli set "
                                "built from a 2ifc or yesno study")
    practice = 2 if args.practice is None else args.practice
    procedures = None
    if (study.get("procedure") or {}).get("kind") in ("staircase", "quest_plus"):
        from experiment.procedures import make_procedure as procedures
    paths = simulate_task_sessions(args.data_dir, args.participants, ranks, study, args.observer,
                                   seed=seed, practice=practice, prefix=args.prefix,
                                   procedures=procedures)
    print(f"wrote {len(paths)} simulated {study['task']['kind']} session(s) to {args.data_dir} "
          f"(seed {seed}, observer(s) {', '.join(args.observer)})")
    return 0
