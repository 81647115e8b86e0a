"""`vrc analyze` on 2ifc and yes/no studies (issue 23, item 6): trials.csv files with the
procedures' columns (docs/trials.md) from seeded simulated observers (analysis/simulate.py), and
from the procedures' recorded histories (tests/fixtures/procedures: what the real StairHandler
and QUEST+ chose); signal detection, psignifit fits, staircases, QUEST+, the report's sentences."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.errors import AnalysisError
from analysis.load import read_ranks
from analysis.report import analyze, sdt_sentence, threshold_sentence
from analysis.simulate import task_rows, write_task_session
from analysis.tasks import reversals
from vrc.cli import main

TEAMS = "team,rank\nSopra1,1\nSopra3,2\nSopra4,3\nKrislet,4\n"
STUDIES = Path(__file__).resolve().parents[1] / "studies"
FIXTURES = Path(__file__).resolve().parent / "fixtures" / "procedures"
STUDY_2IFC = """[study]
name = "detail-2ifc-constant"
[[conditions]]
name = "corner"
run = true
kick = true
[task]
kind = "2ifc"
reference = 1.0
[procedure]
kind = "constant"
axis = "detail"
levels = [0.0, 0.2, 0.4, 0.6, 0.8]
repeats = 2
"""
TRUE = {"sim01": 0.2, "sim02": 0.35}       # the simulated observers' thresholds
OBSERVERS = [f"weibull:threshold={t},slope=3,lapse=0.02" for t in TRUE.values()]
PSY_KEYS = ("threshold", "ci_low", "ci_high", "slope", "lapse", "n_trials")
SDT_KEYS = ("hits", "false_alarms", "d_prime", "c")


def _teams(d: Path) -> Path:
    (d / "teams.csv").write_text(TEAMS)
    return d / "teams.csv"


def _simulate_and_analyze(d: Path, study: Path, observers, seed: int) -> dict:
    teams = _teams(d)
    assert main(["simulate", str(d / "data"), "-n", str(len(observers)), "--teams", str(teams),
                 "--study", str(study), "--observer", *observers, "--seed", str(seed)]) == 0
    assert main(["analyze", str(d / "data"), "--teams", str(teams), "--out", str(d / "out")]) == 0
    return json.loads((d / "out" / "results.json").read_text())


@pytest.fixture(scope="module")
def twoifc(tmp_path_factory):
    d = tmp_path_factory.mktemp("twoifc")
    (d / "study.toml").write_text(STUDY_2IFC)
    return d / "out", _simulate_and_analyze(d, d / "study.toml", OBSERVERS, seed=0)


@pytest.fixture(scope="module")
def yesno(tmp_path_factory):
    d = tmp_path_factory.mktemp("yesno")
    return d / "out", _simulate_and_analyze(d, STUDIES / "detail_yesno.toml", OBSERVERS, seed=0)


def test_2ifc_end_to_end_writes_the_psychometric_keys(twoifc):
    out, r = twoifc
    assert r["task"]["kind"] == "2ifc" and r["procedure"]["kind"] == "constant"
    assert "anova" not in r and "sdt" not in r
    assert set(r["psychometric"]) == set(TRUE)
    for p in TRUE:
        f = r["psychometric"][p]["corner"]
        for k in PSY_KEYS:
            assert isinstance(f[k], (int, float)), k
        assert f["n_trials"] == 12 * 5 * 2 and f["ci_low"] < f["threshold"] < f["ci_high"]
    g = r["psychometric_group"]["corner"]
    assert g["n"] == 2 and g["mean"] == pytest.approx(
        np.mean([r["psychometric"][p]["corner"]["threshold"] for p in TRUE]))
    assert (out / "figures" / "psychometric.png").stat().st_size > 10_000
    assert (out / "figures" / "psychometric.svg").is_file()
    t = pd.read_csv(out / "task_trials.csv")
    assert len(t) == 240 and set(t["response"]) == {0, 1} and "correct" in t.columns
    assert {"psychometric.csv", "task_trials.csv"} <= set(r["tables"])


def test_2ifc_parameter_recovery_seeded(twoifc):
    """The seeded case (seed 0): each observer's 95 % interval covers its true threshold."""
    out, r = twoifc
    for p, true in TRUE.items():
        f = r["psychometric"][p]["corner"]
        assert f["ci_low"] <= true <= f["ci_high"], (p, f)
        assert f["true_threshold"] == true          # from vrc simulate's session.json
        assert (f"{p}, condition corner: true {true:.2f}, recovered {f['threshold']:.2f} (95 % "
                f"CI {f['ci_low']:.2f}-{f['ci_high']:.2f}): covered.") in \
            (out / "report.md").read_text()
    assert r["psychometric_recovery"] == {"n": 2, "covered": 2}


def test_2ifc_report_sentences(twoifc):
    out, r = twoifc
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    for p in TRUE:
        f = r["psychometric"][p]["corner"]
        s = threshold_sentence(r, p, "corner")
        assert (f"the detail threshold was {f['threshold']:.2f} (95 % CI {f['ci_low']:.2f}-"
                f"{f['ci_high']:.2f}) of full animation") in s
        assert s in md
    assert "Psychometric functions" in md and "data:image/png;base64" in html


