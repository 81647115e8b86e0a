"""experiment.design: the trial order, reproducible from the experiment seed and participant ID."""
from __future__ import annotations

from collections import Counter

import pytest

from experiment.design import make_trials, participant_seed
from experiment.errors import SessionError
from experiment.stimset import load_stimulus_set
from stimset_fixture import make_synthetic_set


@pytest.fixture(scope="module")
def sset(tmp_path_factory):
    return load_stimulus_set(make_synthetic_set(tmp_path_factory.mktemp("set") / "stim", frames=4))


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


# --- the design follows the set's study ---------------------------------------------------------
def _with_study(folder, conditions, session=None):
    """Give a synthetic set a study of ``conditions`` (a subset of its clips' conditions)."""
    import json
    man = json.loads((folder / "manifest.json").read_text())
    man["settings"]["study"] = {
        "name": "t", "conditions": [{"name": n, "run": n in ("run", "both"),
                                     "kick": n in ("kick", "both"), "camera": "corner",
                                     "fps": 20, "view_span": None} for n in conditions],
        "session": session or {}}
    man["settings"]["conditions"] = list(conditions)
    man["clips"] = [c for c in man["clips"] if c["condition"] in conditions]
    (folder / "manifest.json").write_text(json.dumps(man))
    return folder


def test_an_old_set_means_the_papers_study(sset):
    from experiment.design import apply_study
    from experiment.session import SessionConfig
    assert "study" not in sset.manifest["settings"]       # format_version 1, as before studies
    st = sset.study
    assert [c["name"] for c in st["conditions"]] == ["none", "run", "kick", "both"]
    cfg = apply_study(SessionConfig(stimuli=sset.folder, participant="P01"), st)
    assert (cfg.practice, cfg.break_every) == (10, 16)
    from experiment.study import anchors, grade_range
    assert grade_range(st) == (0, 12)
    assert anchors(st, {"anchor_low": "lo", "anchor_high": "hi"}) == ("lo", "hi")


def test_trials_are_sequences_times_the_studys_conditions(tmp_path):
    from experiment.design import apply_study
    from experiment.session import SessionConfig
    from experiment.study import anchors, grade_range, simulated_condition_effect
    folder = _with_study(make_synthetic_set(tmp_path / "s", frames=4, n_sequences=3),
                         ["none", "kick", "both"],
                         {"practice": 2, "break_every": 4, "grade_min": 1, "grade_max": 7,
                          "anchor_low": "weak", "anchor_high": None})
    s3 = load_stimulus_set(folder)
    trials, _ = make_trials(s3, "P01", 7, practice=2)
    main = [t for t in trials if t.phase == "main"]
    assert len(main) == 3 * 3 and {t.condition for t in main} == {"none", "kick", "both"}
    st = s3.study
    cfg = apply_study(SessionConfig(stimuli=folder, participant="P01"), st)
    assert (cfg.practice, cfg.break_every) == (2, 4)
    cfg = apply_study(SessionConfig(stimuli=folder, participant="P01", practice=0,
                                    break_every=0), st)
    assert (cfg.practice, cfg.break_every) == (0, 0)       # the command line wins
    assert grade_range(st) == (1, 7)
    assert anchors(st, {"anchor_low": "lo", "anchor_high": "hi"}) == ("weak", "hi")
    assert simulated_condition_effect(st) == {"none": -0.3, "kick": -0.18, "both": 0.3}


def test_a_set_missing_a_clip_of_its_study_is_refused(tmp_path):
    import json
    folder = _with_study(make_synthetic_set(tmp_path / "s", frames=4, n_sequences=2),
                         ["none", "both"])
    man = json.loads((folder / "manifest.json").read_text())
    man["clips"] = man["clips"][1:]
    (folder / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(SessionError, match=r"no clip for s01/none; expected one clip per sequence "
                                           r"in each of the study's conditions \(none, both\)"):
        make_trials(load_stimulus_set(folder), "P01", 7, practice=0)
    # a clip of a condition the study does not have
    man["settings"]["study"]["conditions"] = man["settings"]["study"]["conditions"][:1]
    (folder / "manifest.json").write_text(json.dumps(man))
    with pytest.raises(SessionError, match="condition 'both', expected one of none"):
        load_stimulus_set(folder)
