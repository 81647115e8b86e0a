"""formats.study, formats.study_checks, formats.study_writer, formats.tasks, formats.conditions:
the study defined once, read by every part (the behaviour of every key and refusal through
stimuli.stimset.study: tests/test_study.py, tests/test_procedures.py)."""
from __future__ import annotations

import tomllib
from dataclasses import replace
from pathlib import Path

import pytest

from analysis import defaults as AD
from analysis import study as AS
from experiment import defaults as ED
from experiment import study as EST
from experiment.procedures import procedure_of, task_of
from formats import study as F
from formats import tasks as T
from formats.conditions import PAPER_CONDITIONS, PAPER_FEATURES, PAPER_LABELS
from formats.errors import FormatError
from stimuli.stimset import study as S

ROOT = Path(__file__).resolve().parents[1]


def test_the_papers_conditions_are_defined_once():
    assert PAPER_CONDITIONS == ("none", "run", "kick", "both")
    for copy in (S.CONDITIONS, ED.CONDITIONS, AD.CONDITIONS, tuple(AD.CONDITION_FEATURES),
                 tuple(AD.CONDITION_LABELS), tuple(ED.CONDITION_FEATURES),
                 tuple(S.PAPER_FEATURES)):
        assert tuple(copy) == PAPER_CONDITIONS
    for n in PAPER_CONDITIONS:
        assert S.PAPER_FEATURES[n] == PAPER_FEATURES[n] == ED.CONDITION_FEATURES[n]
        assert (AD.CONDITION_FEATURES[n]["run"], AD.CONDITION_FEATURES[n]["kick"]) == \
            PAPER_FEATURES[n]
    # the paper's study as each part reads it
    paper = F.paper_study()
    d = paper.to_dict()
    assert [(c["name"], c["run"], c["kick"]) for c in d["conditions"]] == \
        [(c["name"], c["run"], c["kick"]) for c in EST.paper_study()["conditions"]] == \
        [(c["name"], c["run"], c["kick"]) for c in AS.paper_study()["conditions"]]
    assert [c.label for c in paper.conditions] == [AD.CONDITION_LABELS[n] for n in
                                                   PAPER_CONDITIONS] == list(PAPER_LABELS.values())
    assert set(EST.CONDITION_KEYS) <= set(d["conditions"][0])
    assert S.paper_study() == paper and S.Study is F.Study


def test_session_settings_and_grade_scale():
    paper = F.paper_study()
    assert (paper.grade_min, paper.grade_max) == (ED.GRADE_MIN, ED.GRADE_MAX) == \
        (AD.GRADE_MIN, AD.GRADE_MAX)
    assert (paper.practice, paper.break_every) == (ED.PRACTICE_TRIALS, ED.BREAK_EVERY)
    assert set(paper.to_dict()["session"]) == {"practice", "break_every", "grade_min",
                                              "grade_max", "anchor_low", "anchor_high"}
    assert F.paper_study_dict()["session"] == paper.to_dict()["session"]
    # an older set without settings.study: the experiment's and the analysis' views agree
    assert EST.study_of({"settings": {}}) == F.paper_study_dict()
    assert AS.paper_study(["none", "x"])["conditions"] == [
        {"name": "none", "run": False, "kick": False}, {"name": "x"}]


def test_formats_raises_format_error_and_stimuli_its_own():
    with pytest.raises(FormatError, match=r"^s\.toml: \[sequences\] cycles = 5: expected a whole"):
        F.loads_study(F.study_toml(replace(F.paper_study(), cycles=5)), "s.toml")
    from stimuli.errors import StimuliError
    with pytest.raises(StimuliError, match=r"^s\.toml: \[sequences\] cycles = 5: expected"):
        S.loads_study(F.study_toml(replace(F.paper_study(), cycles=5)), "s.toml")
    # the renderer's camera check only where stimuli binds it
    text = F.study_toml(replace(F.paper_study(), camera="player:x9"))
    assert F.loads_study(text).camera == "player:x9"
    with pytest.raises(StimuliError, match=r"\[render\] camera: camera 'player:x9': 'x9' is not"):
        S.loads_study(text)
    with pytest.raises(FormatError, match="unknown camera 'tv'"):
        F.loads_study(F.study_toml(replace(F.paper_study(), camera="tv")))


def test_the_writer_keeps_comments_and_reads_back():
    paper = F.paper_study()
    text = F.study_toml(paper)
    assert F.loads_study(text) == paper and "# libx264 preset" in text
    assert "#" not in F.study_toml(paper, comments=False)
    odd = replace(paper, description='quote " and \\ back\nslash', anchor_low="nie",
                  equivalence_bound="0.5 dz", view_span=30.0)
    assert F.loads_study(F.study_toml(odd)) == odd
    for name in ("paper", "paper_7fps", "top_vs_corner", "detail_yesno", "detail_threshold_2ifc"):
        st = S.load_study(ROOT / "studies" / f"{name}.toml")
        again = F.loads_study(F.study_toml(replace(st, source=None)))
        assert again == st, name
        assert tomllib.loads(F.study_toml(replace(st, source=None)))    # plain TOML


def test_the_copy_of_a_users_file_keeps_its_comments(tmp_path):
    src = tmp_path / "mine.toml"
    src.write_text(F.study_toml(F.paper_study()).replace(
        "[study]", "# my own note, kept in the set's copy\n[study]"))
    st = F.load_study(src)
    assert "my own note" in F.study_toml(st)                # unchanged: the user's text
    assert "my own note" not in F.study_toml(replace(st, fps=7))   # changed: written anew
    assert F.loads_study(F.study_toml(replace(st, fps=7))).fps == 7


def test_from_manifest_reads_back_to_dict():
    for name in ("paper", "top_vs_corner", "detail_yesno"):
        st = S.load_study(ROOT / "studies" / f"{name}.toml")
        back = F.Study.from_manifest({"settings": {"study": st.to_dict()}})
        assert back.to_dict() == st.to_dict()
    assert F.Study.from_manifest({"settings": {}}) is None
    assert F.Study.from_manifest({}) is None


def test_the_experiment_fills_the_same_task_and_procedure_defaults():
    """experiment.procedures resolves a bare study dict to what formats.tasks resolves."""
    cases = [('kind = "2ifc"', 'kind = "staircase"\nlevels = [0.0, 0.5, 1.0]'),
             ('kind = "yesno"', 'kind = "quest_plus"\nlevels = [0.0, 0.25, 0.5, 1.0]'),
             ('kind = "2ifc"', 'kind = "constant"\naxis = "fps"\nlevels = [5, 10, 20]'),
             ('kind = "2ifc"', 'kind = "staircase"\nstep_unit = "value"\nlevels = [0.0, 0.5, 1.0]')]
    for task, proc in cases:
        data = tomllib.loads(f"[task]\n{task}\n[procedure]\n{proc}\n")
        t, p = T.parse_task_procedure(data)
        bare = {"name": "x", "conditions": [{"name": "c"}], **data}
        assert task_of(bare) == t, (task, proc)
        assert procedure_of(bare) == p, (task, proc)
    assert T.STAIRCASE_DEFAULTS["n_down"] == 3 and T.default_step_sizes("index") == [2, 1]
