"""The page's trial order and simulated participant are the lab's, number for number.

web/design.js, web/numpy_random.js and web/simulate.js run in Node.js (the same code the browser
runs) and are compared with experiment.design.make_trials and
experiment.responders.SimulatedParticipant on a stimulus set in the lab's format.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import subprocess

import numpy as np
import pytest

from experiment import defaults as lab
from experiment.design import make_trials, participant_seed
from experiment.online.defaults import WEB_DIR
from experiment.online.site import site_config
from experiment.responders import SimulatedModel, SimulatedParticipant
from experiment.study import simulated_condition_effect
from experiment.stimset import load_stimulus_set
from stimset_fixture import make_synthetic_set

IDS = ["P01", "P02", "sim01", "x", "5f3a9c0e12ab34cd56ef7890", "a_b-C", "Z" * 64, "0"]


def _node(script: str, payload) -> dict:
    node = shutil.which("node")
    if node is None:
        pytest.fail("Node.js is missing (the set-up needs nodejs for `npm ci`)")
    code = (f"const W = {json.dumps(str(WEB_DIR))} + '/';\n"
            "const NP = require(W + 'numpy_random.js'); const D = require(W + 'design.js');\n"
            "const S = require(W + 'simulate.js');\n"
            "const input = JSON.parse(require('fs').readFileSync(0, 'utf8'));\n" + script)
    out = subprocess.run([node, "-e", code], input=json.dumps(payload), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def sset(tmp_path_factory):
    # 6 sequences x 4 conditions: a pool of 24 (the order code does not depend on the clips)
    return load_stimulus_set(make_synthetic_set(tmp_path_factory.mktemp("set") / "s", frames=4,
                                                resolution=(32, 18), n_sequences=6))


def test_trial_order_equals_the_lab_order(sset):
    cfg = site_config(sset, lang="en", study=None, seed=lab.EXPERIMENT_SEED, practice=10,
                      break_every=16, mode="server", completion_url=None)
    cases = [(pid, seed, prac) for pid in IDS for seed, prac in
             ((lab.EXPERIMENT_SEED, 10), (1, 0), (2 ** 40 + 7, len(sset.clips)))]
    got = _node("""
      const out = input.cases.map(([pid, seed, prac]) => {
        const r = D.makeTrials(input.pool, pid, seed, prac);
        return {seed: r.seed.toString(), order: r.trials.map(t => [t.trial, t.phase, t.phase_trial, t.sequence_id, t.condition, t.file])};
      });
      console.log(JSON.stringify(out));""", {"pool": cfg["pool"], "cases": cases})
    for (pid, seed, prac), g in zip(cases, got):
        trials, pseed = make_trials(sset, pid, seed, prac)
        assert g["seed"] == str(pseed) == str(participant_seed(seed, pid))
        assert g["order"] == [[t.trial, t.phase, t.phase_trial, t.sequence_id, t.condition,
                               "stimuli/" + t.file] for t in trials], (pid, seed, prac)


def test_numpy_streams_and_sha256():
    got = _node("""
      const g = NP.defaultRng(input.seed);
      const out = {normal: Array.from({length: 5000}, () => g.standardNormal()),
                   uniform: Array.from({length: 50}, () => g.random()),
                   perm: NP.defaultRng([3, 1, 4]).permutation(1000),
                   choice: NP.defaultRng(99).choiceNoReplace(300, 299),
                   sha: input.texts.map(t => NP.hex(NP.sha256(NP.utf8(t))))};
      console.log(JSON.stringify(out));""", {"seed": 12345, "texts": ["", "abc", "ä" * 100]})
    g = np.random.default_rng(12345)
    assert np.array_equal(np.array(got["normal"]), g.standard_normal(5000))  # incl. the tail
    assert np.array_equal(np.array(got["uniform"]), g.random(50))
    assert got["perm"] == np.random.default_rng([3, 1, 4]).permutation(1000).tolist()
    assert got["choice"] == np.random.default_rng(99).choice(300, 299, replace=False).tolist()
    assert got["sha"] == [hashlib.sha256(t.encode()).hexdigest() for t in ("", "abc", "ä" * 100)]


def test_simulated_participant_answers_as_in_the_lab(sset):
    cfg = site_config(sset, lang="en", study=None, seed=lab.EXPERIMENT_SEED, practice=10,
                      break_every=16, mode="server", completion_url=None)
    trials, _ = make_trials(sset, "SIM1", lab.EXPERIMENT_SEED, 10)
    for seed, (lo, hi) in ((1, (0, 12)), (7, (0, 12)), (3, (1, 7))):   # also a study's 1..7 scale
        got = _node("""
          const m = new S.SimulatedModel(input.sim, input.seed, input.n_teams, input.lo, input.hi);
          console.log(JSON.stringify({offset: m.offset, answers: input.trials.map(t => m.answers(t)),
                                      rts: Array.from({length: 20}, () => m.rt(2))}));""",
                    {"sim": cfg["sim"], "seed": seed, "n_teams": sset.n_teams, "lo": lo, "hi": hi,
                     "trials": [t.to_dict() for t in trials]})
        model = SimulatedModel(condition_effect=simulated_condition_effect(sset.study),
                               grade_min=lo, grade_max=hi)              # as the lab's session
        lab_sim = SimulatedParticipant(seed, sset.n_teams, speed=2, model=model)
        assert got["offset"] == lab_sim.offset
        for t, a in zip(trials, got["answers"]):
            want = lab_sim.answers(t)
            assert (a["grade_a"], a["grade_b"], a["choice"], a["reviews"], a["choice_device"],
                    tuple(a["grade_devices"])) == (want.grade_a, want.grade_b, want.choice,
                                                   want.reviews, want.choice_device,
                                                   want.grade_devices), t.trial
        # response times: the same normal draws; exp() may differ in the last bit (JS vs C)
        assert np.allclose(got["rts"], [lab_sim._rt() for _ in range(20)], rtol=1e-13, atol=0)
