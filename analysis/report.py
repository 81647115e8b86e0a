"""The whole analysis of a data directory, written as results.json, report.md, report.html,
tidy CSV tables and figures (PNG + SVG).

:func:`analyze` is what ``vrc analyze`` runs. The report is built once as a list of blocks
(heading, paragraph, table, figure, list) and rendered to Markdown and to a self-contained HTML
page (figures embedded), so the two never disagree.
"""
from __future__ import annotations

import base64
import datetime as _dt
import html
import math
import os
import platform
import shutil
import tempfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pandas as pd

from analysis import defaults, figures
from analysis.checks import check_completeness
from analysis.errors import AnalysisError
from analysis.load import Ranks, escape_text, load_trials
from analysis.study import study_for_file
from analysis.presentation import presentation_blocks, presentation_quality
from analysis.skill import correlation, grades_long, rank_agreement, rm_correlation, team_condition_means
from analysis.stats import (FactorialDesign, condition_features, condition_summary, conditions_of,
                            detect_crossing, factorial_anova, participant_means, posthoc, rm_anova)
from formats.files import to_json_types, write_json

RESULTS_FORMAT = "vrc-analysis-results"
RESULTS_VERSION = 1


# --- number formatting (APA style) -----------------------------------------------------------

def fmt_p(p: float) -> str:
    """APA p: 'p = .041', 'p < .001' (no leading zero)."""
    if p is None or not np.isfinite(p):
        return "p = n/a"
    if p < 0.001:
        return "p < .001"
    s = f"{p:.3f}"
    return "p = " + (s[1:] if s.startswith("0") else s)


def fmt_pval(p: float) -> str:
    """p for a table cell: '.041', '< .001'."""
    s = fmt_p(p)
    return s[4:] if s.startswith("p = ") else s[2:]


def fmt_unit(x: float, digits: int = 2) -> str:
    """A statistic bounded by 1 (r, eta squared, epsilon, proportions): no leading zero."""
    if x is None or not np.isfinite(x):
        return "n/a"
    s = f"{x:.{digits}f}"
    return s.replace("0.", ".", 1) if s.lstrip("-").startswith("0.") else s


def pct(x) -> str:
    """A proportion as a percentage with one decimal ('n/a' if undefined)."""
    return "n/a" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def fmt_df(d: float) -> str:
    return f"{d:.0f}" if abs(d - round(d)) < 1e-9 else f"{d:.2f}"


def fmt(x, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and not np.isfinite(x)):
        return "n/a"
    return f"{x:.{digits}f}"


def apa_anova(a: dict) -> str:
    return (f"F({fmt_df(a['ddof1'])}, {fmt_df(a['ddof2'])}) = {a['F']:.2f}, {fmt_p(a['p_unc'])}; "
            f"Greenhouse-Geisser ε = {fmt_unit(a['eps_gg'], 3)}, F({fmt_df(a['ddof1_gg'])}, "
            f"{fmt_df(a['ddof2_gg'])}), {fmt_p(a['p_gg'])}; ηG² = {fmt_unit(a['ges'], 3)}, "
            f"ηp² = {fmt_unit(a['pes'], 3)}")


def _versions(psignifit: bool = False) -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("virtual-robocup", "numpy", "pandas", "scipy", "statsmodels", "pingouin", "matplotlib",
                *(("psignifit",) if psignifit else ())):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            pass
    return out


# --- the analysis ---------------------------------------------------------------------------

def design_of(conditions, files: list[dict], ranks: Ranks) -> FactorialDesign:
    """The conditions as a factorial design, from the features of the study behind the data.

    Each trials.csv's study comes from :func:`analysis.study.study_for_file` (its session.json's
    ``study``, else the stimulus set's ``settings.study``, else the paper's design with the
    features of :data:`analysis.defaults.CONDITION_FEATURES`). Sessions whose studies describe
    the conditions as different designs, or a study that lacks a condition of the data, give no
    factorial analysis (the reason says why); the one-way ANOVA does not need the features.
    """
    designs: list[tuple[FactorialDesign, str]] = []
    for f in files:
        study, src = study_for_file(f["path"], ranks.source)
        try:
            d = detect_crossing(*condition_features(conditions, study, src))
        except AnalysisError as exc:     # the study does not describe the data's conditions
            return FactorialDesign(False, str(exc), features_from=src)
        if not designs or (d.factors, d.cells) != (designs[0][0].factors, designs[0][0].cells):
            designs.append((d, src))
    if len(designs) > 1:
        (_, a), (_, b) = designs[:2]
        return FactorialDesign(False, f"the sessions' studies describe the conditions as different "
                                      f"designs ({a} and {b})", features_from=f"{a}; {b}")
    return designs[0][0] if designs else detect_crossing(*condition_features(conditions))


def condition_labels(conditions, design: FactorialDesign) -> dict[str, str]:
    """Words for each condition: the paper's labels, else its factor levels ('run on, fps 12')."""
    paper = detect_crossing(defaults.CONDITION_FEATURES).cells
    out = {}
    for c in conditions:
        if c in defaults.CONDITION_LABELS and (design.features_from.startswith("the paper")
                                               or design.cells.get(c) == paper[c]):
            out[c] = defaults.CONDITION_LABELS[c]
        elif design.crossed:
            out[c] = ", ".join(f"{f} {lv}" for f, lv in design.cells[c].items())
        else:
            out[c] = defaults.CONDITION_LABELS.get(c, c)
    return out


