"""experiment.responders: the simulated participant's answer model (the window part is tested in
test_session.py, where it drives a real window)."""
from __future__ import annotations

import numpy as np

from experiment import defaults
from experiment.design import Trial
from experiment.responders import SimulatedModel, SimulatedParticipant


def _trial(n, rank_a, rank_b, condition="both"):
    return Trial(trial=n, phase="main", phase_trial=n, sequence_id="s01", condition=condition,
                 file="x.mp4", sha256="0", frames=10, team_a="A", team_b="B",
                 rank_a=rank_a, rank_b=rank_b)


def test_answers_are_consistent_and_reproducible():
    sim = SimulatedParticipant(3, n_teams=4)
    for n in range(1, 200):
        a = sim.answers(_trial(n, 1 + n % 4, 1 + (n + 1) % 4))
        assert defaults.GRADE_MIN <= a.grade_a <= defaults.GRADE_MAX
        assert defaults.GRADE_MIN <= a.grade_b <= defaults.GRADE_MAX
        mine, other = (a.grade_a, a.grade_b) if a.choice == "A" else (a.grade_b, a.grade_a)
        assert mine >= other
        assert 0 <= a.reviews <= defaults.SIM_MAX_REVIEWS
        assert a == SimulatedParticipant(3, n_teams=4).answers(_trial(n, 1 + n % 4, 1 + (n + 1) % 4))


def test_skill_and_condition_effects_show():
    sim = SimulatedParticipant(5, n_teams=4, model=SimulatedModel(trial_sd=1.0))
    best = [sim.answers(_trial(n, 1, 4)) for n in range(1, 400)]
    # rank 1 (A) vs rank 4 (B): 3 rank steps x 1.2 = 3.6 grade points apart on average
    diff = np.mean([a.grade_a - a.grade_b for a in best])
    assert 3.0 < diff < 4.2
    assert np.mean([a.choice == "A" for a in best]) > 0.9
    strong = SimulatedModel(condition_effect={"none": -2.0, "both": 2.0})
    sim2 = SimulatedParticipant(5, n_teams=4, model=strong)
    g = {c: np.mean([sim2.answers(_trial(n, 2, 3, c)).grade_a for n in range(1, 300)])
         for c in ("none", "both")}
    assert g["both"] - g["none"] > 3.0
    # different seeds give different observers
    offs = {SimulatedParticipant(s, n_teams=4).offset for s in range(10)}
    assert len(offs) == 10
