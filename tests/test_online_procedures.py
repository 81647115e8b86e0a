"""The page's procedures (web/procedures.js) choose what experiment.procedures chooses.

The port runs in Node.js (the code the browser runs) on the recorded histories of
tests/fixtures/procedures/ and on fresh ones: simulated observers answering Python's procedure
for several participants; for every trial the condition, sequence, level, stair and 2ifc
interval must be Python's, and both must end after the same trial.
"""
from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from experiment.design import participant_seed
from experiment.online.defaults import WEB_DIR
from experiment.procedures import Weibull, make_procedure, practice_picks

FIXTURES = Path(__file__).parent / "fixtures" / "procedures"
NAMES = sorted(p.stem for p in FIXTURES.glob("*.json"))
KEYS = ("condition", "sequence_id", "level", "stair_id", "test_interval")


def _node(script: str, payload):
    node = shutil.which("node")
    if node is None:
        pytest.fail("Node.js is missing (the set-up needs nodejs for `npm ci`)")
    code = (f"const W = {json.dumps(str(WEB_DIR))} + '/';\n"
            "const P = require(W + 'procedures.js');\n"
            "const input = JSON.parse(require('fs').readFileSync(0, 'utf8'));\n" + script)
    out = subprocess.run([node, "-e", code], input=json.dumps(payload), capture_output=True,
                         text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


# replays each case's answers and reports every pick, then what comes after the last
_REPLAY = """
const out = input.cases.map((c) => {
  const proc = P.makeProcedure(c.study, c.sequences, c.experiment_seed, c.participant);
  const picks = [];
  for (const r of c.responses) {
    const p = proc.nextTrial();
    if (p === null) break;
    picks.push(p);
    proc.addResponse(r);
  }
  return { picks, after: proc.nextTrial(), planned: proc.planned };
});
console.log(JSON.stringify(out));
"""


def _fixture(name: str) -> dict:
    return json.loads((FIXTURES / f"{name}.json").read_text(encoding="utf-8"))


def _same(py: dict, js: dict) -> bool:
    return all((abs(py[k] - js[k]) < 1e-9) if k == "level" else py[k] == js[k] for k in KEYS)


def test_recorded_histories_are_replayed_choice_for_choice():
    cases = [_fixture(n) for n in NAMES]
    got = _node(_REPLAY, {"cases": cases})
    for name, case, res in zip(NAMES, cases, got):
        assert len(res["picks"]) == len(case["trials"]), name
        for k, (want, js) in enumerate(zip(case["trials"], res["picks"]), start=1):
            assert _same(want, js), f"{name} trial {k}: Python {want}, JS {js}"


def _python_run(case: dict, participant: str, observer: Weibull, seed: int) -> dict:
    """Python's procedure answered by a simulated observer: its picks and the answers."""
    proc = make_procedure(case["study"], case["sequences"], case["experiment_seed"], participant)
    rng = np.random.default_rng(seed)
    picks, responses = [], []
    while (p := proc.next_trial()) is not None:
        r = int(rng.random() < observer.p(p.distance))
        picks.append({"condition": p.condition, "sequence_id": p.sequence_id, "level": p.level,
                      "stair_id": p.stair_id, "test_interval": p.test_interval})
        responses.append(r)
        proc.add_response(r)
    return {"picks": picks, "responses": responses, "planned": list(proc.planned)}


@pytest.mark.parametrize("name", NAMES)
def test_fresh_histories_of_simulated_observers(name):
    base = _fixture(name)
    guess = 0.5 if base["study"]["task"]["kind"] == "2ifc" else 0.05
    runs = [("P01", Weibull(0.2, 2.0, 0.02, guess), 1), ("sim-7", Weibull(0.5, 4.0, 0.0, guess), 2),
            ("Z" * 64, Weibull(0.35, 3.0, 0.04, guess), 3)]
    if name.startswith("quest_plus"):
        runs = runs[:2]                      # QUEST+ in Python: about 1 s per run here
    cases, want = [], []
    for pid, obs, seed in runs:
        py = _python_run(base, pid, obs, seed)
        want.append(py)
        cases.append({**base, "participant": pid, "responses": py["responses"]})
    got = _node(_REPLAY, {"cases": cases})
    for (pid, _, _), py, js in zip(runs, want, got):
        assert len(js["picks"]) == len(py["picks"]), f"{name} {pid}: number of trials"
        for k, (a, b) in enumerate(zip(py["picks"], js["picks"]), start=1):
            assert _same(a, b), f"{name} {pid} trial {k}: Python {a}, JS {b}"
        assert js["after"] is None, f"{name} {pid}: JS goes on after Python's last trial"
        assert js["planned"] == py["planned"]


def test_practice_trials_are_the_labs():
    cases = []
    for name in ("staircase_interleaved", "constant_yesno"):
        base = _fixture(name)
        groups = [c["name"] for c in base["study"]["conditions"]]
        for pid in ("P01", "x", "5f3a9c0e12ab34cd56ef7890"):
            pseed = participant_seed(base["experiment_seed"], pid)
            cases.append({"study": base["study"], "groups": groups, "sequences": base["sequences"],
                          "pseed": str(pseed), "want": practice_picks(base["study"], groups,
                                                                      base["sequences"], pseed, 12)})
    got = _node("console.log(JSON.stringify(input.cases.map((c) => "
                "P.practicePicks(c.study, c.groups, c.sequences, c.pseed, 12))));", {"cases": cases})
    for case, js in zip(cases, got):
        for a, b in zip(case["want"], js):
            assert all(a[k] == b[k] for k in ("condition", "sequence_id", "test_interval"))
            assert abs(a["level"] - b["level"]) < 1e-12


def test_a_row_the_procedure_would_not_pick_is_refused():
    base = _fixture("staircase")
    py = _python_run(base, "P01", Weibull(0.3, 3.0, 0.02), 1)
    rows = [{**p, "response": r} for p, r in zip(py["picks"][:5], py["responses"])]
    rows[3] = {**rows[3], "level": rows[3]["level"] + 0.5}
    out = _node("""
      const c = input;
      try { P.rebuild(c.study, c.sequences, c.experiment_seed, 'P01', c.rows.slice(0, 3));
            P.rebuild(c.study, c.sequences, c.experiment_seed, 'P01', c.rows);
            console.log(JSON.stringify('accepted')); }
      catch (e) { console.log(JSON.stringify(e.message)); }""", {**base, "rows": rows})
    assert out == "main trial 4: not the trial the procedure picks"


def test_the_simulated_observer_answers_as_the_labs():
    """web/simulate.js' observer (?observer=weibull:...) against the lab's
    SimulatedParticipant.task_answer: answer, device and confidence of every trial."""
    from types import SimpleNamespace

    from experiment import defaults as lab
    from experiment.procedures import parse_observer
    from experiment.responders import SimulatedParticipant
    spec = "weibull:threshold=0.35,slope=3,lapse=0.02"
    cases = [(task, n, d, iv, pts) for task in ("2ifc", "yesno") for n in range(1, 41)
             for d, iv, pts in ((0.0, 1, 4), (0.3, 2, 0), (0.35, 1, 10), (1.0, 2, 4))]
    got = _node("""
      const S = require(W + 'simulate.js');
      const m = {}, out = [];
      for (const [task, n, d, iv, pts] of input.cases) {
        const key = task;
        if (!m[key]) { m[key] = new S.SimulatedModel(input.sim, input.seed, 4, 0, 12); m[key].observe(input.spec, task); }
        const a = m[key].taskAnswer(n, task, d, task === '2ifc' ? iv : null, pts);
        out.push([a.answer, a.device, a.confidence]);
      }
      console.log(JSON.stringify(out));""", {"cases": cases, "spec": spec, "seed": lab.SIM_SEED,
                                             "sim": {"mouse_p": lab.SIM_MOUSE_P, "observer_sd": 1.0}})
    sims = {t: SimulatedParticipant(lab.SIM_SEED, 4, observer=parse_observer(spec, t))
            for t in ("2ifc", "yesno")}
    for (task, n, d, iv, pts), js in zip(cases, got):
        want = sims[task].task_answer(SimpleNamespace(trial=n), task, d,
                                      iv if task == "2ifc" else None, pts)
        assert tuple(js) == want, (task, n, d, iv, pts)


@pytest.mark.parametrize("spec", ["weibull:threshold=0.35,slope=3,lapse=0.02",
                                  "weibull:threshold=0.2,slope=1.5,lapse=0,guess=0.1",
                                  "weibull:threshold=0,slope=3", "weibull:slope=3",
                                  "logistic:threshold=0.3,slope=3", "weibull:threshold=0.3,slope=3,x=1",
                                  "weibull:threshold=0.3,slope=3,lapse=0.5", "weibull:"])
def test_observer_settings_are_read_as_the_lab_reads_them(spec):
    from experiment.errors import SessionError
    from experiment.procedures import parse_observer
    try:
        want = parse_observer(spec, "yesno")
        want = [want.threshold, want.slope, want.lapse, want.guess]
    except SessionError:
        want = "refused"
    got = _node("""
      const S = require(W + 'simulate.js');
      try { const w = S.parseObserver(input.spec, 'yesno');
            console.log(JSON.stringify([w.threshold, w.slope, w.lapse, w.guess])); }
      catch (e) { console.log(JSON.stringify('refused')); }""", {"spec": spec})
    assert got == want