def compute(data_dir: str | Path, ranks: Ranks, exclude=(),
            exclude_late: int | None = None, allow_other_sets: bool = False) -> tuple[dict, dict]:
    """Run every analysis; return (results for results.json, tables for the report/CSVs).

    ``exclude_late``: leave out main trials with more than this many late flips (None: keep all;
    analysis.presentation reports them either way). ``allow_other_sets``: analyse sessions
    recorded on another stimulus set than ``ranks``' (named), instead of refusing them.
    """
    data = load_trials(data_dir, ranks, exclude, allow_other_sets)
    presentation, data.trials = presentation_quality(data.trials, exclude_late)
    if data.task["kind"] != "rating":           # 2ifc / yesno: what the observers saw
        return compute_task(data_dir, data, ranks, presentation)
    seqs = ranks.sequences["sequence_id"].tolist() if ranks.sequences is not None else None
    comp = check_completeness(data.trials, seqs, data.participants)
    complete = comp.complete
    left_out = dict(comp.incomplete)
    left_out.update(getattr(data, "unreadable", {}))     # no readable trials.csv: named too
    notes = list(data.notes)
    if data.excluded:
        notes.append("excluded on request: " + ", ".join(sorted(data.excluded)))
    if left_out:
        notes.append("left out of the ANOVA for missing trials or cells: "
                     + "; ".join(f"{p} ({why})" for p, why in left_out.items()))
    if len(complete) < 2:
        raise AnalysisError(
            f"{data_dir}: the ANOVA needs at least 2 participants with complete data (every "
            f"sequence in every condition); complete: {', '.join(complete) or 'none'}; "
            + "; ".join(f"{p}: {why}" for p, why in left_out.items()))
    all_means = participant_means(data.trials)
    all_means = all_means[all_means["n_trials"] > 0].copy()
    all_means["included_in_anova"] = all_means["participant"].isin(complete)
    means = participant_means(data.trials, complete)
    conds = conditions_of(means["condition"])
    anova = rm_anova(means)
    ph = posthoc(means)
    summ = condition_summary(means)
    # The factorial analysis, where the conditions' features cross two or more factors.
    design = design_of(conds, data.files, ranks)
    factorial, fcheck = None, None
    if design.crossed:
        try:
            factorial, fcheck = factorial_anova(means, design)
        except AnalysisError as exc:      # e.g. an effect without error variance: say so, go on
            design.reason = str(exc)
    reviewer = reviewer_analyses(means, design if factorial is not None else None,
                                 data.trials[data.trials["participant"].isin(complete)], conds,
                                 data.files, ranks)
    long = grades_long(data.trials)
    corr = correlation(long)
    rmc = rm_correlation(long)
    agree = rank_agreement(data.trials)
    tc = team_condition_means(data.trials)
    results = {
        "format": RESULTS_FORMAT, "format_version": RESULTS_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": _versions(),
        "inputs": {"data_dir": str(data_dir), "ranks_source": ranks.source, "files": data.files},
        "n_participants": len(complete),
        "n_participants_total": int(data.trials["participant"].nunique()),
        "participants_read": data.participants,
        "participants_anova": complete,
        "participants_left_out": left_out,
        "participants_excluded": data.excluded,
        "participants_other_set": data.other_sets,
        "n_main_trials": int(len(data.trials)),
        "n_practice_trials_dropped": data.n_practice,
        "design": {"conditions": conds, "n_cells_expected": len(comp.expected),
                   "expected_from": comp.expected_source,
                   "dv": "per participant and level: mean over the level's trials of (grade_a + grade_b) / 2"},
        "anova": {k: v for k, v in anova.items() if k != "crosscheck"},
        "anova_crosscheck": anova["crosscheck"],
        "condition_means": {c: summ[c]["mean"] for c in conds},
        "condition_summary": summ,
        "posthoc": ph,
        "posthoc_method": f"paired t-tests, Holm-corrected over the {len(ph)} pairs; d_z = mean diff / SD diff",
        "factorial_design": design.to_dict() | {"labels": condition_labels(conds, design)},
        **({"factorial": factorial, "factorial_crosscheck": fcheck} if factorial is not None else {}),
        **reviewer,
        "correlation": corr,
        "rm_corr": rmc,
        "higher_ranked_higher_grade": agree["higher_ranked_higher_grade"],
        "ties": agree["ties"],
        "choice_agrees_with_rank": agree["choice_agrees_with_rank"],
        "rank_agreement": agree,
        "teams": to_json_types(ranks.table.to_dict(orient="records")),
        "paper": defaults.PAPER,
        "power_paper_effect": _power_note(),
        "presentation": presentation,
        "grade_scale": {"min": data.grades[0], "max": data.grades[1]},
        "notes": notes,
    }
    tables = {"trials": data.trials, "means": all_means, "anova_means": means,
              "team_condition": tc, "long": long, "completeness": comp.table, "ranks": ranks.table}
    return to_json_types(results), tables


def compute_task(data_dir, data, ranks: Ranks, presentation: dict) -> tuple[dict, dict]:
    """(results, tables) of a 2ifc / yesno study (:mod:`analysis.tasks`); no ANOVA."""
    from analysis.load import task_trials
    from analysis.tasks import task_results

    tt = task_trials(data.trials)
    task_res, tables = task_results(tt, data.task, data.procedure)
    notes = list(data.notes)
    if data.excluded:
        notes.append("excluded on request: " + ", ".join(sorted(data.excluded)))
    for key, what in (("sdt_failed", "no signal detection"),
                      ("psychometric_failed", "no psychometric fit")):
        notes += [f"{what} for {p}, condition {c}: {why}"
                  for p, cells in (task_res.get(key) or {}).items() for c, why in cells.items()]
    results = {
        "format": RESULTS_FORMAT, "format_version": RESULTS_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "software": _versions(psignifit=True),
        "inputs": {"data_dir": str(data_dir), "ranks_source": ranks.source, "files": data.files},
        "n_participants": int(tt["participant"].nunique()),
        "n_participants_total": int(tt["participant"].nunique()),
        "participants_read": data.participants,
        "participants_left_out": {p: "no main trials" for p in data.participants
                                  if p not in set(tt["participant"])},
        "participants_excluded": data.excluded,
        "participants_other_set": data.other_sets,
        "n_main_trials": int(len(tt)),
        "n_practice_trials_dropped": data.n_practice,
        "design": {"conditions": sorted(tt["condition"].unique()),
                   "n_trials": {p: int(n) for p, n in tt.groupby("participant").size().items()}},
        **task_res,
        "presentation": presentation,
        "notes": notes,
    }
    tables.update({"trials": data.trials, "ranks": ranks.table})
    return to_json_types(results), tables


def reviewer_analyses(means: pd.DataFrame, design: FactorialDesign | None, trials: pd.DataFrame,
                      conds: list[str], files: list[dict], ranks: Ranks) -> dict:
    """results.json's ``bayes``, ``equivalence`` and ``mixed``: Bayes factors of the ANOVA
    (analysis.bayes), TOST of the contrasts (analysis.equivalence) with the study's
    ``[analysis] equivalence_bound``, and the trial-level mixed model (analysis.mixed)."""
    from analysis.bayes import bayes_factors
    from analysis.equivalence import equivalence_tests
    from analysis.mixed import mixed_model
    from analysis.study import equivalence_bound

    bounds = []
    for f in files:
        study, src = study_for_file(f["path"], ranks.source)
        b = equivalence_bound(study, src)
        if b[:2] not in [x[:2] for x in bounds]:
            bounds.append(b)
    bound, unit, src = bounds[0] if bounds else equivalence_bound({}, "")
    eq = {"bound": bound, "unit": unit, "bound_from": src, "alpha": defaults.ALPHA,
          "method": "two one-sided paired t-tests (TOST; pingouin tost, checked against statsmodels "
                    "ttost_paired); equivalent when both reject at alpha (the 90 % CI inside the bounds)",
          "contrasts": equivalence_tests(means, bound, unit, design)}
    if len(bounds) > 1:
        eq["note"] = ("the sessions' studies set different bounds (" + "; ".join(
            f"{b:g} {u} in {s}" for b, u, s in bounds) + "); the first is used")
    return {"bayes": bayes_factors(means, design),
            "bayes_method": "JZS Bayes factors as BayesFactor::anovaBF(dv ~ condition + participant, "
                            "whichRandom = 'participant') defines them (rscaleFixed 'medium' = 1/2, "
                            "rscaleRandom 'nuisance' = 1), against the participant-only model; a "
                            "factorial effect: the full model over the full model without it; "
                            "deterministic numerical integration (analysis/bayes.py), error = "
                            "relative numerical error",
            "equivalence": eq,
            "mixed": mixed_model(trials, conds)}


