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
the 12 ordered pairs of the teams in --teams teams.csv."""


def add_arguments(parser) -> None:
    parser.add_argument("data_dir", metavar="DATA_DIR", help="folder to write the participants into")
    parser.add_argument("--participants", "-n", type=int, required=True, metavar="N")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--stimuli", metavar="DIR", help="stimulus set (manifest.json sequences and teams)")
    src.add_argument("--teams", metavar="CSV", help="teams.csv with columns team, rank")
    parser.add_argument("--effect", default="paper", metavar="E",
                        help="both - none in grade points, or 'paper' (default)")
    parser.add_argument("--seed", type=int, default=None, help="random seed (default: fixed)")
    parser.add_argument("--practice", type=int, default=None, help="practice trials per session (default 10)")
    parser.add_argument("--prefix", default="sim", help="participant ID prefix (default 'sim': sim01, ...)")


def run(args) -> int:
    from analysis import defaults
    from analysis.load import read_ranks
    from analysis.simulate import resolve_effect, simulate_sessions

    ranks = read_ranks(teams=args.teams, stimuli=args.stimuli)
    seed = defaults.SIM_SEED if args.seed is None else args.seed
    practice = defaults.SIM_PRACTICE_TRIALS if args.practice is None else args.practice
    paths = simulate_sessions(args.data_dir, args.participants, ranks, effect=args.effect, seed=seed,
                              practice=practice, prefix=args.prefix)
    print(f"wrote {len(paths)} simulated session(s) to {args.data_dir} (seed {seed}, effect both - none "
          f"= {resolve_effect(args.effect):.3f} grade points)")
    return 0
