"""The report of a rating study, composed once as blocks (analysis.render_report writes them
as Markdown and renders that to HTML): a function per section, each reading results.json's
keys (docs/results.md) and, for the per-participant tables, the analysis' tables."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from analysis import defaults
from analysis.apa import apa_anova, fmt, fmt_df, fmt_p, fmt_pval, fmt_unit, pct
from analysis.presentation import presentation_blocks


def build_blocks(res: dict, tables: dict) -> list[tuple]:
    """The report of a rating study, section by section: the sample, the teams, the one-way
    ANOVA with its means and post-hoc tests, the factorial ANOVA, the Bayes factors, the
    equivalence tests, the mixed model, the skill analyses, the paper's values beside ours,
    the power for the paper's effect, and the files."""
    return [*_sample_blocks(res), *_standings_blocks(tables), *_anova_blocks(res),
            *_means_blocks(res, tables), *_posthoc_blocks(res), *factorial_blocks(res),
            *bayes_blocks(res), *equivalence_blocks(res), *mixed_blocks(res),
            *_skill_blocks(res), *_paper_blocks(res), *_power_and_files_blocks(res)]


def _paper_design(res: dict) -> bool:
    """Are the conditions the paper's four animation levels?"""
    return res["design"]["conditions"] == list(defaults.CONDITIONS)


def _sample_blocks(res: dict) -> list[tuple]:
    """The title, the sample (who was read, analysed, left out, excluded; the notes) and the
    presentation's quality."""
    B: list[tuple] = [
        ("h1", "Virtual RoboCup: skill ratings and animation detail — statistics report"),
        ("p", f"Created {res['created']} from {res['inputs']['data_dir']} "
              f"(ranks from {res['inputs']['ranks_source']})."),
        ("h2", "Sample and data checks")]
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
    return B


def _standings_blocks(tables: dict) -> list[tuple]:
    """The teams' standings, as the paper's Table 1."""
    head, rows = _standings_table(tables["ranks"])
    return [("h2", "Teams (the paper's Table 1)"), ("table", head, rows),
            ("p", "Objective skill = number of teams + 1 − rank (the best team has the largest value).")]


def _anova_blocks(res: dict) -> list[tuple]:
    """The one-way repeated-measures ANOVA: the method, the APA sentence with sphericity, the
    table and the cross-check of its F."""
    a = res["anova"]
    conds = res["design"]["conditions"]
    paper_design = _paper_design(res)
    B: list[tuple] = [("h2", "Animation level: repeated-measures ANOVA" if paper_design else
                       "Condition: one-way repeated-measures ANOVA")]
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
    return B


def _means_blocks(res: dict, tables: dict) -> list[tuple]:
    """The condition means over participants, each participant's means and Figure 6."""
    conds = res["design"]["conditions"]
    labels = res.get("factorial_design", {}).get("labels") or {}
    rows = []
    for i, cn in enumerate(conds):
        s = res["condition_summary"][cn]
        rows.append([f"{i + 1} {cn}", labels.get(cn, cn), str(s["n"]), fmt(s["mean"]),
                     fmt(s["sd"]), fmt(s["sem"]), f"[{fmt(s['ci_low'])}, {fmt(s['ci_high'])}]"])
    B: list[tuple] = [("h3", "Condition means (over participants)"),
                      ("table", ["level", "animation" if _paper_design(res) else "condition", "n",
                                 "mean", "SD", "SEM", "95 % CI"], rows)]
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
    return B


def _posthoc_blocks(res: dict) -> list[tuple]:
    """The Holm-corrected paired comparisons."""
    rows = []
    for r in res["posthoc"]:
        rows.append([f"{r['a']} − {r['b']}", fmt(r["mean_diff"]), f"[{fmt(r['ci_low'])}, {fmt(r['ci_high'])}]",
                     f"t({fmt_df(r['dof'])}) = {fmt(r['t'])}", fmt_pval(r["p_unc"]), fmt_pval(r["p_holm"]),
                     fmt(r["d_z"]), fmt(r["hedges_g"]), "yes" if r["significant"] else "no"])
    return [("h3", "Post-hoc paired comparisons (Holm-corrected)"),
            ("table", ["pair", "mean diff", "95 % CI", "t", "p", "p (Holm)", "d_z", "Hedges g_av",
                       f"p_Holm < {defaults.ALPHA}"], rows),
            ("p", "d_z = mean difference / SD of the differences; Hedges g_av uses the average SD of "
                  "the two levels (pingouin). CIs of the differences are not adjusted for multiplicity.")]


def _skill_blocks(res: dict) -> list[tuple]:
    """Do the grades follow the teams' objective skill: the correlations, the higher-ranked
    team's share of higher grades (overall and per participant) and the two figures."""
    ag, c, rc = res["rank_agreement"], res["correlation"], res["rm_corr"]
    B: list[tuple] = [("h2", "Do observers see the teams' objective skill?")]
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
    return B


def _paper_blocks(res: dict) -> list[tuple]:
    """The paper's published values beside this data's."""
    a, ag, c, paper = res["anova"], res["rank_agreement"], res["correlation"], res["paper"]
    return [("h2", "The paper's published values beside ours"),
            ("table", ["result", "paper (Hoffmann et al.)", "this data"], [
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
            ])]


def _power_and_files_blocks(res: dict) -> list[tuple]:
    """The power for the paper's effect, the report's files and the software."""
    pw = res["power_paper_effect"]
    return [
        ("h2", "Planning: power for the paper's effect"),
        ("p", f"Taking the paper's F(3, 21) = 3.28 (N = 8) as the true effect, the ANOVA has "
              f"{pct(pw['power_at_8_plug_in'])} % power at N = 8 and needs N = {pw['n_plug_in']} "
              f"observers for {pct(pw['target'])} % power (α = {pw['alpha']}); with the "
              f"bias-corrected estimate of that effect (a significant result from a small sample "
              f"overstates its effect) N = {pw['n_bias_corrected']}. Analytic (non-central F, "
              f"sphericity assumed); `vrc power` gives the simulated curve, also for the "
              f"Greenhouse-Geisser-corrected test."),
        ("h2", "Files"),
        ("ul", ["results.json — every number of this report (documented in docs/results.md)",
                "condition_means.csv — tidy: participant × level means (the ANOVA's data), "
                "n_trials, included_in_anova",
                "trials_clean.csv — the main trials analysed, with ranks and skill",
                "posthoc.csv, team_condition_means.csv",
                "figures/ — " + ", ".join(p for v in res["figures"].values() for p in v)]),
        ("p", "Software: " + ", ".join(f"{k} {v}" for k, v in res["software"].items()) + ".")]


def _standings_table(ranks: pd.DataFrame) -> tuple[list[str], list[list[str]]]:
    """The standings' head and rows: rank, team, and the games, results, points and goals
    where every team has them."""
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
    """An effect's name in the text: 'condition (one-way)', 'run × kick'."""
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
