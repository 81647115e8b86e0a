"""The copies of shared constants stay equal.

``experiment`` and ``analysis`` do not import ``stimuli`` (nor each other), so the names of the
paper's conditions, their features, the grade scale, trials.csv's columns and the manifest keys
that the session and the analysis read exist in more than one place. This test holds them equal,
and checks that the commands' ``choices=`` lists come from the one place.
"""
from __future__ import annotations

from analysis import defaults as AD
from analysis import study as AS
from experiment import defaults as ED
from experiment import stimset as ES
from experiment import study as EST
from experiment.store import TRIAL_COLUMNS
from stimuli.animation import conditions as animation_conditions
from stimuli.render import defaults as RD
from stimuli.stimset import manifest as M
from stimuli.stimset import study as S
import stimset_fixture


def test_condition_names_and_features():
    names = animation_conditions.CONDITIONS
    assert names == ("none", "run", "kick", "both")
    for copy in (S.CONDITIONS, ED.CONDITIONS, AD.CONDITIONS, stimset_fixture.CONDITIONS,
                 tuple(AD.CONDITION_FEATURES), tuple(AD.CONDITION_LABELS),
                 tuple(ED.CONDITION_FEATURES), tuple(ED.SIM_CONDITION_EFFECT),
                 tuple(AD.SIM_CONDITION_PATTERN), tuple(S.PAPER_FEATURES)):
        assert tuple(copy) == names
    for n in names:
        flags = animation_conditions.condition_flags(n)
        assert S.PAPER_FEATURES[n] == flags == ED.CONDITION_FEATURES[n]
        assert (AD.CONDITION_FEATURES[n]["run"], AD.CONDITION_FEATURES[n]["kick"]) == flags
    # the paper's study as each package spells it
    paper = S.paper_study()
    d = paper.to_dict()
    assert [(c["name"], c["run"], c["kick"]) for c in d["conditions"]] == \
        [(c["name"], c["run"], c["kick"]) for c in EST.paper_study()["conditions"]] == \
        [(c["name"], c["run"], c["kick"]) for c in AS.paper_study()["conditions"]]
    assert [c.label for c in paper.conditions] == [AD.CONDITION_LABELS[n] for n in names]
    assert set(EST.CONDITION_KEYS) <= set(d["conditions"][0])


def test_session_settings_and_grade_scale():
    paper = S.paper_study()
    assert (paper.grade_min, paper.grade_max) == (ED.GRADE_MIN, ED.GRADE_MAX) == \
        (AD.GRADE_MIN, AD.GRADE_MAX)
    assert (paper.practice, paper.break_every) == (ED.PRACTICE_TRIALS, ED.BREAK_EVERY)
    assert set(paper.to_dict()["session"]) == {"practice", "break_every", "grade_min",
                                              "grade_max", "anchor_low", "anchor_high"}
    # the render defaults a study starts from are the renderer's
    assert (paper.camera, paper.fps, paper.resolution) == (RD.CAMERA, RD.FPS, RD.RESOLUTION)
    assert (paper.antialias, paper.preset, paper.crf) == (RD.ANTIALIAS, RD.VIDEO_PRESET,
                                                          RD.VIDEO_CRF)


def test_trials_csv_columns():
    assert AD.SESSION_TRIAL_COLUMNS == TRIAL_COLUMNS
    assert set(AD.REQUIRED_COLUMNS) <= set(TRIAL_COLUMNS)
    assert AD.TRIALS_FILE == ED.TRIALS_FILE


def test_manifest_keys_read_by_the_session_and_the_analysis():
    assert ES.FORMAT == M.FORMAT and ES.FORMAT_VERSION == M.FORMAT_VERSION
    assert set(ES._CLIP_KEYS) <= set(M.CLIP_KEYS)
    derived = {"defender_side", "team_a", "team_b"}       # added by manifest.sequences()
    assert set(ES._SEQ_KEYS) <= set(M.SEQUENCE_KEYS) | derived
    # analysis.load reads teams (team, rank) and sequences (sequence_id, attacker, defender)
    assert {"team", "rank"} <= set(M.TEAM_KEYS)
    assert {"sequence_id", "attacker", "defender"} <= set(M.SEQUENCE_KEYS)


def test_cli_choices_come_from_one_place():
    from vrc.cli import build_parser

    seen = {"conditions": 0, "antialias": 0}

    def walk(parser):
        for action in parser._actions:
            if getattr(action, "choices", None) and isinstance(action.choices, dict):
                for sub in action.choices.values():
                    walk(sub)
                continue
            choices = list(action.choices or [])
            if set(choices) & {"kick", "both"}:
                assert choices == list(animation_conditions.CONDITIONS), action.option_strings
                seen["conditions"] += 1
            if set(choices) & {"msaa4", "msaa2"}:
                assert choices == list(RD.ANTIALIAS_MODES) == list(S.ANTIALIAS), \
                    action.option_strings
                seen["antialias"] += 1

    walk(build_parser())
    assert seen["conditions"] >= 3 and seen["antialias"] >= 4
    from stimuli.render.renderer import ANTIALIAS
    assert tuple(ANTIALIAS) == RD.ANTIALIAS_MODES
