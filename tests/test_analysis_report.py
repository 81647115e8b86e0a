"""The whole `vrc analyze` run: results.json keys, report.md/.html, CSVs, figures."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from analysis import defaults
from analysis.report import apa_anova, fmt_p, fmt_pval, fmt_unit
from vrc.cli import main

TEAMS = "team,rank,goals_for,goals_against\nSopra1,1,34,0\nSopra3,2,14,10\nSopra4,3,3,10\nKrislet,4,0,31\n"
REQUIRED = ["n_participants", "anova", "condition_means", "posthoc", "correlation", "rm_corr",
            "higher_ranked_higher_grade", "ties", "choice_agrees_with_rank"]
ANOVA = ["F", "ddof1", "ddof2", "p_unc", "eps_gg", "ddof1_gg", "ddof2_gg", "p_gg", "ges", "pes",
         "mauchly_W", "mauchly_p"]


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("rep")
    (d / "teams.csv").write_text(TEAMS)
    assert main(["simulate", str(d / "data"), "-n", "9", "--teams", str(d / "teams.csv"), "--seed", "4"]) == 0
    # one participant loses a trial: it must be named and left out of the ANOVA
    p = d / "data" / "sim04" / "trials.csv"
    t = pd.read_csv(p)
    t.drop(index=t.index[t["phase"] == "main"][7]).to_csv(p, index=False)
    assert main(["analyze", str(d / "data"), "--teams", str(d / "teams.csv"), "--out", str(d / "out"),
                 "--exclude", "sim09"]) == 0
    return d / "out"


def test_results_json(report):
    r = json.loads((report / "results.json").read_text())
    for k in REQUIRED:
        assert k in r, k
    for k in ANOVA:
        assert isinstance(r["anova"][k], float), k
    assert r["n_participants"] == 7 and r["n_participants_total"] == 8
    assert list(r["participants_left_out"]) == ["sim04"] and "47 of 48" in r["participants_left_out"]["sim04"]
    assert list(r["participants_excluded"]) == ["sim09"]
    assert set(r["condition_means"]) == set(defaults.CONDITIONS)
    assert len(r["posthoc"]) == 6 and all(x["p_holm"] >= x["p_unc"] for x in r["posthoc"])
    assert r["anova"]["ddof1_gg"] == pytest.approx(r["anova"]["eps_gg"] * 3)
    assert 0 < r["ties"] < 1 and 0.5 < r["higher_ranked_higher_grade"] < 1
    assert r["correlation"]["n"] == 2 * r["n_main_trials"] == 2 * (8 * 48 - 1)
    assert r["rm_corr"]["dof"] == r["correlation"]["n"] - 8 - 1
    assert r["paper"]["anova_F"] == 3.28
    assert r["grade_scale"] == {"min": 0.0, "max": 12.0}       # the paper's, by default
    assert r["anova_crosscheck"]["max_rel_diff_F"] < 1e-10


def test_tidy_csv(report):
    m = pd.read_csv(report / "condition_means.csv")
    assert list(m.columns) == ["participant", "condition", "mean_grade", "n_trials", "included_in_anova"]
    assert len(m) == 8 * 4
    assert not m.loc[m["participant"] == "sim04", "included_in_anova"].any()
    r = json.loads((report / "results.json").read_text())
    inc = m[m["included_in_anova"]].groupby("condition")["mean_grade"].mean()
    for c in defaults.CONDITIONS:
        assert inc[c] == pytest.approx(r["condition_means"][c])


def test_report_md_and_html(report):
    r = json.loads((report / "results.json").read_text())
    md = (report / "report.md").read_text()
    html = (report / "report.html").read_text()
    sentence = apa_anova(r["anova"])
    for text in (md, html):
        assert "Greenhouse-Geisser ε" in text and "ηG²" in text and "ηp²" in text
        assert "75.1 %" in text and "r = .51" in text and "F(3, 21) = 3.28, p = .041" in text
        assert "sim04" in text and "Sopra1" in text and "34:00" in text   # standings like Table 1
    assert sentence in md
    assert html.count("data:image/png;base64,") == 4
    for stem in ("figure6", "grades_by_team", "grade_vs_skill", "interaction"):
        assert (report / "figures" / f"{stem}.png").read_bytes()[:4] == b"\x89PNG"
        assert b"<svg" in (report / "figures" / f"{stem}.svg").read_bytes()[:1000]
        assert f"figures/{stem}.png" in md


def test_cli_user_errors_are_one_line(tmp_path, capsys):
    (tmp_path / "teams.csv").write_text(TEAMS)
    assert main(["simulate", str(tmp_path / "d"), "-n", "2", "--teams", str(tmp_path / "teams.csv")]) == 0
    p = tmp_path / "d" / "sim01" / "trials.csv"
    t = pd.read_csv(p)
    t.loc[15, "grade_a"] = 14
    t.to_csv(p, index=False)
    capsys.readouterr()
    rc = main(["analyze", str(tmp_path / "d"), "--teams", str(tmp_path / "teams.csv"), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and f"{p}, line 17: grade_a = '14'" in err
    # a single complete participant cannot make an ANOVA: a clear error, not a traceback
    t.loc[15, "grade_a"] = 4
    t.to_csv(p, index=False)
    rc = main(["analyze", str(tmp_path / "d"), "--teams", str(tmp_path / "teams.csv"), "--out",
               str(tmp_path / "o"), "--exclude", "sim02"])
    assert rc == 2 and "at least 2 participants" in capsys.readouterr().err


def test_apa_formatting():
    assert fmt_p(0.0412) == "p = .041" and fmt_p(0.0004) == "p < .001" and fmt_p(0.5) == "p = .500"
    assert fmt_pval(0.0004) == "< .001" and fmt_pval(0.041) == ".041"
    assert fmt_unit(0.514) == ".51" and fmt_unit(-0.514) == "-.51" and fmt_unit(1.0) == "1.00"
    s = apa_anova({"ddof1": 3.0, "ddof2": 21.0, "F": 3.28, "p_unc": 0.041, "eps_gg": 0.7123,
                   "ddof1_gg": 2.1369, "ddof2_gg": 14.958, "p_gg": 0.0612, "ges": 0.0512, "pes": 0.319})
    assert s == ("F(3, 21) = 3.28, p = .041; Greenhouse-Geisser ε = .712, F(2.14, 14.96), p = .061; "
                 "ηG² = .051, ηp² = .319")


def test_power_note(report):
    from analysis.power import analytic_power
    from analysis.simulate import ObserverModel, paper_effect

    pw = json.loads((report / "results.json").read_text())["power_paper_effect"]
    m, n = ObserverModel(), pw["n_plug_in"]
    e = paper_effect(m)
    assert analytic_power(n - 1, e, m, 12) < 0.8 <= analytic_power(n, e, m, 12)
    assert pw["n_bias_corrected"] > n
    assert f"needs N = {n} observers" in (report / "report.md").read_text()


def _stimulus_set(d):
    d.mkdir()
    names = ["Sopra1", "Sopra3", "Sopra4", "Krislet"]
    teams = [{"team": t, "rank": i + 1, "games": 3, "wins": 3 - i, "draws": 0, "losses": i,
              "goals_for": 10 - 3 * i, "goals_against": 2 * i, "points": 3 * (3 - i)} for i, t in enumerate(names)]
    seqs, k = [], 0
    for att in names:
        for dfd in names:
            if att != dfd:
                k += 1
                seqs.append({"sequence_id": f"s{k:02d}", "log": "g01.rcg.gz", "start_cycle": 100 * k,
                             "end_cycle": 100 * k + 200, "attacker": att, "defender": dfd,
                             "attacker_side": "l", "attacker_rank": names.index(att) + 1,
                             "defender_rank": names.index(dfd) + 1, "ends_in_goal": k % 2 == 0,
                             "goal_cycle": -1, "ball_progress_m": 30.0})
    (d / "manifest.json").write_text(json.dumps({"format": "vrc-stimulus-set", "format_version": 1,
                                                 "teams": teams, "sequences": seqs, "clips": []}))
    return d


def test_analyze_with_stimulus_set_uses_its_design(tmp_path, capsys):
    s = _stimulus_set(tmp_path / "set")
    assert main(["simulate", str(tmp_path / "d"), "-n", "4", "--stimuli", str(s)]) == 0
    for p in (tmp_path / "d").glob("*/trials.csv"):      # nobody saw s03
        t = pd.read_csv(p)
        t[t["sequence_id"] != "s03"].to_csv(p, index=False)
    # without the manifest the design is what was seen: everyone is complete (44 trials)
    (tmp_path / "teams.csv").write_text("team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n")
    assert main(["analyze", str(tmp_path / "d"), "--teams", str(tmp_path / "teams.csv"), "--out", str(tmp_path / "o1")]) == 0
    r = json.loads((tmp_path / "o1" / "results.json").read_text())
    assert r["n_participants"] == 4 and r["design"]["n_cells_expected"] == 44
    # with the manifest every participant lacks s03: no complete participant, a clear error
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "d"), "--stimuli", str(s), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert "at least 2 participants" in err and "missing s03/none" in err
    # a complete data set with the manifest: standings with W/D/L, points and goals
    assert main(["simulate", str(tmp_path / "d2"), "-n", "3", "--stimuli", str(s)]) == 0
    assert main(["analyze", str(tmp_path / "d2"), "--stimuli", str(s), "--out", str(tmp_path / "o3")]) == 0
    md = (tmp_path / "o3" / "report.md").read_text()
    assert "| rank | team | games | W | D | L | points | goals |" in md and "| 1 | Sopra1 | 3 | 3 | 0 | 0 | 9 | 10:00 |" in md


# --- the factorial analysis follows the study's features --------------------------------------

def _conds(**cam):
    """The paper's four conditions with a camera per condition (the features of a study)."""
    return [{"name": c, **defaults.CONDITION_FEATURES[c], "camera": cam.get(c, "corner")}
            for c in defaults.CONDITIONS]


