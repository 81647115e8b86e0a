"""Procedures of 2ifc and yesno studies (experiment.procedures) and their study keys
(formats.tasks): parsing and refusals, the constant method's plan, resume equivalence
of every procedure against an uninterrupted run with the same simulated answers, the level
check, and the recorded histories the online twin's port will be tested against
(tests/fixtures/procedures/; rewrite them with VRC_REGEN_FIXTURES=1).
"""
from __future__ import annotations

import csv
import json
import os
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from experiment.errors import SessionError
from experiment.procedures import (COLUMNS, Weibull, WeibullObserver, check_levels,
                                   make_procedure, parse_observer, procedure_of, question,
                                   rebuild, task_of)
from stimuli.errors import StimuliError
from stimuli.stimset.study import load_study, loads_study, study_toml

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "procedures"
SEQS = [f"s{i:02d}" for i in range(1, 13)]
LEVELS = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]

HEAD = """\
[study]
name = "t"
[sequences]
cycles = 20
[[conditions]]
name = "corner"
run = true
kick = true
"""


def _study(text: str) -> dict:
    return loads_study(HEAD + text, "t.toml").to_dict()


def _two_conditions(study: dict) -> dict:
    study = json.loads(json.dumps(study))
    study["conditions"].append(dict(study["conditions"][0], name="top", camera="top"))
    return study


STUDIES = {
    "constant_2ifc": lambda: _two_conditions(_study(
        '[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.0, 0.5, 0.8, 1.0]\n'
        "repeats = 2\n")),
    "constant_yesno": lambda: load_study(ROOT / "studies" / "detail_yesno.toml").to_dict(),
    "staircase": lambda: _study(
        '[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\nlevels = %s\ntrials = 30\n'
        "max_trials = 40\n" % LEVELS),
    "staircase_interleaved": lambda: _two_conditions(_study(
        '[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\nlevels = %s\ntrials = 24\n'
        'stairs = 2\nn_down = 2\nstep_unit = "value"\nstep_sizes = [0.3, 0.1]\nreversals = 3\n'
        % LEVELS)),
    "staircase_fps": lambda: _study(
        '[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\naxis = "fps"\n'
        "levels = [4, 5, 7, 10, 14, 20]\ntrials = 24\nstep_sizes = 1\nstart = 5\n"
        "bounds = [5, 20]\n"),
    "quest_plus": lambda: load_study(ROOT / "studies" / "detail_threshold_2ifc.toml").to_dict(),
    "quest_plus_yesno": lambda: _two_conditions(_study(
        '[task]\nkind = "yesno"\n[procedure]\nkind = "quest_plus"\nlevels = [0.0, 0.2, 0.4, '
        "0.6, 0.8, 1.0]\ntrials = 20\nslopes = [2.0, 4.0]\nlapses = [0.0, 0.04]\n"
        "threshold_prior = [%s]\n" % ", ".join(["1.0"] * 10 + ["2.0"] * 10))),
}


def _run(study: dict, participant: str, observer_seed: int, stop: int | None = None,
         proc=None):
    """Run a procedure with a seeded Weibull observer; the rows written and the picks."""
    kind = task_of(study)["kind"]
    obs = WeibullObserver(Weibull(0.35, 3.0, 0.02, 0.5 if kind == "2ifc" else 0.05), observer_seed)
    proc = proc or make_procedure(study, SEQS, 1234, participant)
    rows, picks = [], []
    while (stop is None or len(rows) < stop) and (pick := proc.next_trial()) is not None:
        r = obs.respond(pick.distance)
        proc.add_response(r)
        picks.append(pick)
        rows.append({"trial": str(len(rows) + 1), "phase": "main", "condition": pick.condition,
                     "sequence_id": pick.sequence_id, **proc.row_fields(pick, r)})
    return proc, rows, picks, obs


def _csv_roundtrip(rows: list[dict], path: Path) -> list[dict]:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def _key(p):
    return (p.condition, p.sequence_id, p.level, p.stair_id, p.test_interval)