def _power_note() -> dict:
    """Analytic N for 80 % power of the paper's effect (see analysis.power; `vrc power` simulates)."""
    from analysis.power import paper_summary

    ps = paper_summary()
    return {"target": defaults.POWER_TARGET, "alpha": defaults.ALPHA,
            "n_plug_in": ps["plug_in"]["n_for_target"], "n_bias_corrected": ps["bias_corrected"]["n_for_target"],
            "power_at_8_plug_in": ps["plug_in"]["power_at_8"],
            "method": "non-central F, lambda(N) = lambda_paper * N / 8, lambda_paper = F * df1 (plug-in) "
                      "or df1 * (F (df2 - 2) / df2 - 1) (bias-corrected); sphericity assumed"}


def analyze(data_dir: str | Path, ranks: Ranks, out: str | Path, exclude=(),
            exclude_late: int | None = None, allow_other_sets: bool = False) -> dict:
    """Compute everything and write OUT/results.json, report.md, report.html, CSVs, figures/.

    The files are written into a staging folder inside OUT and moved into place only when all
    of them are written (results.json last), so a full disk or another write error leaves no
    half-written report: AnalysisError (one line), OUT as it was. Returns the results dict
    (as written to results.json).
    """
    out = Path(out)
    results, tables = compute(data_dir, ranks, exclude, exclude_late, allow_other_sets)
    made = [p for p in (out, *out.parents) if not p.exists()]
    stage = None
    try:
        out.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".report-staging-", dir=out))
        write_report(results, tables, stage)
        _publish(stage, out)
    except OSError as exc:
        if stage is not None:
            shutil.rmtree(stage, ignore_errors=True)
        for d in made:                         # folders this run made, if still empty
            try:
                d.rmdir()
            except OSError:
                break
        kept = "nothing was written" if made else "the report there is unchanged"
        raise AnalysisError(f"--out {out}: cannot write the report ({exc.strerror or exc}"
                            f"{', ' + str(exc.filename) if exc.filename else ''}); {kept}. "
                            f"Free some space (or choose another --out) and run again") from None
    return results


def _publish(stage: Path, out: Path) -> None:
    """Move every file of ``stage`` into ``out`` (renames on one file system, which need no
    space), results.json last: a results.json beside the report means the report is whole."""
    files = sorted((p for p in stage.rglob("*") if p.is_file()),
                   key=lambda p: (p.name == "results.json", str(p)))
    (out / "results.json").unlink(missing_ok=True)
    for p in files:
        target = out / p.relative_to(stage)
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(p, target)
    shutil.rmtree(stage, ignore_errors=True)