def _sessions_with_study(tmp_path, conditions):
    (tmp_path / "teams.csv").write_text(TEAMS)
    d = tmp_path / "d"
    assert main(["simulate", str(d), "-n", "3", "--teams", str(tmp_path / "teams.csv"), "--seed", "2"]) == 0
    for sp in d.glob("*/session.json"):
        s = json.loads(sp.read_text())
        s["study"] = {"name": "t", "conditions": conditions}
        sp.write_text(json.dumps(s))
    return d


def test_no_full_crossing_gets_no_factorial_and_says_why(tmp_path):
    d = _sessions_with_study(tmp_path, _conds(both="top"))
    assert main(["analyze", str(d), "--teams", str(tmp_path / "teams.csv"), "--out", str(tmp_path / "o")]) == 0
    r = json.loads((tmp_path / "o" / "results.json").read_text())
    assert "factorial" not in r and "interaction" not in r["figures"]
    fd = r["factorial_design"]
    assert not fd["crossed"] and fd["features_from"].endswith("session.json")
    assert "run (2) x kick (2) x camera (2) would need 8 conditions" in fd["reason"]
    md = (tmp_path / "o" / "report.md").read_text()
    assert "## Factorial repeated-measures ANOVA" in md and f"No factorial analysis: {fd['reason']}" in md
    assert r["anova"]["ddof1"] == 3            # the one-way ANOVA is unchanged