# ---------------------------------------------------------------------------------------
# Study keys
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["detail_threshold_2ifc", "detail_yesno"])
def test_example_studies_parse_and_round_trip(name):
    study = load_study(ROOT / "studies" / f"{name}.toml")
    assert len(study.conditions) == 1                       # one condition is enough here
    again = loads_study(study_toml(study), "again.toml")
    assert again.to_dict() == study.to_dict()
    d = study.to_dict()
    # the experiment's defaults agree with the parser's resolved tables
    assert task_of(d) == d["task"] and procedure_of(d) == d["procedure"]


def test_example_2ifc_is_quest_plus_over_11_levels_60_trials():
    d = load_study(ROOT / "studies" / "detail_threshold_2ifc.toml").to_dict()
    assert d["task"]["kind"] == "2ifc" and d["procedure"]["kind"] == "quest_plus"
    assert d["procedure"]["levels"] == LEVELS and d["procedure"]["trials"] == 60
    assert make_procedure(d, SEQS, 1, "P01").planned == (60, 60)


@pytest.mark.parametrize("text", [
    '[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.2, 0.6]\n',
    '[task]\nkind = "yesno"\n[procedure]\nkind = "staircase"\nlevels = [0.2, 0.6, 1.0]\n',
    '[task]\nkind = "2ifc"\n[procedure]\nkind = "quest_plus"\nlevels = [0.2, 0.6]\n',
    '[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\naxis = "fps"\nlevels = [5, 10, 20]\n',
])
def test_minimal_tables_resolve_alike_in_stimuli_and_experiment(text):
    d = _study(text)
    raw = {"name": "t", "conditions": d["conditions"],
           "task": {"kind": d["task"]["kind"]},
           "procedure": {k: d["procedure"][k] for k in ("kind", "axis", "levels")}}
    assert task_of(raw) == d["task"]
    assert procedure_of(raw) == d["procedure"]


def test_the_paper_study_keeps_its_dict():
    d = load_study(ROOT / "studies" / "paper.toml").to_dict()
    assert "task" not in d and "procedure" not in d
    assert task_of(d) == {"kind": "rating"} and procedure_of(d) is None


def test_a_rating_task_still_needs_two_conditions():
    with pytest.raises(StimuliError, match=r"expected at least 2"):
        loads_study(HEAD, "t.toml")


@pytest.mark.parametrize("text, where", [
    ('[task]\nkind = "4ifc"\n', r"t\.toml: \[task\] kind = '4ifc': expected \"rating\""),
    ('[task]\nkind = "2ifc"\n', r"\[task\] kind = '2ifc': no \[procedure\]"),
    ('[task]\nkind = "rating"\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.0]\n',
     r"\[procedure\] kind = 'constant': the rating task has no procedure"),
    ('[task]\nkind = "2ifc"\nblank_ms = -5\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.0]\n',
     r"\[task\] blank_ms = -5: expected milliseconds"),
    ('[task]\nkind = "2ifc"\nquestion = {fr = "?"}\n[procedure]\nkind = "constant"\n'
     'levels = [0.0, 1.0]\n', r"\[task\] question\.fr = '\?': expected a language"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.5]\n',
     r"\[procedure\] levels = \[0\.0, 1\.5\]: expected numbers 0 \.\.\. 1 \(level 1\.5\)"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.5, 0.5]\n',
     r"expected each level once"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.0]\ntrials = 9\n',
     r"\[procedure\] unknown key 'trials' for kind = 'constant'"),
    ('[task]\nkind = "2ifc"\nreference = 0.5\n[procedure]\nkind = "staircase"\n'
     "levels = [0.0, 1.0]\n", r"expected levels on one side of the reference 0\.5"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\nlevels = [0.0, 1.0]\n'
     "step_sizes = [1.5]\n", r"\[procedure\] step_sizes = \[1\.5\]: expected a positive step"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\nlevels = [0.0, 1.0]\n'
     "start = 0.3\n", r"\[procedure\] start = 0\.3: expected one of the levels 0, 1"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "quest_plus"\nlevels = [0.0, 1.0]\n'
     "slopes = [2.0, 3.0]\nslope_prior = [1.0]\n",
     r"\[procedure\] slope_prior = \[1\.0\]: expected 2 weights"),
    ('[task]\nkind = "2ifc"\n[procedure]\nkind = "quest_plus"\naxis = "fps"\n'
     "levels = [5.5, 10]\n", r"expected whole numbers 1 \.\.\. 60"),
])
def test_refusals_are_one_line_naming_file_and_key(text, where):
    with pytest.raises(StimuliError, match=where) as exc:
        _study(text)
    assert "\n" not in str(exc.value) and str(exc.value).startswith("t.toml: ")


