"""The checks of a study: every setting of a build, one line per problem (docs/study.md).

:func:`check_study` raises a one-line :class:`FormatError` naming ``where`` (the file), the key
and what was expected. The camera's argument (a player's shirt, a free camera's numbers) is
the renderer's to check: the stimuli package passes its parser as ``check_camera``.
"""
from __future__ import annotations

import math
from dataclasses import replace

from formats.errors import FormatError
from formats.study import (ANTIALIAS, CAMERA_KINDS, FPS_RANGE, MAX_GRADE_STEPS, MAX_PER_PAIR,
                           MIN_CYCLES, NAME_PATTERN, SPAN_CAMERAS, STUDY_NAME_PATTERN,
                           VIEW_SPAN_RANGE, X264_PRESETS, Condition, Study, camera_kind,
                           parse_resolution, show)

_CAMERA_HINT = "corner, broadcast, top, free:X,Y,Z,TX,TY,TZ[,FOV] or player:ID"


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _kind_only(spec) -> None:
    """The camera check without the renderer: the kind, and an argument where one is needed."""
    kind, _, arg = str(spec).partition(":")
    if camera_kind(spec) not in CAMERA_KINDS:
        raise FormatError(f"unknown camera {spec!r}: expected one of corner, broadcast, "
                          "free:X,Y,Z,TX,TY,TZ[,FOV], player:ID, top")
    if camera_kind(spec) in ("player", "free") and not arg:
        raise FormatError(f"camera {spec!r} needs an argument, e.g. player:l3 or "
                          "free:-60,40,12,0,0,0")


def _check_camera(spec, where: str, check_camera) -> None:
    if not isinstance(spec, str):
        raise FormatError(f"{where} = {show(spec)}: expected a camera name, e.g. \"corner\"")
    try:
        (check_camera or _kind_only)(spec)
    except Exception as exc:   # the renderer's own error class: its message is the point
        msg = str(exc)
        if "expected" not in msg:
            msg += "; expected " + _CAMERA_HINT
        raise FormatError(f"{where}: {msg}" if where != "camera" else msg) from None


def _check_fps(v, where: str) -> None:
    lo, hi = FPS_RANGE
    if not _is_int(v) or not lo <= v <= hi:
        raise FormatError(f"{where} = {show(v)}: expected a whole number of frames per second "
                          f"{lo} ... {hi} (the paper: 7; the animation: 20)")


def _check_span(v, where: str) -> None:
    lo, hi = VIEW_SPAN_RANGE
    if v is None:
        return
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
            or not lo <= v <= hi:
        raise FormatError(f"{where} = {show(v)}: expected metres across at the ball's "
                          f"distance, {lo:g} ... {hi:g}")


def _check_encoding(study: Study, where: str, fail) -> None:
    """[render] antialias, preset, crf (the command line's messages without ``where``)."""
    if study.antialias not in ANTIALIAS:   # check_option
        if not where:
            raise FormatError(f"antialias {study.antialias!r}: expected msaa4, msaa2 or none")
        fail("render", "antialias", study.antialias, "msaa4, msaa2 or none")
    if study.preset not in X264_PRESETS:   # check_option
        if not where:
            raise FormatError(f"preset {study.preset!r}: expected one of {', '.join(X264_PRESETS)}")
        fail("render", "preset", study.preset, "one of " + ", ".join(X264_PRESETS))
    if not _is_int(study.crf) or not 0 <= study.crf <= 51:
        if not where:
            raise FormatError(f"crf {study.crf}: expected 0 (lossless) ... 51")
        fail("render", "crf", study.crf, "a whole number 0 (lossless) ... 51")


def _check_condition(study: Study, c: Condition, at: str, check_camera) -> None:
    """One condition's own keys (its name, features, camera, fps, view span and detail)."""
    if not isinstance(c.name, str) or not NAME_PATTERN.match(c.name):
        raise FormatError(f"{at} name = {show(c.name)}: expected 1-32 letters, digits or "
                          "'_' (it becomes trials.csv's condition)")
    for flag in ("run", "kick"):
        if not isinstance(getattr(c, flag), bool):
            raise FormatError(f"{at} {flag} = {show(getattr(c, flag))}: expected true or false")
    if c.label is not None and not isinstance(c.label, str):
        raise FormatError(f"{at} label = {show(c.label)}: expected a text")
    if c.camera is not None:
        _check_camera(c.camera, f"{at} camera", check_camera)
    if c.fps is not None:
        _check_fps(c.fps, f"{at} fps")
    if c.view_span is not None:
        _check_span(c.view_span, f"{at} view_span")
        kind = camera_kind(study.camera_of(c))
        if kind not in SPAN_CAMERAS:
            raise FormatError(f"{at} view_span = {show(c.view_span)}: the {kind} camera has "
                              f"no view span; expected a {' or '.join(SPAN_CAMERAS)} camera")
    if (not isinstance(c.detail, (int, float)) or isinstance(c.detail, bool)
            or not 0.0 <= c.detail <= 1.0):
        raise FormatError(f"{at} detail = {show(c.detail)}: expected a number from 0.0 "
                          "(the neutral pose) to 1.0 (the full animation)")


