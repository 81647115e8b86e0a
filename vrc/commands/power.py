"""``vrc power``: power of the animation-level ANOVA by simulation."""
from __future__ import annotations

NAME = "power"
HELP = "power of the animation-level ANOVA by simulation, for a range of sample sizes, with a plot"
DESCRIPTION = """\
Simulates --sims data sets per sample size with the observer model of 'vrc simulate' (12 sequences
x 4 levels, whole grades 0..12), runs the repeated-measures ANOVA on each (vectorised) and reports
the share with p < .05 (uncorrected and Greenhouse-Geisser), beside the analytic power from the
non-central F. --effect is both - none in grade points; 'paper' (default) is the effect that gives
the paper's F(3, 21) = 3.28 at N = 8 (plug-in; the bias-corrected estimate is also stated)."""


def add_arguments(parser) -> None:
    parser.add_argument("--effect", default="paper", metavar="E",
                        help="both - none in grade points, or 'paper' (default)")
    parser.add_argument("--n", default="4..40", metavar="RANGE",
                        help="sample sizes: 4..40 (default), 4..40:2 or 8,12,16")
    parser.add_argument("--sims", type=int, default=None, metavar="K",
                        help="simulated data sets per sample size (default 2000)")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="write power.csv, power.json and power.png/.svg here")


def run(args) -> int:
    import json
    from pathlib import Path

    from analysis import defaults, figures
    from analysis.power import n_for_power, paper_summary, parse_range, power_curve

    ns = parse_range(args.n)
    sims = defaults.POWER_SIMS if args.sims is None else args.sims
    seed = defaults.SIM_SEED if args.seed is None else args.seed
    curve = power_curve(ns, effect=args.effect, sims=sims, seed=seed)
    tgt = defaults.POWER_TARGET
    print(f"effect both - none = {curve['effect'].iloc[0]:.3f} grade points; {sims} simulations per N")
    print(f"{'N':>4} {'power':>7} {'GG':>7} {'analytic':>9}")
    for r in curve.itertuples():
        print(f"{r.n:>4} {r.power:>7.3f} {r.power_gg:>7.3f} {r.analytic:>9.3f}")
    n_sim, n_gg = n_for_power(curve, "power", tgt), n_for_power(curve, "power_gg", tgt)
    say = lambda n: str(n) if n is not None else f"more than {max(ns)}"
    print(f"N for {tgt:.0%} power: {say(n_sim)} (uncorrected F), {say(n_gg)} (Greenhouse-Geisser)")
    ps = paper_summary()
    print(f"paper's effect, analytic: N = {ps['plug_in']['n_for_target']} for {tgt:.0%} power "
          f"(plug-in effect {ps['plug_in']['effect']:.3f}; the paper's N = 8 had power "
          f"{ps['plug_in']['power_at_8']:.2f}); bias-corrected effect {ps['bias_corrected']['effect']:.3f}: "
          f"N = {ps['bias_corrected']['n_for_target']}")
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        curve.to_csv(out / "power.csv", index=False)
        figures.power_figure(curve, tgt, out)
        (out / "power.json").write_text(json.dumps({
            "effect": float(curve["effect"].iloc[0]), "sims": sims, "seed": seed, "target": tgt,
            "n_for_target": n_sim, "n_for_target_gg": n_gg, "paper": ps,
            "curve": curve.to_dict(orient="records")}, indent=2) + "\n")
        print(f"wrote {out}/power.csv, power.json, power.png, power.svg")
    return 0