def test_question_defaults_and_study_text():
    d = _study('[task]\nkind = "yesno"\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.0]\n')
    t = task_of(d)
    assert question(t, "en") == "Was the animation complete or reduced?"
    assert question(t, "de").startswith("War die Animation")
    d = _study('[task]\nkind = "2ifc"\nquestion = "Which one?"\n[procedure]\nkind = "constant"\n'
               "levels = [0.0, 1.0]\n")
    assert question(task_of(d), "de") == "Which one?" and task_of(d)["blank_ms"] == 500
    d = _study('[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.0, 1.0]\n')
    assert question(task_of(d), "en") == "In which clip did the players move more naturally?"


# ---------------------------------------------------------------------------------------
# The constant method
# ---------------------------------------------------------------------------------------
def test_constant_method_shows_every_level_repeats_times_per_sequence_and_condition():
    study = STUDIES["constant_2ifc"]()
    proc, rows, picks, _ = _run(study, "P01", 5)
    assert len(picks) == 2 * 12 * 4 * 2 == proc.planned[0]
    counts = Counter((p.condition, p.sequence_id, p.level) for p in picks)
    assert set(counts.values()) == {2} and len(counts) == 2 * 12 * 4
    assert {p.test_interval for p in picks} == {1, 2}
    assert all(set(COLUMNS) <= set(r) for r in rows)
    again = [_key(p) for p in _run(study, "P01", 99)[2]]     # other answers: the same order
    assert again == [_key(p) for p in picks]
    other = [_key(p) for p in _run(study, "P02", 5)[2]]
    assert other != again                                     # another ID, another order
    assert sorted(k[:4] for k in other) == sorted(k[:4] for k in again)