def _check_conditions(study: Study, where: str, min_conditions: int, check_camera) -> None:
    """[[conditions]]: enough of them, each valid, each name once, no two with the same clips."""
    if len(study.conditions) < max(1, min_conditions):
        raise FormatError(f"{where}[[conditions]]: {len(study.conditions)} condition(s), "
                          f"expected at least {max(1, min_conditions)}")
    seen: dict[str, int] = {}
    features: dict[tuple, str] = {}
    for i, c in enumerate(study.conditions):
        at = f"{where}[[conditions]] #{i + 1}" + (f" ({c.name})" if isinstance(c.name, str) else "")
        if isinstance(c.name, str) and NAME_PATTERN.match(c.name) and c.name in seen:
            raise FormatError(f"{at} name = {c.name!r}: duplicate condition name (also "
                              f"condition #{seen[c.name] + 1}); expected each name once")
        _check_condition(study, c, at, check_camera)
        seen[c.name] = i
        feat = (c.run, c.kick, study.camera_of(c), study.fps_of(c), study.view_span_of(c),
                float(c.detail))
        if feat in features:
            raise FormatError(f"{at}: the same clips as condition {features[feat]!r} (run, "
                              "kick, camera, fps, view_span and detail all equal); expected "
                              "conditions that differ")
        features[feat] = c.name


def _check_session(study: Study, key, fail) -> None:
    """[session] and the study's texts."""
    for name in ("practice", "break_every"):
        v = getattr(study, name)
        if not _is_int(v) or v < 0:
            fail("session", name, v, "a whole number >= 0")
    for name in ("grade_min", "grade_max"):
        v = getattr(study, name)
        if not _is_int(v):
            fail("session", name, v, "a whole number")
    if study.grade_min >= study.grade_max:
        raise FormatError(f"{key('session', 'grade_min')} = {study.grade_min}, grade_max = "
                          f"{study.grade_max}: expected grade_min < grade_max")
    if study.grade_max - study.grade_min > MAX_GRADE_STEPS:
        raise FormatError(f"{key('session', 'grade_max')} = {study.grade_max}: expected at most "
                          f"{MAX_GRADE_STEPS} steps above grade_min = {study.grade_min}")
    for name in ("anchor_low", "anchor_high", "description"):
        v = getattr(study, name)
        if v is not None and not isinstance(v, str):
            fail("study" if name == "description" else "session", name, v, "a text")


def check_study(study: Study, where: str = "", min_conditions: int = 1,
                check_camera=None) -> Study:
    """Check every setting; raise :class:`FormatError` (one line: ``where``, the key, what
    was expected). Returns the study with its resolution normalised.

    ``where`` prefixes the key names (``"study.toml: "``); without it the messages name the
    setting as the library and the command line do (``resolution``, ``crf``, ...).
    ``check_camera(spec)`` checks a camera's argument and raises with a message (default:
    the kind only).
    """
    def key(section, name):
        return f"{where}[{section}] {name}" if where else name

    def fail(section, name, value, expected):
        raise FormatError(f"{key(section, name)} = {show(value)}: expected {expected}")

    try:
        res = parse_resolution(study.resolution)
    except FormatError as exc:
        raise FormatError(f"{where}[render] {exc}" if where else str(exc)) from None
    _check_encoding(study, where, fail)
    if not _is_int(study.cycles) or study.cycles < MIN_CYCLES:
        fail("sequences", "cycles", study.cycles, f"a whole number >= {MIN_CYCLES} (200 = 20 s)")
    if not _is_int(study.per_pair) or not 1 <= study.per_pair <= MAX_PER_PAIR:
        fail("sequences", "per_pair", study.per_pair, f"a whole number 1 ... {MAX_PER_PAIR}")
    if not isinstance(study.name, str) or not STUDY_NAME_PATTERN.match(study.name):
        fail("study", "name", study.name, "1-64 letters, digits, '_', '-' or '.'")
    _check_camera(study.camera, key("render", "camera"), check_camera)
    _check_fps(study.fps, key("render", "fps"))
    _check_span(study.view_span, key("render", "view_span"))
    _check_conditions(study, where, min_conditions, check_camera)
    _check_session(study, key, fail)
    return replace(study, resolution=res)
