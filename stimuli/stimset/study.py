"""The study as the stimuli package uses it: :mod:`formats.study` with the renderer's camera check.

The study file, its :class:`Study` type, its checks and its writer are defined once in
:mod:`formats.study` (docs/study.md, docs/architecture.md). This module binds them to the
stimuli package: a camera's argument is checked by :func:`stimuli.render.camera.parse`, and
every problem is a one-line :class:`~stimuli.errors.StimuliError` (the CLI prints it).
"""
from __future__ import annotations

import functools

from formats import study as F
from formats.conditions import PAPER_CONDITIONS as CONDITIONS
from formats.conditions import PAPER_FEATURES
from formats.errors import FormatError
from formats.study import (ANTIALIAS, FPS_RANGE, MAX_GRADE_STEPS, MAX_PER_PAIR, MIN_CYCLES,
                           NAME_PATTERN, SPAN_CAMERAS, STUDY_FILE, STUDY_NAME_PATTERN,
                           VIEW_SPAN_RANGE, X264_PRESETS, Condition, Study, animation_of,
                           clip_frames, default_label, paper_study, study_toml)
from stimuli.errors import StimuliError

__all__ = ["ANTIALIAS", "CONDITIONS", "FPS_RANGE", "MAX_GRADE_STEPS", "MAX_PER_PAIR",
           "MIN_CYCLES", "NAME_PATTERN", "PAPER_FEATURES", "SPAN_CAMERAS", "STUDY_FILE",
           "STUDY_NAME_PATTERN", "VIEW_SPAN_RANGE", "X264_PRESETS", "Condition", "Study",
           "animation_of", "check_study", "clip_frames", "default_label", "load_study",
           "loads_study", "paper_study", "parse_equivalence_bound", "parse_resolution",
           "study_from_dict", "study_of_manifest", "study_toml"]


def _stimuli_error(fn):
    """``fn`` raising :class:`StimuliError` (same one line) where formats raises FormatError."""
    @functools.wraps(fn)
    def call(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except FormatError as exc:
            raise StimuliError(str(exc)) from None
    return call


def _camera(spec) -> None:
    from stimuli.render.camera import parse   # numpy, scipy: only when a study is checked
    parse(spec)


@_stimuli_error
def check_study(study: Study, where: str = "", min_conditions: int = 1) -> Study:
    """:func:`formats.study.check_study` with the renderer's camera check."""
    return F.check_study(study, where, min_conditions, check_camera=_camera)


@_stimuli_error
def load_study(path) -> Study:
    """Read and check a study file (:func:`formats.study.load_study`)."""
    return F.load_study(path, check_camera=_camera)


@_stimuli_error
def loads_study(raw: bytes | str, source: str = "study.toml") -> Study:
    """:func:`load_study` of a file's contents (``source`` names it in messages)."""
    return F.loads_study(raw, source, check_camera=_camera)


parse_resolution = _stimuli_error(F.parse_resolution)
parse_equivalence_bound = _stimuli_error(F.parse_equivalence_bound)
study_from_dict = _stimuli_error(F.study_from_dict)
study_of_manifest = _stimuli_error(Study.from_manifest)