def write_report(results: dict, tables: dict, out: Path) -> None:
    """Write results.json, report.md, report.html, the CSV tables and figures/ into ``out``."""
    if "task" in results:
        return write_task_report(results, tables, out)
    figdir = out / "figures"
    labels = results["factorial_design"]["labels"]
    scale = (results["grade_scale"]["min"], results["grade_scale"]["max"])
    figs = {
        "figure6": figures.figure6(results["condition_summary"], tables["anova_means"], figdir,
                                   labels=labels, grades=scale),
        "grades_by_team": figures.team_condition_figure(tables["team_condition"], figdir,
                                                        labels=labels, grades=scale),
        "grade_vs_skill": figures.skill_figure(tables["long"], results["correlation"], figdir,
                                               grades=scale),
    }
    if "factorial" in results:
        figs["interaction"] = figures.interaction_figure(results["factorial_design"],
                                                         results["condition_summary"],
                                                         tables["anova_means"], figdir)
    results["figures"] = {k: [str(p.relative_to(out)) for p in v] for k, v in figs.items()}
    m = tables["means"][["participant", "condition", "mean_grade", "n_trials", "included_in_anova"]]
    escape_text(m).to_csv(out / "condition_means.csv", index=False)   # text cells: OWASP
    keep = [c for c in tables["trials"].columns if c not in ("source_file",)]
    escape_text(tables["trials"][keep]).to_csv(out / "trials_clean.csv", index=False)
    pd.DataFrame(results["posthoc"]).to_csv(out / "posthoc.csv", index=False)
    escape_text(tables["team_condition"]).to_csv(out / "team_condition_means.csv", index=False)
    results["tables"] = ["condition_means.csv", "trials_clean.csv", "posthoc.csv",
                         "team_condition_means.csv"]
    write_json(out / "results.json", results)
    blocks = build_blocks(results, tables)
    (out / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
    (out / "report.html").write_text(render_html(blocks, out), encoding="utf-8")


# --- report content --------------------------------------------------------------------------

def _standings_table(ranks: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    head = ["rank", "team"]
    opt = [("games", "games"), ("wins", "W"), ("draws", "D"), ("losses", "L"), ("points", "points")]
    have = [(c, h) for c, h in opt if c in ranks.columns and ranks[c].notna().all()]
    goals = "goals_for" in ranks.columns and "goals_against" in ranks.columns and \
        ranks[["goals_for", "goals_against"]].notna().all().all()
    head += [h for _, h in have] + (["goals"] if goals else [])
    rows = []
    for r in ranks.itertuples():
        row = [str(r.rank), str(r.team)] + [f"{getattr(r, c):g}" for c, _ in have]
        if goals:
            row.append(f"{int(r.goals_for):02d}:{int(r.goals_against):02d}")
        rows.append(row)
    return head, rows


def build_blocks(res: dict, tables: dict) -> list[tuple]:
    a = res["anova"]
    ag = res["rank_agreement"]
    c = res["correlation"]
    rc = res["rm_corr"]
    paper = res["paper"]
    B: list[tuple] = []
    B.append(("h1", "Virtual RoboCup: skill ratings and animation detail — statistics report"))
    B.append(("p", f"Created {res['created']} from {res['inputs']['data_dir']} "
                   f"(ranks from {res['inputs']['ranks_source']})."))
    # Sample
    B.append(("h2", "Sample and data checks"))
    lines = [f"{res['n_participants_total']} participant(s) with {res['n_main_trials']} main trials "
             f"read; {res['n_practice_trials_dropped']} practice trials dropped.",
             f"ANOVA sample: N = {res['n_participants']} participant(s) with complete data "
             f"({res['design']['n_cells_expected']} sequence × level trials each, design from "
             f"{res['design']['expected_from']}): {', '.join(res['participants_anova'])}."]
    for p, why in res["participants_left_out"].items():
        lines.append(f"Left out of the ANOVA: {p} — {why}. (Its trials still enter the skill analyses.)")
    for p, why in res["participants_excluded"].items():
        lines.append(f"Excluded from every analysis: {p} — {why}.")
    for n in res["notes"]:
        if not n.startswith(("excluded on request", "left out of the ANOVA")):
            lines.append("Note: " + n)
    B.append(("ul", lines))
    if res.get("presentation"):
        B.extend(presentation_blocks(res["presentation"]))
    # Standings
    B.append(("h2", "Teams (the paper's Table 1)"))
    head, rows = _standings_table(tables["ranks"])
    B.append(("table", head, rows))
    B.append(("p", "Objective skill = number of teams + 1 − rank (the best team has the largest value)."))
    # ANOVA
    conds = res["design"]["conditions"]
    labels = res.get("factorial_design", {}).get("labels") or {}
    paper_design = conds == list(defaults.CONDITIONS)
    B.append(("h2", "Animation level: repeated-measures ANOVA" if paper_design else
              "Condition: one-way repeated-measures ANOVA"))
    B.append(("p", "Dependent variable: per participant and condition, the mean over that "
                   "condition's trials of the mean of the two teams' grades (the paper's analysis). "
                   f"One within factor with {len(conds)} levels ({', '.join(conds)}); sphericity "
                   "checked with Mauchly's test; the Greenhouse-Geisser correction is always reported."))
    sph = (f"Mauchly's test: W = {fmt_unit(a['mauchly_W'], 3)}, χ²({a['mauchly_df']}) = "
           f"{fmt(a['mauchly_chi2'])}, {fmt_p(a['mauchly_p'])}. Huynh-Feldt ε = "
           f"{fmt_unit(a['eps_hf'], 3)} (capped at 1 for the test), {fmt_p(a['p_hf'])}."
           if len(conds) > 2 else "With two levels sphericity holds by definition (ε = 1).")
    B.append(("p", f"**Result:** {apa_anova(a)}. {sph}"
                   + (f" Note: {a['sphericity_note']}." if a.get("sphericity_note") else "")))
    B.append(("table", ["effect", "SS", "df", "MS", "F", "p", "ε (GG)", "df (GG)", "p (GG)", "ηG²", "ηp²"],
              [["animation level" if paper_design else "condition", fmt(a["ss_effect"], 3),
                fmt_df(a["ddof1"]), fmt(a["ms_effect"], 3),
                fmt(a["F"]), fmt_pval(a["p_unc"]), fmt_unit(a["eps_gg"], 3),
                f"{fmt_df(a['ddof1_gg'])}, {fmt_df(a['ddof2_gg'])}", fmt_pval(a["p_gg"]),
                fmt_unit(a["ges"], 3), fmt_unit(a["pes"], 3)],
               ["error (participant × level)", fmt(a["ss_error"], 3), fmt_df(a["ddof2"]),
                fmt(a["ms_error"], 3), "", "", "", "", "", "", ""],
               ["participants", fmt(a["ss_subjects"], 3), fmt_df(a["ddof2"] / a["ddof1"]), "", "", "",
                "", "", "", "", ""]]))
    xc = res["anova_crosscheck"]
    B.append(("p", f"Cross-check: pingouin F = {a['F']:.10g}, statsmodels AnovaRM F = "
                   f"{xc['statsmodels_F']:.10g}, own sums of squares F = {xc['own_F']:.10g} "
                   f"(largest relative difference {xc['max_rel_diff_F']:.1e}). ηG² = generalised eta "
                   f"squared (Olejnik & Algina 2003), ηp² = partial eta squared."))
    B.append(("h3", "Condition means (over participants)"))
    rows = []
    for i, cn in enumerate(conds):
        s = res["condition_summary"][cn]
        rows.append([f"{i + 1} {cn}", labels.get(cn, cn), str(s["n"]), fmt(s["mean"]),
                     fmt(s["sd"]), fmt(s["sem"]), f"[{fmt(s['ci_low'])}, {fmt(s['ci_high'])}]"])
    B.append(("table", ["level", "animation" if paper_design else "condition", "n", "mean", "SD", "SEM",
                        "95 % CI"], rows))
    w = tables["means"].pivot(index="participant", columns="condition", values="mean_grade")
    nt = tables["means"].groupby("participant")["n_trials"].sum()
    inc = set(res["participants_anova"])
    rows = [[pid] + [fmt(w.loc[pid].get(cn)) if cn in w.columns else "n/a" for cn in conds]
            + [str(int(nt.get(pid, 0))), "yes" if pid in inc else "no"] for pid in w.index]
    B.append(("h3", "Per participant (the ANOVA's data; condition_means.csv in tidy form)"))
    B.append(("table", ["participant", *conds, "main trials", "in ANOVA"], rows))
    B.append(("fig", res["figures"]["figure6"][0],
              "Figure 6 (as in the paper): mean skill grade per animation level, error bars = SEM "
              "over participants; grey lines = individual participants."))
    B.append(("h3", "Post-hoc paired comparisons (Holm-corrected)"))
    rows = []
    for r in res["posthoc"]:
        rows.append([f"{r['a']} − {r['b']}", fmt(r["mean_diff"]), f"[{fmt(r['ci_low'])}, {fmt(r['ci_high'])}]",
                     f"t({fmt_df(r['dof'])}) = {fmt(r['t'])}", fmt_pval(r["p_unc"]), fmt_pval(r["p_holm"]),
                     fmt(r["d_z"]), fmt(r["hedges_g"]), "yes" if r["significant"] else "no"])
    B.append(("table", ["pair", "mean diff", "95 % CI", "t", "p", "p (Holm)", "d_z", "Hedges g_av",
                        f"p_Holm < {defaults.ALPHA}"], rows))
    B.append(("p", "d_z = mean difference / SD of the differences; Hedges g_av uses the average SD of "
                   "the two levels (pingouin). CIs of the differences are not adjusted for multiplicity."))
    B.extend(factorial_blocks(res))
    B.extend(bayes_blocks(res))
    B.extend(equivalence_blocks(res))
    B.extend(mixed_blocks(res))
    # Skill
    B.append(("h2", "Do observers see the teams' objective skill?"))
    B.append(("p", f"Every grade paired with its team's skill, as in the paper: r = {fmt_unit(c['r'])}, "
                   f"95 % CI [{fmt_unit(c['ci_low'])}, {fmt_unit(c['ci_high'])}], {fmt_p(c['p'])}, "
                   f"n = {c['n']} grades (Spearman ρ = {fmt_unit(c['spearman_rho'])}). These grades "
                   f"are not independent (two per trial, many per observer), so this p value is "
                   f"optimistic. The repeated-measures correlation, which respects that grades come "
                   f"from the same observers: r_rm({rc['dof']}) = {fmt_unit(rc['r'])}, 95 % CI "
                   f"[{fmt_unit(rc['ci_low'])}, {fmt_unit(rc['ci_high'])}], {fmt_p(rc['p'])}."))
    B.append(("p", f"In {pct(ag['higher_ranked_higher_grade'])} % of the {ag['n_trials']} main "
                   f"trials the higher-ranked team got the strictly higher grade (Wilson 95 % CI "
                   f"{pct(ag['higher_ci95'][0])}–{pct(ag['higher_ci95'][1])} %, treating trials "
                   f"as independent); ties in {pct(ag['ties'])} % ({ag['n_ties']} trials); the "
                   f"lower-ranked team higher in {pct(ag['lower_ranked_higher_grade'])} %. Among "
                   f"untied trials: {pct(ag['higher_among_untied'])} %. The forced choice named "
                   f"the higher-ranked team in {pct(ag['choice_agrees_with_rank'])} % of the trials; "
                   f"it agreed with the participant's own grades in "
                   f"{pct(ag['choice_agrees_with_grades'])} % of the untied trials."
                   + (f" {ag['n_same_rank_trials']} trials with two equally ranked teams are left out "
                      f"of these shares." if ag["n_same_rank_trials"] else "")))
    rows = [[p["participant"], str(p["n"]), pct(p['higher_ranked_higher_grade']),
             pct(p['ties']), pct(p['choice_agrees_with_rank'])]
            for p in ag["per_participant"]]
    B.append(("table", ["participant", "trials", "higher-ranked higher grade %", "ties %",
                        "choice = higher-ranked %"], rows))
    B.append(("fig", res["figures"]["grade_vs_skill"][0], "Every grade against its team's objective skill "
              "(jittered), black = mean per team."))
    B.append(("fig", res["figures"]["grades_by_team"][0], "Mean grade per team and animation level "
              "(per participant first, then mean ± SEM over participants)."))
    # Paper vs ours
    B.append(("h2", "The paper's published values beside ours"))
    B.append(("table", ["result", "paper (Hoffmann et al.)", "this data"], [
        ["observers", str(paper["n_participants"]), f"{res['n_participants']} (ANOVA), "
                                                      f"{res['n_participants_total']} (skill)"],
        ["higher-ranked team got the higher grade", f"{pct(paper['higher_ranked_higher_grade'])} %",
         f"{pct(ag['higher_ranked_higher_grade'])} % (ties {pct(ag['ties'])} %)"],
        ["correlation of grades with objective skill", f"r = {fmt_unit(paper['correlation_r'])}, "
                                                        f"p {paper['correlation_p']}",
         f"r = {fmt_unit(c['r'])}, {fmt_p(c['p'])}"],
        ["ANOVA, animation level", f"F({paper['anova_ddof1']}, {paper['anova_ddof2']}) = "
                                   f"{paper['anova_F']:.2f}, p = {fmt_unit(paper['anova_p'], 3)}",
         f"F({fmt_df(a['ddof1'])}, {fmt_df(a['ddof2'])}) = {a['F']:.2f}, {fmt_p(a['p_unc'])} "
         f"(GG {fmt_p(a['p_gg'])})"],
        ["post-hoc", str(paper["posthoc"]),
         "; ".join(f"{r['a']} vs {r['b']} {fmt_p(r['p_holm'])}" for r in res["posthoc"])],
    ]))
    pw = res["power_paper_effect"]
    B.append(("h2", "Planning: power for the paper's effect"))
    B.append(("p", f"Taking the paper's F(3, 21) = 3.28 (N = 8) as the true effect, the ANOVA has "
                   f"{pct(pw['power_at_8_plug_in'])} % power at N = 8 and needs N = {pw['n_plug_in']} "
                   f"observers for {pct(pw['target'])} % power (α = {pw['alpha']}); with the "
                   f"bias-corrected estimate of that effect (a significant result from a small sample "
                   f"overstates its effect) N = {pw['n_bias_corrected']}. Analytic (non-central F, "
                   f"sphericity assumed); `vrc power` gives the simulated curve, also for the "
                   f"Greenhouse-Geisser-corrected test."))
    B.append(("h2", "Files"))
    B.append(("ul", ["results.json — every number of this report (documented in docs/results.md)",
                     "condition_means.csv — tidy: participant × level means (the ANOVA's data), "
                     "n_trials, included_in_anova",
                     "trials_clean.csv — the main trials analysed, with ranks and skill",
                     "posthoc.csv, team_condition_means.csv",
                     "figures/ — " + ", ".join(p for v in res["figures"].values() for p in v)]))
    B.append(("p", "Software: " + ", ".join(f"{k} {v}" for k, v in res["software"].items()) + "."))
    return B


def factorial_summary(res: dict) -> str:
    """One line for the terminal: the factorial effects, or why there are none."""
    if "factorial" not in res:
        return f"factorial ANOVA: none ({res['factorial_design']['reason']})"
    return "factorial ANOVA: " + "; ".join(
        f"{eff} F({fmt_df(e['ddof1'])}, {fmt_df(e['ddof2'])}) = {e['F']:.2f}, {fmt_p(e['p_unc'])}, "
        f"ηG² = {fmt_unit(e['ges'], 3)}" for eff, e in res["factorial"].items())


def factorial_blocks(res: dict) -> list[tuple]:
    """The report's factorial section: the effects table and the interaction plot, or why the
    conditions get no factorial analysis."""
    fd = res.get("factorial_design")
    if fd is None:                     # results of an older version
        return []
    B: list[tuple] = [("h2", "Factorial repeated-measures ANOVA")]
    if "factorial" not in res:
        B.append(("p", f"No factorial analysis: {fd['reason']}. The one-way ANOVA above is the "
                       f"analysis of these conditions (features from {fd['features_from']})."))
        return B
    factors = fd["factors"]
    shape = " × ".join(f"{f} ({', '.join(lv)})" for f, lv in factors.items())
    alias = [f"{f} stands for {' and '.join(g)}, which change together in this study (their "
             f"effects cannot be told apart)" for f, g in fd["aliases"].items() if len(g) > 1]
    within = ", ".join(f'"{f}"' for f in factors)
    B.append(("p", f"The {len(fd['cells'])} conditions are a full crossing of {shape} (features from "
                   f"{fd['features_from']}): main effects and interactions, each tested on its own "
                   f"error term (participant × effect), as afex's aov_ez(..., within = "
                   f"c({within})) does. The Greenhouse-Geisser "
                   f"correction applies to effects with more than one df (ε = 1 otherwise)."
                   + (" " + "; ".join(alias) + "." if alias else "")))
    rows = []
    for eff, e in res["factorial"].items():
        gg = "" if e["ddof1"] == 1 else (f"ε = {fmt_unit(e['eps_gg'], 3)}, F({fmt_df(e['ddof1_gg'])}, "
                                         f"{fmt_df(e['ddof2_gg'])}), {fmt_p(e['p_gg'])}")
        mw = "—" if e["ddof1"] == 1 else (f"W = {fmt_unit(e.get('mauchly_W'), 3)}, "
                                          f"{fmt_p(e.get('mauchly_p'))}")
        rows.append([eff.replace(":", " × "), f"{fmt_df(e['ddof1'])}, {fmt_df(e['ddof2'])}", fmt(e["F"]),
                     fmt_pval(e["p_unc"]), gg or "—", mw, fmt_unit(e["ges"], 3), fmt_unit(e["pes"], 3)])
    B.append(("table", ["effect", "df", "F", "p", "Greenhouse-Geisser", "Mauchly's test", "ηG²", "ηp²"],
              rows))
    B.append(("p", "; ".join(f"{eff.replace(':', ' × ')}: F({fmt_df(e['ddof1'])}, {fmt_df(e['ddof2'])}) = "
                             f"{e['F']:.2f}, {fmt_p(e['p_unc'])}, ηG² = {fmt_unit(e['ges'], 3)}"
                             for eff, e in res["factorial"].items()) + "."))
    xc = res["factorial_crosscheck"]
    B.append(("p", f"Cross-check: own contrasts against statsmodels AnovaRM"
                   + (" and pingouin rm_anova" if xc["pingouin_F"] else "")
                   + f" (largest relative difference of F {xc['max_rel_diff_F']:.1e})."))
    if "interaction" in res.get("figures", {}):
        f0, f1 = list(factors)[:2]
        B.append(("fig", res["figures"]["interaction"][0],
                  f"Interaction plot: mean grade per level of {f0}, one line per level of {f1}"
                  + (", one panel per level combination of the other factors" if len(factors) > 2 else "")
                  + "; error bars = SEM over participants, faint lines = individual participants. "
                    "Parallel lines: no interaction."))
    return B


def _effect_words(eff: str) -> str:
    return "condition (one-way)" if eff == "condition" else eff.replace(":", " × ")


def bayes_blocks(res: dict) -> list[tuple]:
    """The Bayes factors: a sentence per effect and a table (none for results without them)."""
    from analysis.bayes import bayes_sentence, evidence_words

    if not res.get("bayes"):
        return []
    B: list[tuple] = [("h2", "Bayes factors: evidence for or against a difference")]
    B.append(("p", "A non-significant F cannot show that conditions do not differ; a Bayes factor "
                   "weighs the evidence both ways. Default JZS Bayes factors (Rouder et al. 2012) as "
                   "R's BayesFactor::anovaBF defines them: participants as a random factor "
                   "(rscaleRandom \"nuisance\" = 1), effects with rscaleFixed \"medium\" (r = 1/2); "
                   "the one-way test against the participant-only model, each factorial effect as the "
                   "full model against the full model without it. BF10 > 1 favours a difference, "
                   "BF01 = 1 / BF10 > 1 its absence (Jeffreys' categories as worded by Lee & "
                   "Wagenmakers 2013: anecdotal < 3 < moderate < 10 < strong < 30 < very strong < "
                   "100 < extreme). Computed by deterministic numerical integration; the error "
                   "column is its relative numerical error."))
    B.append(("ul", [f"{_effect_words(e)}: {bayes_sentence(e, b)}." for e, b in res["bayes"].items()]))
    B.append(("table", ["effect", "BF10", "BF01", "evidence", "error"],
              [[_effect_words(e), f"{b['bf10']:.4g}", f"{b['bf01']:.4g}",
                f"{evidence_words(b['bf10'])} for {'H1' if b['bf10'] >= 1 else 'H0'}",
                f"{b['error']:.1e}"] for e, b in res["bayes"].items()]))
    return B


def equivalence_blocks(res: dict) -> list[tuple]:
    """The TOST equivalence tests: the bound and one line per contrast."""
    eq = res.get("equivalence")
    if not eq:
        return []
    unit = "d_z (times each contrast's SD of differences)" if eq["unit"] == "dz" else "grade points"
    B: list[tuple] = [("h2", "Equivalence tests (TOST)")]
    n = res["n_participants"]
    crit = None
    if eq["unit"] == "dz":
        from scipy import stats as sps
        crit = float(sps.t.ppf(1 - eq["alpha"], n - 1)) / math.sqrt(n)   # smallest d_z that can pass
    B.append(("p", f"Two one-sided paired t-tests per contrast (α = {eq['alpha']} each; pingouin's tost, "
                   f"checked against statsmodels' ttost_paired): a contrast is shown equivalent to zero "
                   f"when its 90 % CI lies inside ±{eq['bound']:g} {unit} (from {eq['bound_from']}; "
                   f"set it with [analysis] equivalence_bound in the study file, docs/study.md). "
                   f"Main effects compare the participants' marginal means of a factor's levels."
                   + (f" With N = {n}, a bound in d_z below {crit:.2f} cannot be met by any data."
                      if crit is not None and eq["bound"] <= crit else "")
                   + (f" Note: {eq['note']}." if eq.get("note") else "")))
    lines = []
    for r in eq["contrasts"]:
        what = (f"{r['a']} − {r['b']}" if r["kind"] == "pair" else
                f"main effect {r['effect']} ({r['a']} − {r['b']})")
        if not np.isfinite(r.get("p") if r.get("p") is not None else math.nan):
            lines.append(f"{what}: {r.get('note', 'undefined')}.")
            continue
        lines.append(f"{what}: difference {fmt(r['mean_diff'])}, 90 % CI [{fmt(r['ci_low'])}, "
                     f"{fmt(r['ci_high'])}], bounds ±{fmt(r['bound'])} grade points "
                     f"(±{fmt(r['bound_dz'])} d_z): "
                     + (f"equivalent, {fmt_p(r['p'])}" if r["equivalent"] else
                        f"not shown equivalent, {fmt_p(r['p'])}")
                     + f" (t_lower({fmt_df(r['dof'])}) = {fmt(r['t_lower'])}, t_upper = {fmt(r['t_upper'])}).")
    B.append(("ul", lines))
    return B


def mixed_blocks(res: dict) -> list[tuple]:
    """The trial-level mixed model: fixed effects, variance components, the LRT (or one line why not)."""
    m = res.get("mixed")
    if not m:
        return []
    B: list[tuple] = [("h2", "Trial-level mixed model: participants and sequences as random factors")]
    if not m["fitted"]:
        B.append(("p", f"No mixed model: {m['reason']}."))
        return B
    ref = m["reference"]
    B.append(("p", f"The ANOVA averages over the sequences and so treats them as the only ones of "
                   f"interest; when the effects vary between stimuli that inflates false positives "
                   f"(Judd, Westfall & Kenny 2012). This model keeps every trial: grade_mean ~ "
                   f"condition + (1 | participant) + (1 | sequence), crossed random intercepts, "
                   f"condition in treatment coding against {ref}; {m['n_trials']} trials of "
                   f"{m['n_participants']} participants (the ANOVA's) and {m['n_sequences']} sequences. "
                   f"REML fit (statsmodels MixedLM; checked against lme4). Tests of the fixed effects "
                   f"are Wald z tests (normal approximation, no Satterthwaite or Kenward-Roger df: "
                   f"optimistic with few participants or sequences)."
                   + ("" if m.get("converged", True) else " Warning: the optimiser did not report convergence.")))
    z = "95 % CI"
    rows = []
    for name, f in m["fixed"].items():
        term = f"{name} (mean of {ref})" if name == "Intercept" else f"{name} − {ref}"
        rows.append([term, fmt(f["estimate"], 3), fmt(f["se"], 3), f"[{fmt(f['ci_low'])}, {fmt(f['ci_high'])}]",
                     fmt(f["z"]), fmt_pval(f["p"])])
    B.append(("table", ["term", "estimate", "SE", z, "z", "p"], rows))
    v = m["variances"]
    tot = sum(v.values())
    B.append(("table", ["random effect", "variance", "SD", "share of the variance"],
              [[k, fmt(x, 3), fmt(math.sqrt(x), 3), pct(x / tot) + " %"] for k, x in v.items()]))
    lrt = m["lrt"]
    sing = (f" The {' and '.join(m['singular'])} variance is estimated as zero (a singular fit): "
            f"that random factor adds nothing here." if m["singular"] else "")
    B.append(("p", f"Condition term, likelihood-ratio test of ML fits with and without it: "
                   f"χ²({lrt['df']}) = {fmt(lrt['chi2'])}, {fmt_p(lrt['p'])} (ANOVA: "
                   f"{fmt_p(res['anova']['p_unc'])}). The sequences account for "
                   f"{pct(v['sequence'] / tot)} % of the trial-level variance; a result that holds "
                   f"here generalises to other sequences like these, not only to the {m['n_sequences']} shown."
                   + sing))
    return B


def render_markdown(blocks: list[tuple]) -> str:
    out = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            out.append("#" * int(kind[1]) + " " + b[1])
        elif kind == "p":
            out.append(b[1])
        elif kind == "ul":
            out.append("\n".join(f"- {x}" for x in b[1]))
        elif kind == "table":
            head, rows = b[1], b[2]
            esc = lambda v: str(v).replace("|", "\\|")
            out.append("\n".join(["| " + " | ".join(esc(h) for h in head) + " |",
                                  "|" + "|".join("---" for _ in head) + "|"]
                                 + ["| " + " | ".join(esc(v) for v in r) + " |" for r in rows]))
        elif kind == "fig":
            svg = b[1][:-4] + ".svg"
            out.append(f"![{b[2]}]({b[1]})\n\n*{b[2]}* (SVG: [{svg}]({svg}))")
    return "\n\n".join(out) + "\n"


def _html_inline(s: str) -> str:
    s = html.escape(s)
    parts = s.split("**")
    return "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))


def render_html(blocks: list[tuple], out_dir: Path) -> str:
    body = []
    for b in blocks:
        kind = b[0]
        if kind in ("h1", "h2", "h3"):
            body.append(f"<{kind}>{html.escape(b[1])}</{kind}>")
        elif kind == "p":
            body.append(f"<p>{_html_inline(b[1])}</p>")
        elif kind == "ul":
            body.append("<ul>" + "".join(f"<li>{_html_inline(x)}</li>" for x in b[1]) + "</ul>")
        elif kind == "table":
            head, rows = b[1], b[2]
            body.append("<table><thead><tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in head)
                        + "</tr></thead><tbody>"
                        + "".join("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in r) + "</tr>"
                                  for r in rows) + "</tbody></table>")
        elif kind == "fig":
            data = base64.b64encode((out_dir / b[1]).read_bytes()).decode("ascii")
            svg = b[1][:-4] + ".svg"
            body.append(f'<figure><img alt="{html.escape(b[2])}" src="data:image/png;base64,{data}">'
                        f'<figcaption>{html.escape(b[2])} (<a href="{html.escape(svg)}">SVG</a>)'
                        f'</figcaption></figure>')
    style = ("body{font-family:sans-serif;max-width:60em;margin:2em auto;padding:0 1em;line-height:1.45}"
             "table{border-collapse:collapse;margin:1em 0;font-size:0.92em}"
             "th,td{border:1px solid #bbb;padding:0.25em 0.6em;text-align:left}"
             "th{background:#eef}figure{margin:1.5em 0}img{max-width:100%}"
             "figcaption{font-size:0.9em;color:#333}")
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            "<title>Virtual RoboCup statistics report</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


# --- detection and discrimination tasks (2ifc, yesno; analysis.tasks) -------------------------

def write_task_report(results: dict, tables: dict, out: Path) -> None:
    """A 2ifc / yesno study's results.json, report, tidy tables and psychometric figure."""
    from analysis.psychometric_figures import psychometric_figure

    figs = {}
    if results.get("psychometric"):
        kind = results["task"]["kind"]
        figs["psychometric"] = psychometric_figure(
            tables["task_trials"], results["psychometric"], out / "figures",
            x_label=_distance_label(results), y_label="proportion correct" if kind == "2ifc"
            else "proportion 'reduced'")
    results["figures"] = {k: [str(p.relative_to(out)) for p in v] for k, v in figs.items()}
    keep = [c for c in tables["trials"].columns if c not in ("source_file",)]
    escape_text(tables["trials"][keep]).to_csv(out / "trials_clean.csv", index=False)
    escape_text(tables["task_trials"]).to_csv(out / "task_trials.csv", index=False)
    results["tables"] = ["trials_clean.csv", "task_trials.csv"]
    if "sdt" in tables:
        escape_text(tables["sdt"]).to_csv(out / "sdt.csv", index=False)
        results["tables"].append("sdt.csv")
    if results.get("psychometric"):
        rows = [{"participant": p, "condition": c, **f}
                for p, cells in results["psychometric"].items() for c, f in cells.items()]
        escape_text(pd.DataFrame(rows)).to_csv(out / "psychometric.csv", index=False)
        results["tables"].append("psychometric.csv")
    write_json(out / "results.json", results)
    blocks = task_blocks(results)
    (out / "report.md").write_text(render_markdown(blocks), encoding="utf-8")
    (out / "report.html").write_text(render_html(blocks, out), encoding="utf-8")


def _axis(res: dict) -> tuple[str, float]:
    """(axis, reference level) of the study."""
    axis = (res.get("procedure") or {}).get("axis", "detail")
    return axis, float(res["task"].get("reference", 1.0))


def _distance_label(res: dict) -> str:
    axis, ref = _axis(res)
    return f"reference − level ({axis}, reference {ref:g})"


def _ci(lo, hi) -> str:
    """'0.28-0.41'; with a negative bound '-0.12 to 0.41' (a dash would read as a minus)."""
    return f"{fmt(lo)} to {fmt(hi)}" if lo < 0 or hi < 0 else f"{fmt(lo)}-{fmt(hi)}"


def _in_units(res: dict, value: float, lo=None, hi=None) -> str:
    """'0.34 (95 % CI 0.28-0.41) of full animation' / '5.2 (95 % CI ...) frames per second'."""
    axis, _ = _axis(res)
    ci = "" if lo is None or hi is None else f" (95 % CI {_ci(lo, hi)})"
    unit = "of full animation" if axis == "detail" else "frames per second"
    return f"{fmt(value)}{ci} {unit}"


def threshold_sentence(res: dict, participant: str, condition: str) -> str:
    """The plain-language sentence of one psychometric fit (docs/results.md)."""
    f = res["psychometric"][participant][condition]
    axis, ref = _axis(res)
    level = ref - f["threshold"] if axis == "detail" or ref >= f["threshold"] else None
    what = ("told the reduced clip from the reference in about 75 % of the trials"
            if res["task"]["kind"] == "2ifc" else
            "called a clip 'reduced' halfway between the false-alarm rate and 1 − lapse")
    at = f" (a clip at {axis} {fmt(level)} against the reference {ref:g})" if level is not None \
        else ""
    return (f"{participant}, condition {condition}: the {axis} threshold was "
            f"{_in_units(res, f['threshold'], f['ci_low'], f['ci_high'])} below the reference: "
            f"at that reduction{at} the observer {what} (slope {fmt(f['slope'])}, lapse "
            f"{fmt(f['lapse'], 3)}, {f['n_trials']} trials).")


def sdt_sentence(res: dict, participant: str, condition: str) -> str:
    """The plain-language sentence of one participant's signal detection."""
    s = res["sdt"][participant][condition]
    bias = ("no bias" if abs(s["c"]) < 0.1 else "a bias towards 'complete'" if s["c"] > 0
            else "a bias towards 'reduced'")
    return (f"{participant}, condition {condition}: {s['n_hits']} of {s['n_signal']} reduced "
            f"clips called reduced (hits {pct(s['hits'])} %), {s['n_false_alarms']} of "
            f"{s['n_noise']} complete clips called reduced (false alarms "
            f"{pct(s['false_alarms'])} %): d′ = {fmt(s['d_prime'])}, c = {fmt(s['c'])} "
            f"({bias}).")


def mean_ci_words(m: dict) -> str:
    ci = "" if m["ci_low"] is None else f" (95 % CI {_ci(m['ci_low'], m['ci_high'])})"
    return f"{fmt(m['mean'])}{ci}, N = {m['n']}"


def task_blocks(res: dict) -> list[tuple]:
    """The report of a 2ifc / yesno study: sample, signal detection, psychometric fits,
    staircases and QUEST+; a section per analysis the task has."""
    kind = res["task"]["kind"]
    proc = (res.get("procedure") or {}).get("kind", "")
    name = {"2ifc": "two-interval forced choice (2IFC)", "yesno": "yes/no detection"}[kind]
    B: list[tuple] = [("h1", f"Virtual RoboCup: {name} of animation detail — statistics report"),
                      ("p", f"Created {res['created']} from {res['inputs']['data_dir']}. Task "
                            f"{kind}, procedure {proc or 'none'} on the axis "
                            f"{_axis(res)[0]} (reference {_axis(res)[1]:g}).")]
    lines = [f"{res['n_participants']} participant(s) with {res['n_main_trials']} main trials; "
             f"{res['n_practice_trials_dropped']} practice trials dropped."]
    lines += [f"Excluded from every analysis: {p} — {why}."
              for p, why in res["participants_excluded"].items()]
    lines += ["Note: " + n for n in res["notes"] if not n.startswith("excluded on request")]
    B += [("h2", "Sample and data checks"), ("ul", lines)]
    if res.get("presentation"):
        B.extend(presentation_blocks(res["presentation"]))
    if res.get("sdt"):
        B.extend(_sdt_blocks(res))
    if res.get("psychometric"):
        B.extend(_psychometric_blocks(res))
    if res.get("staircase"):
        B.extend(_staircase_blocks(res))
    if res.get("quest_plus"):
        B.extend(_quest_plus_blocks(res))
    B += [("h2", "Software"), ("p", ", ".join(f"{k} {v}" for k, v in res["software"].items()))]
    return B


def _sdt_blocks(res: dict) -> list[tuple]:
    head = ["participant", "condition", "hits", "false alarms", "d′", "c"]
    rows = [[p, c, f"{s['n_hits']}/{s['n_signal']}", f"{s['n_false_alarms']}/{s['n_noise']}",
             fmt(s["d_prime"]), fmt(s["c"])] for p, cells in res["sdt"].items()
            for c, s in cells.items()]
    group = [f"Condition {c}: mean d′ = {mean_ci_words(g['d_prime'])}; mean c = "
             f"{mean_ci_words(g['c'])}; hits {pct(g['hits']['mean'])} %, false alarms "
             f"{pct(g['false_alarms']['mean'])} %." for c, g in res["sdt_group"].items()]
    return [("h2", "Signal detection: did the observers see the reduced detail?"),
            ("p", "A reduced clip (any level below the reference) is a signal trial, the answer "
                  "'reduced' a yes. d′ = z(H) − z(F) and c = −(z(H) + z(F)) / 2 with the "
                  "log-linear correction (Hautus, 1995); d′ = 0 means the observer could not "
                  "tell, c > 0 a tendency to answer 'complete'."),
            ("ul", [sdt_sentence(res, p, c) for p, cells in res["sdt"].items() for c in cells]),
            ("table", head, rows), ("h3", "Group"), ("ul", group)]


def _psychometric_blocks(res: dict) -> list[tuple]:
    fits = res["psychometric"]
    head = ["participant", "condition", "threshold", "95 % CI", "slope", "lapse", "trials"]
    rows = [[p, c, fmt(f["threshold"]), _ci(f["ci_low"], f["ci_high"]),
             fmt(f["slope"]), fmt(f["lapse"], 3), str(f["n_trials"])]
            for p, cells in fits.items() for c, f in cells.items()]
    axis, _ = _axis(res)
    group = [f"Condition {c}: the mean {axis} threshold was "
             f"{_in_units(res, g['mean'], g['ci_low'], g['ci_high'])} below the reference, "
             f"over N = {g['n']} participant(s)." for c, g in res["psychometric_group"].items()]
    B = [("h2", "Psychometric functions: how much detail must there be?"),
         ("p", "psignifit 4 fits of each participant's answers against the distance from the "
               "reference; the threshold is where the function is halfway between the guess "
               "rate and 1 − lapse (about 75 % correct in 2IFC), with its 95 % credible "
               "interval."),
         ("ul", [threshold_sentence(res, p, c) for p, cells in fits.items() for c in cells]),
         ("table", head, rows), ("h3", "Group"), ("ul", group)]
    for path in res.get("figures", {}).get("psychometric", [])[:1]:
        B.append(("fig", path, "Each participant's proportions (area ∝ trials) and fitted "
                               "function; right: the thresholds with 95 % CIs, bar = mean"))
    return B


def _staircase_blocks(res: dict) -> list[tuple]:
    lines = []
    for p, stairs in res["staircase"].items():
        for sid, s in stairs.items():
            mean = "no reversal yet" if s["reversal_mean"] is None else \
                f"the mean of the last {s['n_used']} of {s['n_reversals']} reversals was " \
                f"{_in_units(res, s['reversal_mean'])} below the reference"
            rec = "" if s["estimate_recorded"] is None else \
                f"; the session's running estimate {fmt(s['estimate_recorded'])}"
            lines.append(f"{p}, staircase {sid} ({s['n_trials']} trials): {mean}{rec}.")
    return [("h2", "Staircases"), ("p", "Reversals of each staircase's sequence of distances "
                                        "from the reference, from the rows."), ("ul", lines)]


def _quest_plus_blocks(res: dict) -> list[tuple]:
    lines = [f"{p}, condition {q['condition']}: the QUEST+ posterior estimate after "
             f"{q['n_trials']} trials was "
             + ("n/a" if q["estimate"] is None else _in_units(res, q["estimate"]))
             + " below the reference." for p, cells in res["quest_plus"].items()
             for q in cells.values()]
    return [("h2", "QUEST+"), ("p", "The posterior mean at psignifit's threshold, as the "
                                    "session wrote it on the last trial's row (estimate)."),
            ("ul", lines)]