def test_yesno_end_to_end_writes_sdt_and_psychometric(yesno):
    out, r = yesno
    assert r["task"]["kind"] == "yesno"
    t = pd.read_csv(out / "task_trials.csv")
    for p in TRUE:
        s = r["sdt"][p]["corner"]
        for k in SDT_KEYS:
            assert isinstance(s[k], float), k
        # counts straight from the rows: signal = a clip below the reference 1.0
        mine = t[t["participant"] == p]
        sig = mine["intensity"] < 1.0
        assert (s["n_signal"], s["n_noise"]) == (96, 24)
        assert s["n_hits"] == int(mine.loc[sig, "response"].sum())
        assert s["n_false_alarms"] == int(mine.loc[~sig, "response"].sum())
        assert sdt_sentence(r, p, "corner") in (out / "report.md").read_text()
        for k in PSY_KEYS:                      # four reduced levels: a psychometric fit too
            assert k in r["psychometric"][p]["corner"]
        assert r["psychometric"][p]["corner"]["experiment"] == "yesno"
        # the guess rate is the false-alarm rate on the reference trials, as in sdt
        assert r["psychometric"][p]["corner"]["guess"] == s["false_alarms"]
        assert r["psychometric"][p]["corner"]["guess_from"] == "false_alarms"
    g = r["sdt_group"]["corner"]["d_prime"]
    assert g["n"] == 2 and g["ci_low"] < g["mean"] < g["ci_high"]


# -- hand-made counts: the d' and c of tests/test_analysis_sdt.py's hand computation ---------
HAND = {"h1": ((10, 10, 0, 10), 3.381243, 0.0),          # 100 % hits, 0 % false alarms
        "h2": ((6, 8, 3, 12), 1.204597, 0.012843)}


def _hand_study():
    return {"name": "hand", "conditions": [{"name": "corner", "run": True, "kick": True}],
            "task": {"kind": "yesno", "reference": 1.0},
            "procedure": {"kind": "constant", "axis": "detail", "levels": [0.5, 1.0],
                          "repeats": 1}}


def _hand_sessions(d: Path, ranks) -> None:
    seqs = [f"s{i:02d}" for i in range(1, 13)]
    rng = np.random.default_rng(3)
    for pid, ((h, ns, fa, nn), _, _) in HAND.items():
        cells = [(0.5, i < h) for i in range(ns)] + [(1.0, i < fa) for i in range(nn)]
        order = rng.permutation(len(cells))
        picks = [{"condition": "corner", "sequence_id": seqs[j % 12], "level": cells[i][0],
                  "stair_id": "corner", "test_interval": None, "estimate": None}
                 for j, i in enumerate(order)]
        resp = [int(cells[i][1]) for i in order]
        write_task_session(d, pid, _hand_study(), task_rows(pid, _hand_study(), picks, resp,
                                                            ranks, rng, practice=1))


def test_yesno_d_prime_and_c_equal_the_hand_computation(tmp_path):
    ranks = read_ranks(teams=_teams(tmp_path))
    _hand_sessions(tmp_path / "data", ranks)
    r = analyze(tmp_path / "data", ranks, tmp_path / "out")
    for pid, ((h, ns, fa, nn), d, c) in HAND.items():
        s = r["sdt"][pid]["corner"]
        assert (s["n_hits"], s["n_signal"], s["n_false_alarms"], s["n_noise"]) == (h, ns, fa, nn)
        assert s["hits"] == h / ns and s["false_alarms"] == fa / nn
        assert s["d_prime"] == pytest.approx(d, abs=1e-6) and s["c"] == pytest.approx(c, abs=1e-6)
    assert "psychometric" not in r          # one reduced level: no psychometric function
    assert r["n_practice_trials_dropped"] == 2


# -- staircases and QUEST+: the procedures' recorded histories as trials.csv --------------------
def _history_session(d: Path, name: str, ranks) -> dict:
    h = json.loads((FIXTURES / f"{name}.json").read_text())
    rows = task_rows(h["participant"], h["study"], h["trials"], h["responses"], ranks,
                     np.random.default_rng(0))
    write_task_session(d, h["participant"], h["study"], rows)
    return h


def test_staircase_reversals_and_quest_plus_estimate(tmp_path):
    ranks = read_ranks(teams=_teams(tmp_path))
    sc = _history_session(tmp_path / "sc", "staircase", ranks)
    r = analyze(tmp_path / "sc", ranks, tmp_path / "out_sc")
    s = r["staircase"][sc["participant"]]["corner"]
    dist = [round(1.0 - t["level"], 10) for t in sc["trials"]]
    assert s["n_trials"] == len(sc["trials"]) and s["n_reversals"] >= 2
    assert s["reversals"] == [dist[i] for i in reversals(dist)]
    assert s["reversal_mean"] == pytest.approx(np.mean(s["reversals"][-6:]))
    assert s["estimate_recorded"] == pytest.approx(sc["trials"][-1]["estimate"])
    assert "staircase corner" in (tmp_path / "out_sc" / "report.md").read_text()
    qp = _history_session(tmp_path / "qp", "quest_plus", ranks)
    r = analyze(tmp_path / "qp", ranks, tmp_path / "out_qp")
    q = r["quest_plus"][qp["participant"]]["corner"]
    assert q["n_trials"] == 60 and q["estimate"] == pytest.approx(qp["trials"][-1]["estimate"])
    assert "QUEST+ posterior estimate after 60 trials" in (tmp_path / "out_qp" / "report.md").read_text()
    assert r["psychometric"][qp["participant"]]["corner"]["n_trials"] == 60


