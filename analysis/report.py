"""The whole analysis of a data directory, written as results.json, report.md, report.html,
tidy CSV tables and figures (PNG + SVG).

:func:`analyze` is what ``vrc analyze`` runs: :func:`compute` gives results.json's content,
:func:`write_report` writes the folder. The report is composed once as blocks
(analysis.compose, analysis.compose_task), written as Markdown and rendered from that Markdown
to a self-contained HTML page (analysis.render_report), so the two never disagree; the numbers
are formatted by analysis.apa.
"""
from __future__ import annotations

import datetime as _dt
import os
import platform
import shutil
import tempfile
from importlib import metadata
from pathlib import Path

import pandas as pd

from analysis import defaults, figures
# the report's formatting, sections and renderers, importable from here as before
from analysis.apa import apa_anova, fmt, fmt_df, fmt_p, fmt_pval, fmt_unit, mean_ci_words, pct  # noqa: F401
from analysis.checks import check_completeness
from analysis.compose import (bayes_blocks, build_blocks, equivalence_blocks,  # noqa: F401
                              factorial_blocks, factorial_summary, mixed_blocks)
from analysis.compose_task import distance_label, sdt_sentence, task_blocks, threshold_sentence  # noqa: F401
from analysis.errors import AnalysisError
from analysis.load import Ranks, escape_text, load_trials
from analysis.render_report import render_html, render_markdown
from analysis.study import study_for_file
from analysis.presentation import presentation_quality
from analysis.skill import correlation, grades_long, rank_agreement, rm_correlation, team_condition_means
from analysis.stats import (FactorialDesign, condition_features, condition_summary, conditions_of,
                            detect_crossing, factorial_anova, participant_means, posthoc, rm_anova)
from formats.files import to_json_types, write_json

RESULTS_FORMAT = "vrc-analysis-results"
RESULTS_VERSION = 1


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
    comp, left_out, notes = _anova_sample(data_dir, data, ranks)
    complete = comp.complete
    all_means = participant_means(data.trials)
    all_means = all_means[all_means["n_trials"] > 0].copy()
    all_means["included_in_anova"] = all_means["participant"].isin(complete)
    means = participant_means(data.trials, complete)
    conds = conditions_of(means["condition"])
    anova = _anova_results(means, conds, data, ranks, complete)
    long = grades_long(data.trials)
    skill = _skill_results(data.trials, long)
    tc = team_condition_means(data.trials)
    results = {
        **_header(data_dir, ranks, data.files, psignifit=False),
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
        **anova,
        **skill,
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


def _header(data_dir, ranks: Ranks, files: list[dict], psignifit: bool) -> dict:
    """results.json's first keys: its format, when, the software and the inputs."""
    return {"format": RESULTS_FORMAT, "format_version": RESULTS_VERSION,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "software": _versions(psignifit=psignifit),
            "inputs": {"data_dir": str(data_dir), "ranks_source": ranks.source, "files": files}}


def _anova_sample(data_dir, data, ranks: Ranks):
    """(completeness, participants left out with why, notes) of a rating study: the ANOVA takes
    the participants with every sequence in every condition, and needs two of them."""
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
    return comp, left_out, notes


def _anova_results(means: pd.DataFrame, conds: list[str], data, ranks: Ranks,
                   complete: list[str]) -> dict:
    """results.json's ANOVA keys: the one-way ANOVA, the condition means, the post-hoc tests,
    the factorial ANOVA where the conditions' features cross two or more factors, and the
    reviewer's analyses (Bayes factors, equivalence, mixed model)."""
    anova = rm_anova(means)
    ph = posthoc(means)
    summ = condition_summary(means)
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
    return {
        "anova": {k: v for k, v in anova.items() if k != "crosscheck"},
        "anova_crosscheck": anova["crosscheck"],
        "condition_means": {c: summ[c]["mean"] for c in conds},
        "condition_summary": summ,
        "posthoc": ph,
        "posthoc_method": f"paired t-tests, Holm-corrected over the {len(ph)} pairs; d_z = mean diff / SD diff",
        "factorial_design": design.to_dict() | {"labels": condition_labels(conds, design)},
        **({"factorial": factorial, "factorial_crosscheck": fcheck} if factorial is not None else {}),
        **reviewer,
    }


def _skill_results(trials: pd.DataFrame, long: pd.DataFrame) -> dict:
    """results.json's skill keys: the grades' correlations with the teams' skill and how often
    the higher-ranked team got the higher grade."""
    corr = correlation(long)
    rmc = rm_correlation(long)
    agree = rank_agreement(trials)
    return {"correlation": corr, "rm_corr": rmc,
            "higher_ranked_higher_grade": agree["higher_ranked_higher_grade"],
            "ties": agree["ties"],
            "choice_agrees_with_rank": agree["choice_agrees_with_rank"],
            "rank_agreement": agree}

def compute_task(data_dir, data, ranks: Ranks, presentation: dict) -> tuple[dict, dict]:
    """(results, tables) of a 2ifc / yesno study (:mod:`analysis.tasks`); no ANOVA."""
    from analysis.load import task_trials
    from analysis.tasks import task_results

    tt = task_trials(data.trials)
    task_res, tables = task_results(tt, data.task, data.procedure, data.files)
    notes = list(data.notes)
    if data.excluded:
        notes.append("excluded on request: " + ", ".join(sorted(data.excluded)))
    for key, what in (("sdt_failed", "no signal detection"),
                      ("psychometric_failed", "no psychometric fit")):
        notes += [f"{what} for {p}, condition {c}: {why}"
                  for p, cells in (task_res.get(key) or {}).items() for c, why in cells.items()]
    results = {
        **_header(data_dir, ranks, data.files, psignifit=True),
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
    _write_report_text(build_blocks(results, tables), out)


# --- detection and discrimination tasks (2ifc, yesno; analysis.tasks) -------------------------

def write_task_report(results: dict, tables: dict, out: Path) -> None:
    """A 2ifc / yesno study's results.json, report, tidy tables and psychometric figure."""
    from analysis.psychometric_figures import psychometric_figure

    figs = {}
    if results.get("psychometric"):
        kind = results["task"]["kind"]
        figs["psychometric"] = psychometric_figure(
            tables["task_trials"], results["psychometric"], out / "figures",
            x_label=distance_label(results), y_label="proportion correct" if kind == "2ifc"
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
    _write_report_text(task_blocks(results), out)


def _write_report_text(blocks: list[tuple], out: Path) -> None:
    """report.md (the blocks as Markdown) and report.html (that Markdown rendered)."""
    markdown = render_markdown(blocks)
    (out / "report.md").write_text(markdown, encoding="utf-8")
    (out / "report.html").write_text(render_html(markdown, out), encoding="utf-8")
