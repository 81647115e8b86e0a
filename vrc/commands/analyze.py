"""``vrc analyze``: the statistics report of a data directory."""
from __future__ import annotations

from pathlib import Path

NAME = "analyze"
HELP = ("statistics report of session data (rating: ANOVA, post-hoc tests, skill correlations; "
        "2ifc/yesno: signal detection, psychometric fits)")
DESCRIPTION = """\
Reads DATA_DIR/<participant>/trials.csv of every participant (practice trials dropped), checks the
data, and writes OUT/results.json, OUT/report.md, OUT/report.html, tidy CSV tables and figures
(PNG + SVG): the repeated-measures ANOVA over the conditions (the paper's 4 animation levels;
Mauchly's test, Greenhouse-Geisser correction, eta squared), where the conditions fully cross two
or more factors (the paper's running x kicking) the factorial ANOVA with an interaction plot, Holm-corrected
post-hoc tests, the correlation of grades with the teams' objective skill (also as a
repeated-measures correlation) and the share of trials in which the higher-ranked team got the
higher grade, beside the paper's published values.
A study with [task] kind = "2ifc" or "yesno" (docs/study.md) gets its own analysis instead:
signal detection (hits, false alarms, d', c; yesno), psignifit 4 psychometric fits per
participant and condition (threshold, 95 % CI, slope, lapse; 2ifc and yesno with several
levels), the staircases' reversals and QUEST+'s estimate, and a figure of the fits.
The teams' ranks come from --teams teams.csv (columns team, rank; 1 = best) or from a stimulus
set (--stimuli DIR, its manifest.json). Participants with missing trials are named and left out
of the ANOVA. With --stimuli, each session's recorded stimulus set (session.json) must be that
set: sessions recorded on another set are refused, or with --allow-other-sets analysed and named.
--exclude ID leaves a participant out before its files are read. The report is written into a
staging folder and moved into OUT when complete (a full disk: one line, OUT unchanged).
See docs/results.md for every key of results.json."""


def add_arguments(parser) -> None:
    parser.add_argument("data_dir", metavar="DATA_DIR", help="folder with one sub-folder per participant")
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--teams", metavar="CSV", help="teams.csv with columns team, rank (1 = best)")
    src.add_argument("--stimuli", metavar="DIR", help="stimulus set folder (ranks and sequences "
                                                      "from its manifest.json)")
    parser.add_argument("--out", required=True, metavar="OUT", help="folder for the report")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="ID",
                        help="participant IDs to leave out of every analysis (named in the report)")
    parser.add_argument("--allow-other-sets", action="store_true",
                        help="with --stimuli: analyse sessions recorded on another stimulus set "
                             "(another manifest) too, named in the report; default: refuse them")
    parser.add_argument("--exclude-late-trials", type=int, default=None, metavar="N",
                        help="leave out main trials with more than N late flips (frames_late; "
                             "listed in the report); default: keep every trial and report")


def _check_out(out: Path) -> None:
    """Refuse an --out that cannot take the report, before any work (and leave nothing)."""
    from analysis.errors import AnalysisError
    if out.exists() and not out.is_dir():
        raise AnalysisError(f"--out {out}: exists and is not a folder; expected a folder for "
                            f"the report")
    from stimuli.files import writable_error
    exc = writable_error(out)
    if exc is not None:
        raise AnalysisError(f"--out {out}: cannot write there ({exc.strerror or exc}); choose "
                            f"a writable folder") from None


def run(args) -> int:
    from analysis.load import read_ranks
    from analysis.presentation import presentation_summary
    from analysis.report import analyze, apa_anova, factorial_summary, fmt_p

    _check_out(Path(args.out))
    ranks = read_ranks(teams=args.teams, stimuli=args.stimuli)
    res = analyze(args.data_dir, ranks, args.out, exclude=args.exclude,
                  exclude_late=args.exclude_late_trials, allow_other_sets=args.allow_other_sets)
    if "task" in res:                            # a 2ifc / yesno study: no ANOVA
        return _print_task(res, args.out)
    a = res["anova"]
    print(f"N = {res['n_participants']} (of {res['n_participants_total']}); animation level: {apa_anova(a)}")
    print(factorial_summary(res))
    for note in res.get("notes", []):
        if note.startswith("data sources:"):       # lab and online sessions read alike
            print(note)
    for p, why in res["participants_other_set"].items():
        print(f"recorded on another stimulus set (--allow-other-sets): {p}: {why}")
    for p, why in res["participants_left_out"].items():
        print(f"left out of the ANOVA: {p}: {why}")
    print(presentation_summary(res["presentation"]))
    c = res["correlation"]
    print(f"grades vs skill: r = {_num(c['r'])}, {fmt_p(c['p'])}, n = {c['n']}; rm_corr r = "
          f"{_num(res['rm_corr']['r'])}; higher-ranked team higher grade "
          f"{_num(res['higher_ranked_higher_grade'], 100, '.1f')} % "
          f"(ties {_num(res['ties'], 100, '.1f')} %)")
    _print_reviewer(res)
    print(f"report: {args.out}/report.html, {args.out}/report.md, {args.out}/results.json")
    return 0


def _print_reviewer(res: dict) -> None:
    """One line each for the Bayes factors, the equivalence tests and the mixed model."""
    from analysis.bayes import bayes_sentence

    if res.get("bayes"):
        print("Bayes factors: " + "; ".join(f"{e}: {bayes_sentence(e, b)}"
                                            for e, b in res["bayes"].items()))
    eq = res.get("equivalence")
    if eq and eq.get("contrasts"):
        n_eq = sum(bool(r.get("equivalent")) for r in eq["contrasts"])
        print(f"equivalence (TOST, bound ±{eq['bound']:g} {eq['unit']}): {n_eq} of "
              f"{len(eq['contrasts'])} contrasts shown equivalent")
    m = res.get("mixed")
    if m:
        if m.get("fitted"):
            lrt = m["lrt"]
            print(f"mixed model (participant and sequence random): condition chi2({lrt['df']}) = "
                  f"{lrt['chi2']:.2f}, p = {lrt['p']:.3g}")
        else:
            print(f"mixed model: not fitted ({m['reason']})")


def _print_task(res: dict, out) -> int:
    """The terminal summary of a 2ifc / yesno study (analysis.tasks)."""
    from analysis.report import mean_ci_words
    print(f"N = {res['n_participants']}; task {res['task']['kind']}, procedure "
          f"{(res.get('procedure') or {}).get('kind', 'none')}; {res['n_main_trials']} main trials")
    for c, g in (res.get("sdt_group") or {}).items():
        print(f"condition {c}: mean d' = {mean_ci_words(g['d_prime'])}; mean c = "
              f"{mean_ci_words(g['c'])}")
    for c, g in (res.get("psychometric_group") or {}).items():
        print(f"condition {c}: mean threshold = {mean_ci_words(g)} (distance from the reference)")
    for note in res.get("notes", []):
        if note.startswith(("no psychometric fit", "no signal detection")):
            print(note)
    print(f"report: {out}/report.html, {out}/report.md, {out}/results.json")
    return 0


def _num(x, scale: float = 1.0, fmt: str = ".3f") -> str:
    """A statistic for the terminal; 'n/a' where it could not be computed (None/NaN in JSON)."""
    return "n/a" if x is None or x != x else format(scale * x, fmt)
