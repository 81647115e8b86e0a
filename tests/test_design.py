"""experiment.design: the trial order, reproducible from the experiment seed and participant ID."""
from __future__ import annotations

from collections import Counter

import pytest

from experiment.design import make_trials, participant_seed
from experiment.errors import SessionError
from experiment.stimset import load_stimulus_set
from stimset_fixture import make_synthetic_set as make_stimulus_set


@pytest.fixture(scope="module")
def sset(tmp_path_factory):
    return load_stimulus_set(make_stimulus_set(tmp_path_factory.mktemp("set") / "stim", frames=4))


def test_main_trials_are_every_clip_once(sset):
    trials, seed = make_trials(sset, "P01", 7, practice=10)
    assert seed == participant_seed(7, "P01")
    main = [t for t in trials if t.phase == "main"]
    prac = [t for t in trials if t.phase == "practice"]
    assert len(main) == 48 and len(prac) == 10
    assert Counter((t.sequence_id, t.condition) for t in main) == Counter(c.key for c in sset.clips)
    assert len({(t.sequence_id, t.condition) for t in prac}) == 10     # no repeats in practice
    assert [t.trial for t in trials] == list(range(1, 59))
    assert trials[0].phase == "practice" and [t.phase_trial for t in main] == list(range(1, 49))
    by_key = {c.key: c for c in sset.clips}
    for t in trials:
        c = by_key[(t.sequence_id, t.condition)]
        assert (t.file, t.sha256, t.team_a, t.team_b) == (c.file, c.sha256, c.team_a, c.team_b)


def test_order_reproducible_and_personal(sset):
    a, _ = make_trials(sset, "P01", 7, practice=10)
    assert a == make_trials(sset, "P01", 7, practice=10)[0]
    b, _ = make_trials(sset, "P02", 7, practice=10)
    c, _ = make_trials(sset, "P01", 8, practice=10)
    key = lambda ts: [(t.sequence_id, t.condition) for t in ts]  # noqa: E731
    assert key(a) != key(b) and key(a) != key(c)
    # the order is not the manifest's order
    assert key([t for t in a if t.phase == "main"]) != sorted(key([t for t in a if t.phase == "main"]))


def test_bad_practice_counts(sset):
    assert [t.phase for t in make_trials(sset, "P01", 1, practice=0)[0]] == ["main"] * 48
    with pytest.raises(SessionError, match="only 48 clips"):
        make_trials(sset, "P01", 1, practice=49)
    with pytest.raises(SessionError, match="0 or more"):
        make_trials(sset, "P01", 1, practice=-1)