# ---------------------------------------------------------------------------------------
# Resume: rebuilt from the rows, the next trials are the uninterrupted run's
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", list(STUDIES))
def test_rebuild_continues_exactly_like_an_uninterrupted_run(name, tmp_path):
    study = STUDIES[name]()
    full = _run(study, "P07", 3)[2]
    assert len(full) >= 20
    for k in (1, 7, len(full) // 2, len(full) - 1):
        _, rows, _, obs = _run(study, "P07", 3, stop=k)      # the session dies after k trials
        rows = _csv_roundtrip(rows, tmp_path / f"{name}_{k}.csv")
        proc = rebuild(study, SEQS, 1234, "P07", [{"procedure": "", "phase": "practice"}] + rows)
        assert proc.done == k
        rest = []
        while (pick := proc.next_trial()) is not None:
            assert proc.next_trial() is pick                  # the same until answered
            proc.add_response(obs.respond(pick.distance))
            rest.append(pick)
        assert [_key(p) for p in rest] == [_key(p) for p in full[k:]], f"k = {k}"


def test_rebuild_refuses_rows_of_another_participant(tmp_path):
    study = STUDIES["staircase"]()
    rows = _csv_roundtrip(_run(study, "P01", 3, stop=12)[1], tmp_path / "t.csv")
    with pytest.raises(SessionError, match=r"^trials.csv trial \d+: .* expected the rows of this "
                                           r"study, experiment seed and participant$"):
        rebuild(study, SEQS, 1234, "P02", rows)


def test_fps_levels_are_whole_frame_rates():
    study = STUDIES["staircase_fps"]()
    assert task_of(study)["reference"] == 20 and study["task"]["reference"] == 20
    proc, rows, picks, _ = _run(study, "P01", 2)
    assert rows[0]["intensity"] == "5" and rows[0]["distance"] == "15"
    assert {p.level for p in picks} <= {5, 7, 10, 14, 20}          # 4 is outside the bounds
    with pytest.raises(StimuliError, match=r"start = 4: expected start levels within bounds"):
        _study('[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\naxis = "fps"\n'
               "levels = [4, 5, 20]\nstart = 4\nbounds = [5, 20]\n")


def test_adaptive_runs_end_and_estimate_near_the_true_threshold():
    # 1-up/3-down targets 79.4 %: d = 0.35 * (ln(1 / (1 - 0.6125)) / ln 2) ** (1 / 3) = 0.389
    study = _study('[task]\nkind = "2ifc"\n[procedure]\nkind = "staircase"\nlevels = %s\n'
                   "trials = 150\nreversals = 12\nestimate_reversals = 10\n" % LEVELS)
    proc, rows, picks, _ = _run(study, "P03", 11)
    assert 150 <= len(picks) <= 300
    assert abs(proc.estimate("corner") - 0.389) < 0.15
    proc, rows, picks, _ = _run(STUDIES["quest_plus"](), "P03", 11)
    assert len(picks) == 60 and rows[-1]["estimate"]
    assert abs(float(rows[-1]["estimate"]) - 0.35) < 0.15


def test_quest_plus_takes_the_study_prior():
    study = STUDIES["quest_plus"]()
    weights = [0.0] * 20
    weights[5] = 1.0                                         # all mass at threshold 0.3
    study["procedure"]["threshold_prior"] = weights
    proc = make_procedure(study, SEQS, 1, "P01")
    post = proc.posterior("corner")["threshold"]
    assert post[5] == pytest.approx(1.0) and sum(post) == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------
# The level check and the observer
# ---------------------------------------------------------------------------------------
def test_check_levels_refuses_a_set_without_the_levels():
    study = STUDIES["quest_plus"]()
    check_levels(study, LEVELS)
    check_levels(study, {"corner": LEVELS + [0.05]})
    with pytest.raises(SessionError, match=r"^set: condition corner has no clips at detail = "
                                           r"0\.7 \(and 1 more\), which the \[procedure\] can "
                                           r"ask for; it holds 0, 0\.1, .*--study\)$"):
        check_levels(study, [x for x in LEVELS if x not in (0.7, 0.9)], where="set")
    study = _study('[task]\nkind = "2ifc"\n[procedure]\nkind = "constant"\nlevels = [0.0, 0.5]\n')
    with pytest.raises(SessionError, match=r"detail = 1\b"):     # the 2ifc reference clip
        check_levels(study, [0.0, 0.5])


def test_observer_spec_and_function():
    w = parse_observer("weibull:threshold=0.35,slope=3,lapse=0.02")
    assert w == Weibull(0.35, 3.0, 0.02, 0.5)
    assert w.p(0.0) == 0.5 and w.p(0.35) == pytest.approx(0.5 + 0.98 / 2 - 0.25)
    assert parse_observer("weibull:threshold=0.2,slope=2", task="yesno").guess == 0.0
    for bad in ("probit:threshold=1", "weibull:threshold=0,slope=3", "weibull:thresh=1,slope=2",
                "weibull:threshold=0.3,slope=3,lapse=0.7"):
        with pytest.raises(SessionError, match=r"^--observer .*: "):
            parse_observer(bad)
    obs = WeibullObserver(w, 1)
    share = np.mean([obs.respond(0.35) for _ in range(4000)])
    assert abs(share - w.p(0.35)) < 0.03


# ---------------------------------------------------------------------------------------
# Recorded histories for the online twin's port
# ---------------------------------------------------------------------------------------
FIXTURE_RUNS = [("constant_yesno", "P01"), ("staircase", "P01"), ("staircase_interleaved", "sim01"),
                ("quest_plus", "P01"), ("quest_plus_yesno", "x")]


def _history(name: str, participant: str) -> dict:
    study = STUDIES[name]()
    proc, rows, picks, _ = _run(study, participant, 21)
    out = {"name": name, "study": study, "experiment_seed": 1234, "participant": participant,
           "sequences": SEQS, "responses": [int(r["response"]) for r in rows],
           "trials": [{"condition": p.condition, "sequence_id": p.sequence_id, "level": p.level,
                       "stair_id": p.stair_id, "test_interval": p.test_interval,
                       "estimate": None if r["estimate"] == "" else float(r["estimate"])}
                      for p, r in zip(picks, rows)]}
    if proc.kind == "quest_plus":
        out["posterior"] = {sid: proc.posterior(sid) for sid in proc.handler}
    return out


@pytest.mark.parametrize("name, participant", FIXTURE_RUNS)
def test_recorded_histories_are_what_python_chooses(name, participant):
    path = FIXTURES / f"{name}.json"
    now = _history(name, participant)
    if os.environ.get("VRC_REGEN_FIXTURES"):
        FIXTURES.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(now, indent=1) + "\n", encoding="utf-8")
    rec = json.loads(path.read_text(encoding="utf-8"))
    assert rec["responses"] == now["responses"]
    assert [{k: v for k, v in t.items() if k != "estimate"} for t in rec["trials"]] == \
        [{k: v for k, v in t.items() if k != "estimate"} for t in now["trials"]]
    for a, b in zip(rec["trials"], now["trials"]):
        assert (a["estimate"] is None) == (b["estimate"] is None)
        if a["estimate"] is not None:
            assert a["estimate"] == pytest.approx(b["estimate"], rel=1e-9)
    # the recorded answers alone reproduce the choices (what a port is given)
    proc = make_procedure(rec["study"], rec["sequences"], rec["experiment_seed"], participant)
    for t, r in zip(rec["trials"], rec["responses"]):
        pick = proc.next_trial()
        assert (pick.condition, pick.sequence_id, pick.level, pick.stair_id,
                pick.test_interval) == tuple(t[k] for k in ("condition", "sequence_id", "level",
                                                            "stair_id", "test_interval"))
        proc.add_response(r)
    assert proc.next_trial() is None


