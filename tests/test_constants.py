"""What is left of the copies: the study's render defaults and the renderer's own.

The conditions, their features, the grade scale, trials.csv's columns and the manifest's keys
are defined once in ``formats`` (tests/test_formats_*.py). The renderer (``stimuli.render``)
keeps its own defaults, which a study starts from and ``formats`` must not import; this test
holds them equal, and checks that the commands' ``choices=`` lists come from the one place.
"""
from __future__ import annotations

from analysis import defaults as AD
from experiment import defaults as ED
from formats import study as FS
from formats.conditions import PAPER_CONDITIONS, PAPER_FEATURES
from stimuli.animation import conditions as animation_conditions
from stimuli.render import camera as RC
from stimuli.render import defaults as RD
import stimset_fixture


def test_the_simulations_and_fixtures_name_the_papers_conditions():
    for copy in (stimset_fixture.CONDITIONS, tuple(ED.SIM_CONDITION_EFFECT),
                 tuple(AD.SIM_CONDITION_PATTERN)):
        assert tuple(copy) == PAPER_CONDITIONS
    for n in PAPER_CONDITIONS:
        assert animation_conditions.condition_flags(n) == PAPER_FEATURES[n]


def test_the_study_starts_from_the_renderers_defaults():
    paper = FS.paper_study()
    assert (paper.camera, paper.fps, paper.resolution) == (RD.CAMERA, RD.FPS, RD.RESOLUTION)
    assert (paper.antialias, paper.preset, paper.crf) == (RD.ANTIALIAS, RD.VIDEO_PRESET,
                                                          RD.VIDEO_CRF)
    assert FS.ANTIALIAS == RD.ANTIALIAS_MODES
    assert FS.CAMERA_KINDS == RC.KINDS
    assert FS.DEFAULT_VIEW_SPAN == {k: RD.CAMERA_SETTINGS[k]["view_span"]
                                    for k in FS.SPAN_CAMERAS}
    # the renderer's parser and formats agree on a camera's kind
    for spec in ("corner", "Broadcast", "player:l3", "free:-60,40,12,0,0,0", "top"):
        assert RC.parse(spec)[0] == FS.camera_kind(spec)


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
                assert choices == list(RD.ANTIALIAS_MODES) == list(FS.ANTIALIAS), \
                    action.option_strings
                seen["antialias"] += 1

    walk(build_parser())
    assert seen["conditions"] >= 3 and seen["antialias"] >= 4
    from stimuli.render.renderer import ANTIALIAS
    assert tuple(ANTIALIAS) == RD.ANTIALIAS_MODES