def test_adaptive_yesno_without_reference_trials_names_the_missing_sdt(tmp_path):
    """QUEST+ on yes/no may never show the reference: no d' there (named), fits still."""
    ranks = read_ranks(teams=_teams(tmp_path))
    h = _history_session(tmp_path / "d", "quest_plus_yesno", ranks)
    r = analyze(tmp_path / "d", ranks, tmp_path / "out")
    pid = h["participant"]
    assert "sdt" not in r and set(r["sdt_failed"][pid]) == {"corner", "top"}
    assert "signal detection needs both" in r["sdt_failed"][pid]["top"]
    assert any(n.startswith(f"no signal detection for {pid}, condition corner") for n in r["notes"])
    assert set(r["psychometric"][pid]) == {"corner", "top"}
    assert r["quest_plus"][pid]["top"]["estimate"] == pytest.approx(
        [t for t in h["trials"] if t["stair_id"] == "top"][-1]["estimate"])


def test_reversals_of_a_hand_sequence():
    #           down down  up   up  flat down  up
    seq = [0.8, 0.6, 0.4, 0.5, 0.6, 0.6, 0.5, 0.6]
    assert reversals(seq) == [2, 5, 6]         # 0.4 (down -> up), 0.6 (up -> down, after the
    #                                            flat step), 0.5 (down -> up)
    assert reversals([0.5, 0.5, 0.5]) == [] and reversals([]) == []


def test_a_bad_response_is_one_line_naming_file_and_line(tmp_path):
    ranks = read_ranks(teams=_teams(tmp_path))
    _hand_sessions(tmp_path / "data", ranks)
    p = tmp_path / "data" / "h1" / "trials.csv"
    t = pd.read_csv(p, dtype=str, keep_default_na=False)
    t.loc[3, "response"] = "yes"
    t.to_csv(p, index=False)
    with pytest.raises(AnalysisError, match=r"h1/trials.csv, line 5: response = 'yes'; "
                                            r"expected 1 or 0"):
        analyze(tmp_path / "data", ranks, tmp_path / "out")
    t.drop(columns=["response"]).to_csv(p, index=False)
    with pytest.raises(AnalysisError, match="missing column.*response"):
        analyze(tmp_path / "data", ranks, tmp_path / "out")


def test_simulate_runs_the_sessions_procedures_and_analyze_refuses_a_mix_of_tasks(tmp_path):
    """vrc simulate on a QUEST+ study: the session's own procedure, answered trial by trial
    (the rows replay through experiment.procedures.rebuild: the trials a lab session with
    these answers shows); the analysis names each observer's true threshold."""
    from experiment.procedures import rebuild
    teams = _teams(tmp_path)
    assert main(["simulate", str(tmp_path / "q"), "-n", "2", "--teams", str(teams), "--study",
                 str(STUDIES / "detail_threshold_2ifc.toml"), "--observer", *OBSERVERS,
                 "--seed", "4"]) == 0
    for p, true in TRUE.items():
        info = json.loads((tmp_path / "q" / p / "session.json").read_text())
        assert info["observer_model"]["threshold"] == true
        rows = pd.read_csv(tmp_path / "q" / p / "trials.csv", dtype=str,
                           keep_default_na=False).to_dict("records")
        main_rows = [r for r in rows if r["phase"] == "main"]
        assert len(main_rows) == 60 and {r["procedure"] for r in main_rows} == {"quest_plus"}
        proc = rebuild(info["study"], [f"s{i:02d}" for i in range(1, 13)], 4, p, rows)
        assert proc.next_trial() is None            # all 60 replayed, none refused
        assert float(main_rows[-1]["estimate"]) == pytest.approx(proc.estimate("corner"))
    r = analyze(tmp_path / "q", read_ranks(teams=teams), tmp_path / "out_q")
    assert {p: r["psychometric"][p]["corner"]["true_threshold"] for p in TRUE} == TRUE
    assert r["psychometric_recovery"]["n"] == 2
    ranks = read_ranks(teams=teams)
    _hand_sessions(tmp_path / "data", ranks)
    assert main(["simulate", str(tmp_path / "data"), "-n", "1", "--teams", str(teams),
                 "--prefix", "rate"]) == 0
    with pytest.raises(AnalysisError, match="a yesno study, but .* was a rating study|a rating "
                                            "study, but .* was a yesno study"):
        analyze(tmp_path / "data", ranks, tmp_path / "out")