@pytest.mark.parametrize("name", ["quest_plus", "quest_plus_yesno"])
def test_quest_plus_next_level_is_questplus_own_choice(name):
    from questplus.qp import QuestPlus as LibraryQuestPlus

    from experiment.procedures.quest_plus import FastQuestPlusWeibull, next_intensity
    study = STUDIES[name]()
    proc = make_procedure(study, SEQS, 1234, "P05")
    assert all(type(h._qp) is FastQuestPlusWeibull for h in proc.handler.values())
    obs = WeibullObserver(Weibull(0.3, 2.0, 0.02, 0.5 if name == "quest_plus" else 0.05), 4)
    checked = 0
    while (pick := proc.next_trial()) is not None:
        proc.add_response(obs.respond(pick.distance))
        for h in proc.handler.values():
            library = LibraryQuestPlus.next_stim.fget(h._qp)["intensity"]
            assert next_intensity(h._qp) == library
            checked += 1
        # and the running estimate is questplus' param_estimate, converted
        qp = proc.handler[pick.stair_id]._qp
        est = qp.param_estimate
        assert proc.estimate(pick.stair_id) == pytest.approx(
            est["threshold"] * np.log(2) ** (1 / est["slope"]), rel=1e-12)
    assert checked >= 60


def test_the_session_and_the_analysis_read_the_tables_from_a_manifest_study():
    from analysis.study import check_study as analysis_check
    from analysis.study import procedure_of as analysis_procedure
    from analysis.study import task_of as analysis_task
    from experiment.study import study_of
    d = load_study(ROOT / "studies" / "detail_yesno.toml").to_dict()
    assert study_of({"settings": {"study": d}}) is d
    assert analysis_task(analysis_check(d, "x"))["kind"] == "yesno"
    assert analysis_procedure(d)["levels"] == [0.0, 0.25, 0.5, 0.75, 1.0]
    paper = load_study(ROOT / "studies" / "paper.toml").to_dict()
    assert analysis_task(paper) == {"kind": "rating"} and analysis_procedure(paper) is None
    bad = dict(d, procedure=dict(d["procedure"], kind="best_pest"))
    with pytest.raises(SessionError, match=r"^manifest.json: settings.study detail-yesno: "
                                           r"\[procedure\] kind = 'best_pest': expected one of"):
        study_of({"settings": {"study": bad}})


def test_docs_explain_every_key_and_column():
    from formats import tasks
    doc = (ROOT / "docs" / "study.md").read_text(encoding="utf-8")
    keys = set(tasks._TASK_KEYS) | {k for ks in tasks._PROC_KEYS.values() for k in ks}
    assert not [k for k in keys if f"`{k}`" not in doc]
    trials = (ROOT / "docs" / "trials.md").read_text(encoding="utf-8")
    assert not [c for c in COLUMNS if f"| `{c}` |" not in trials]