def test_features_that_change_together_make_one_factor_in_the_report(tmp_path):
    # "2D top vs 3D corner view" x "no animation vs both": run and kick change together
    conds = [{"name": c, "run": c in ("run", "both"), "kick": c in ("run", "both"),
              "camera": "top" if c in ("none", "run") else "corner"} for c in defaults.CONDITIONS]
    d = _sessions_with_study(tmp_path, conds)
    assert main(["analyze", str(d), "--teams", str(tmp_path / "teams.csv"), "--out", str(tmp_path / "o")]) == 0
    r = json.loads((tmp_path / "o" / "results.json").read_text())
    assert list(r["factorial"]) == ["run+kick", "camera", "run+kick:camera"]
    assert r["factorial_design"]["labels"]["kick"] == "run+kick off, camera corner"
    for e in r["factorial"].values():
        assert e["ddof1"] == 1 and e["ddof2"] == 2 and set(e) >= {"F", "p_unc", "ges", "pes"}
    md = (tmp_path / "o" / "report.md").read_text()
    assert "run+kick stands for run and kick" in md and "figures/interaction.png" in md
    # sessions whose studies make different designs of the same conditions: one-way ANOVA only
    sp = d / "sim02" / "session.json"
    s = json.loads(sp.read_text())
    s["study"]["conditions"][0]["camera"] = "broadcast"
    sp.write_text(json.dumps(s))
    assert main(["analyze", str(d), "--teams", str(tmp_path / "teams.csv"), "--out", str(tmp_path / "o2")]) == 0
    r = json.loads((tmp_path / "o2" / "results.json").read_text())
    assert "factorial" not in r and "different designs" in r["factorial_design"]["reason"]
    assert "sim02" in r["factorial_design"]["reason"] and r["anova"]["ddof1"] == 3


def test_manifest_study_gives_the_features(tmp_path):
    s = _stimulus_set(tmp_path / "set")
    m = json.loads((s / "manifest.json").read_text())
    m["settings"] = {"study": {"conditions": _conds(both="top")}, "conditions": list(defaults.CONDITIONS)}
    (s / "manifest.json").write_text(json.dumps(m))
    assert main(["simulate", str(tmp_path / "d"), "-n", "2", "--stimuli", str(s)]) == 0
    for sp in (tmp_path / "d").glob("*/session.json"):      # sessions of before study files
        sp.write_text(json.dumps({k: v for k, v in json.loads(sp.read_text()).items() if k != "study"}))
    assert main(["analyze", str(tmp_path / "d"), "--stimuli", str(s), "--out", str(tmp_path / "o")]) == 0
    fd = json.loads((tmp_path / "o" / "results.json").read_text())["factorial_design"]
    assert not fd["crossed"] and "settings.study" in fd["features_from"]


