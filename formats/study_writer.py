"""Writing a study file with tomlkit: every key with its comment (``vrc study init``, the set's copy).

:func:`study_toml` writes the text that :func:`formats.study.loads_study` reads back to the same
study. A study read from a file that still reads back to it is written as that file's own
text, so a user's comments survive the copy into a stimulus set.
"""
from __future__ import annotations

from pathlib import Path

import tomlkit
from tomlkit.items import Table

_RENDER_NOTES = {
    "camera": "corner | broadcast | top | free:X,Y,Z,TX,TY,TZ[,FOV] | player:ID",
    "fps": "clip frames per second (the motion sampled at k/fps; the paper showed 7)",
    "view_span": "metres across at the ball's distance (corner, broadcast)",
    "resolution": "WIDTHxHEIGHT, both even", "antialias": "msaa4 | msaa2 | none",
    "preset": "libx264 preset", "crf": "libx264 quality 0..51, lower is better",
    "sound": "also write a kick-sound WAV per clip", "mux_sound": "and a copy of each video with it",
}
_SESSION_NOTES = {"practice": "practice trials before the main trials",
                  "break_every": "a break after every N main trials (0: none)",
                  "grade_min": "the grade scale's lowest grade", "grade_max": "and its highest"}
_CONDITION_NOTES = {"name": "becomes trials.csv's condition", "run": "running animation",
                    "kick": "kicking animation", "label": "for tables and figures"}


def _put(table, key: str, value, note: str | None = None, comments: bool = True) -> None:
    item = tomlkit.item(value)
    if note and comments:
        item.comment(note)
    table.add(key, item)


def _head(study, comments: bool) -> tomlkit.TOMLDocument:
    doc = tomlkit.document()
    if comments:
        doc.add(tomlkit.comment("A study of the Virtual RoboCup platform (docs/study.md explains "
                                "every key)."))
        doc.add(tomlkit.comment("Build it:  vrc stimuli build --study study.toml LOG... --out DIR"))
        doc.add(tomlkit.nl())
    t = tomlkit.table()
    _put(t, "name", study.name, "letters, digits, '_', '-', '.'", comments)
    if study.description:
        t.add("description", study.description)
    doc.add("study", t)
    t = tomlkit.table()
    _put(t, "cycles", study.cycles, "length of each sequence in simulation cycles (200 = 20 s)",
         comments)
    _put(t, "per_pair", study.per_pair, "sequences per ordered (attacker, defender) pair", comments)
    doc.add("sequences", t)
    return doc


def _render(study, comments: bool) -> Table:
    t = tomlkit.table()
    if comments:
        t.comment("defaults of every condition")
    values = {"camera": study.camera, "fps": study.fps, "view_span": study.view_span,
              "resolution": "%dx%d" % tuple(study.resolution), "antialias": study.antialias,
              "preset": study.preset, "crf": study.crf, "sound": study.sound,
              "mux_sound": study.mux_sound}
    for k, v in values.items():
        if v is not None:
            _put(t, k, v, _RENDER_NOTES[k], comments)
        elif comments:
            t.add(tomlkit.comment("view_span = 45.0  # metres shown across at the ball's distance "
                                  "(corner 45, broadcast 50)"))
    return t


def _condition(cond, first: bool, comments: bool) -> Table:
    t = tomlkit.table()
    for k in ("name", "run", "kick", "label"):
        v = getattr(cond, k)
        if v is not None and (k != "label" or v):
            _put(t, k, v, _CONDITION_NOTES[k] if first else None, comments)
    for k in ("camera", "fps", "view_span"):
        if getattr(cond, k) is not None:
            t.add(k, getattr(cond, k))
    if cond.detail != 1.0:
        _put(t, "detail", cond.detail, "graded animation detail (0 .. 1)", comments)
    return t


def _session(study, comments: bool) -> Table:
    t = tomlkit.table()
    for k, note in _SESSION_NOTES.items():
        _put(t, k, getattr(study, k), note, comments)
    for k in ("anchor_low", "anchor_high"):
        v = getattr(study, k)
        if v is not None:
            t.add(k, v)
        elif comments:
            end = "low" if k.endswith("low") else "high"
            t.add(tomlkit.comment(f"{k} = \"...\"  # the scale's {end} end's label (default: "
                                  "the session language's text)"))
    return t


def _plain(table: dict) -> Table:
    """A resolved [task] or [procedure] (None values left out: their defaults)."""
    t = tomlkit.table()
    for k, v in table.items():
        if v is None:
            continue
        if isinstance(v, dict):
            inline = tomlkit.inline_table()
            inline.update(v)
            v = inline
        t.add(k, v)
    return t


def _kept_text(study) -> str | None:
    """The text of the file the study was read from, if it still reads back to this study."""
    from formats.study import loads_study
    if not study.source or not Path(study.source).is_file():
        return None
    try:
        text = Path(study.source).read_text(encoding="utf-8")
        return text if loads_study(text, study.source) == study else None
    except (OSError, UnicodeDecodeError, ValueError):
        return None


def study_toml(study, comments: bool = True) -> str:
    """The study as TOML text that :func:`formats.study.load_study` reads back to the same
    study (with ``comments``: a comment on every key, and the user's own file where the study
    came unchanged from one)."""
    if comments and (kept := _kept_text(study)) is not None:
        return kept
    doc = _head(study, comments)
    doc.add("render", _render(study, comments))
    conditions = tomlkit.aot()
    for i, cond in enumerate(study.conditions):
        conditions.append(_condition(cond, i == 0, comments))
    if comments:
        doc.add(tomlkit.comment("one table per condition, in presentation-table order"))
    doc.add("conditions", conditions)
    doc.add("session", _session(study, comments))
    if study.equivalence_bound is not None:
        t = tomlkit.table()
        _put(t, "equivalence_bound", study.equivalence_bound,
             'TOST bounds: grade points, or "D dz"', comments)
        doc.add("analysis", t)
    for name in ("task", "procedure"):
        if getattr(study, name) is not None:
            doc.add(name, _plain(getattr(study, name)))
    return tomlkit.dumps(doc)
