"""``vrc power``: power of the animation-level ANOVA by simulation; with --study, per effect (exact data)."""
from __future__ import annotations

NAME = "power"
HELP = ("power of the animation-level ANOVA by simulation, for a range of sample sizes, with a plot; "
        "--study FILE: power per effect of the study's design (exact-data method)")
DESCRIPTION = """\
Simulates --sims data sets per sample size with the observer model of 'vrc simulate' (12 sequences
x 4 levels, whole grades 0..12), runs the repeated-measures ANOVA on each (vectorised) and reports
the share with p < .05 (uncorrected and Greenhouse-Geisser), beside the analytic power from the
non-central F. --effect is both - none in grade points; 'paper' (default) is the effect that gives
the paper's F(3, 21) = 3.28 at N = 8 (plug-in; the bias-corrected estimate is also stated).

With --study FILE: power of every effect of the study's design (the one-way ANOVA of its
conditions and, where their features cross two or more factors, each main effect and
interaction) by the exact-data method of Superpower's ANOVA_exact: a data set with exactly the
given cell means (--means, else the observer model's with --effect), SD (--sd) and correlation
(--r), analysed with the same ANOVA, power from the non-central F with lambda = f^2 x df_error.
Prints the power per effect and N and the N for 80 % and 90 %; --out writes
power_factorial.csv/.json/.png/.svg."""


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
    parser.add_argument("--study", default=None, metavar="FILE",
                        help="study.toml: power per effect of its design (exact-data method)")
    parser.add_argument("--means", default=None, metavar="C=M,...",
                        help="with --study: cell means, e.g. none=6,run=6.5,kick=6.1,both=7 "
                             "(default: the observer model's with --effect)")
    parser.add_argument("--sd", type=float, default=None,
                        help="with --study: SD of a participant's condition mean (default: the model's)")
    parser.add_argument("--r", type=float, default=None,
                        help="with --study: correlation between conditions (default: the model's)")


def run(args) -> int:
    import json
    from pathlib import Path

    from analysis import defaults, figures
    from analysis.power import n_for_power, paper_summary, parse_range, power_curve

    ns = parse_range(args.n)
    if args.study:
        return run_study(args, ns)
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


def _parse_means(text: str, names: list[str]) -> dict[str, float]:
    from analysis.errors import AnalysisError

    out = {}
    for part in text.split(","):
        name, eq, val = part.partition("=")
        try:
            out[name.strip()] = float(val)
        except ValueError:
            eq = ""
        if not eq:
            raise AnalysisError(f"--means {text!r}: expected CONDITION=MEAN,... (e.g. {names[0]}=6.0)")
    if set(out) != set(names):
        raise AnalysisError(f"--means: expected a mean for each of the study's conditions "
                            f"({', '.join(names)}); got {', '.join(out) or 'none'}")
    return {c: out[c] for c in names}


def run_study(args, ns) -> int:
    """``vrc power --study FILE``: power per effect by the exact-data method."""
    import json
    from pathlib import Path

    from analysis import defaults
    from analysis.power import factorial_power, factorial_power_figure, model_cells, n_needed
    from analysis.stats import detect_crossing, features_from_study
    from stimuli.stimset.study import load_study

    study = load_study(args.study).to_dict()
    names = [c["name"] for c in study["conditions"]]
    design = detect_crossing(features_from_study(study), args.study)
    mu, sd, r = model_cells(study["conditions"], args.effect)
    if args.means:
        mu = _parse_means(args.means, names)
    sd = sd if args.sd is None else args.sd
    r = r if args.r is None else args.r
    curve = factorial_power(design, mu, sd, r, ns)
    targets = (defaults.POWER_TARGET, 0.90)
    print(f"study {args.study}: " + (f"{' x '.join(f'{f} ({len(v)})' for f, v in design.factors.items())}"
                                     if design.crossed else f"one-way only ({design.reason})"))
    print("cell means " + ", ".join(f"{c} {m:.3f}" for c, m in mu.items()) + f"; SD {sd:.3f}; r {r:.3f}")
    effects = list(dict.fromkeys(curve["effect"]))
    print(f"{'N':>4} " + " ".join(f"{e:>12}" for e in effects))
    for n, c in curve.groupby("n"):
        print(f"{n:>4} " + " ".join(f"{p:>12.3f}" for p in c.set_index("effect").loc[effects, "power"]))
    say = lambda n: str(n) if n is not None else "more than 2000"
    need = n_needed(design, mu, sd, r, targets)
    for e in effects:
        if curve.loc[curve["effect"] == e, "lambda"].max() < 1e-12:
            print(f"N for {e}: none (the cell means have no {e} effect)")
            continue
        print(f"N for {e}: " + ", ".join(f"{t} power {say(n)}" for t, n in need[e].items()))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        curve.to_csv(out / "power_factorial.csv", index=False)
        factorial_power_figure(curve, defaults.POWER_TARGET, out)
        (out / "power_factorial.json").write_text(json.dumps({
            "study": str(args.study), "method": "exact data (Superpower ANOVA_exact), non-central F, "
                                                 "lambda = f^2 * df_error, sphericity assumed",
            "means": mu, "sd": sd, "r": r, "alpha": defaults.ALPHA,
            "factors": design.factors if design.crossed else {},
            "n_for_power": need, "curve": curve.to_dict(orient="records")}, indent=2) + "\n")
        print(f"wrote {out}/power_factorial.csv, power_factorial.json, power_factorial.png, power_factorial.svg")
    return 0