@pytest.mark.parametrize("conds, factorial", [
    # 3 conditions (one factor, fps): the one-way ANOVA with df 2 only
    ([{"name": f"fps{f}", "run": True, "kick": True, "fps": f} for f in (7, 12, 20)], None),
    # 2 conditions: the paired comparison
    ([{"name": "still", "run": False, "kick": False}, {"name": "moving", "run": True, "kick": True}], None),
    # 2 x 3 (running x fps): the factorial ANOVA with GG-corrected df for fps and the interaction
    ([{"name": f"{'r' if r else 's'}{f}", "run": r, "kick": False, "fps": f}
      for r in (False, True) for f in (7, 12, 20)], ["run", "fps", "run:fps"]),
])
def test_any_number_of_conditions_from_the_study(tmp_path, conds, factorial):
    from analysis.load import read_teams_csv
    from analysis.report import analyze
    from analysis.simulate import simulate_sessions

    (tmp_path / "teams.csv").write_text(TEAMS)
    ranks = read_teams_csv(tmp_path / "teams.csv")
    simulate_sessions(tmp_path / "d", 4, ranks, seed=5, study={"name": "t", "conditions": conds})
    r = analyze(tmp_path / "d", ranks, tmp_path / "o")
    k, names = len(conds), [c["name"] for c in conds]
    assert r["design"]["conditions"] == names and list(r["condition_means"]) == names
    assert (r["anova"]["ddof1"], r["anova"]["ddof2"]) == (k - 1, 3 * (k - 1))
    assert len(r["posthoc"]) == k * (k - 1) // 2
    md = (tmp_path / "o" / "report.md").read_text()
    assert f"One within factor with {k} levels" in md
    if factorial is None:
        assert "factorial" not in r and f"No factorial analysis: {r['factorial_design']['reason']}" in md
        assert "interaction" not in r["figures"]
    else:
        assert list(r["factorial"]) == factorial
        assert r["factorial"]["fps"]["ddof1"] == 2 and r["factorial"]["fps"]["eps_gg"] <= 1
        assert (tmp_path / "o" / "figures" / "interaction.png").read_bytes()[:4] == b"\x89PNG"


def test_figures_follow_the_studys_grade_scale(tmp_path):
    """A study graded 1-7: results.json says so, and the figures' axes span 1-7, not 0-12."""
    from analysis.load import read_teams_csv
    from analysis.report import analyze
    from analysis.simulate import simulate_sessions

    (tmp_path / "teams.csv").write_text(TEAMS)
    ranks = read_teams_csv(tmp_path / "teams.csv")
    study = {"name": "likert", "conditions": [{"name": "still", "run": False, "kick": False},
                                              {"name": "moving", "run": True, "kick": True}],
             "session": {"grade_min": 1, "grade_max": 7}}
    simulate_sessions(tmp_path / "d", 4, ranks, seed=6, study=study)
    r = analyze(tmp_path / "d", ranks, tmp_path / "o")
    assert r["grade_scale"] == {"min": 1.0, "max": 7.0}
    figs = tmp_path / "o" / "figures"
    # matplotlib writes each text of an SVG as a comment beside its glyphs
    assert "mean skill grade (1-7), ± SEM" in (figs / "figure6.svg").read_text()
    team = (figs / "grades_by_team.svg").read_text()
    assert "mean grade (1-7), ± SEM" in team and "0-12" not in team
    skill = (figs / "grade_vs_skill.svg").read_text()
    assert "grade (1-7)" in skill and "<!-- 12 -->" not in skill and "<!-- 7 -->" in skill


def test_cli_prints_the_reviewer_analyses(tmp_path, capsys):
    """`vrc analyze` says in the terminal what the report adds for a reviewer: a Bayes factor
    per effect, the equivalence tests and the mixed model's condition test."""
    (tmp_path / "teams.csv").write_text(TEAMS)
    assert main(["simulate", str(tmp_path / "d"), "-n", "4", "--teams", str(tmp_path / "teams.csv"),
                 "--seed", "2"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(tmp_path / "d"), "--teams", str(tmp_path / "teams.csv"), "--out",
                 str(tmp_path / "o")]) == 0
    out = capsys.readouterr().out
    r = json.loads((tmp_path / "o" / "results.json").read_text())
    line = next(x for x in out.splitlines() if x.startswith("Bayes factors: "))
    assert all(f"{e}: " in line for e in r["bayes"]) and ("BF10 = " in line or "BF01 = " in line)
    assert f"of {len(r['equivalence']['contrasts'])} contrasts shown equivalent" in out
    assert "mixed model" in out
