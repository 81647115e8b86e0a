"""A study's ``[task]`` and ``[procedure]`` tables: read, checked and resolved (docs/study.md).

``[task]`` says what the observer answers (``kind = "rating" | "2ifc" | "yesno"``, default
``"rating"``, the paper's task); ``[procedure]`` which clip each trial shows, over the
pre-rendered levels of one axis (``kind = "constant" | "staircase" | "quest_plus"``,
``axis = "detail" | "fps"``). :func:`parse_task` and :func:`parse_procedure` return plain dicts
with every default filled in (what ``settings.study`` of the manifest and
``session.json["study"]`` hold), or raise a one-line :class:`FormatError` naming the file, the
key and what was expected. The defaults are defined here once (:data:`TASK_DEFAULTS`,
:func:`staircase_defaults`, :func:`quest_plus_defaults`): ``experiment.procedures`` fills the
same ones into a study dict from elsewhere (tests/test_procedures.py checks that they agree).
"""
from __future__ import annotations

import math

from formats.errors import FormatError
from formats.options import check_option

TASKS = ("rating", "2ifc", "yesno")
PROCEDURES = ("constant", "staircase", "quest_plus")
AXES = ("detail", "fps")
LANGUAGES = ("en", "de")
#: The axis' range (detail: share of the full animation; fps: whole clip frames per second).
AXIS_RANGE = {"detail": (0.0, 1.0), "fps": (1, 60)}

_TASK_KEYS = ("kind", "reference", "blank_ms", "question", "confidence", "confidence_points")
_COMMON = ("kind", "axis", "levels")
_PROC_KEYS = {
    "constant": _COMMON + ("repeats",),
    "staircase": _COMMON + ("trials", "max_trials", "stairs", "start", "n_up", "n_down",
                            "step_sizes", "step_unit", "reversals", "bounds",
                            "apply_initial_rule", "estimate_reversals"),
    "quest_plus": _COMMON + ("trials", "start", "thresholds", "slopes", "lapses", "guess",
                             "threshold_prior", "slope_prior", "lapse_prior"),
}
#: The defaults of a 2ifc or yesno [task] (blank_ms in a 2ifc task only).
TASK_DEFAULTS = {"blank_ms": 500, "question": None, "confidence": False, "confidence_points": 4}
#: The defaults of every [procedure] and of the constant method.
PROCEDURE_DEFAULTS = {"axis": "detail", "repeats": 1, "trials": 50}
#: The defaults of a staircase (max_trials: twice the trials; reversals: one per step size).
STAIRCASE_DEFAULTS = {"n_up": 1, "n_down": 3, "stairs": 1, "estimate_reversals": 6,
                      "step_unit": "index", "apply_initial_rule": True, "start": None}
#: QUEST+'s default grids (the thresholds: 20 steps up to the farthest level).
SLOPES = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
LAPSES = [0.0, 0.01, 0.02, 0.04]
YESNO_GUESS = [0.0, 0.05, 0.1, 0.2]


def default_step_sizes(step_unit: str) -> list:
    """A staircase's step sizes where the study gives none."""
    return [2, 1] if step_unit == "index" else [0.2, 0.1]


def default_thresholds(max_distance: float) -> list[float]:
    """QUEST+'s threshold grid where the study gives none: 20 steps up to the farthest level."""
    return [round(max_distance * (k + 1) / 20, 10) for k in range(20)]


def default_guess(task_kind: str) -> list[float]:
    """QUEST+'s guess rates: 0.5 in a 2ifc task, a grid in a yesno task."""
    return [0.5] if task_kind == "2ifc" else list(YESNO_GUESS)


def _show(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    return repr(v) if isinstance(v, str) else str(v)


def _num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _fail(at: str, key: str, value, expected: str):
    raise FormatError(f"{at} {key} = {_show(value)}: expected {expected}")


def _table(data: dict, name: str, where: str) -> dict | None:
    t = data.get(name)
    if t is not None and not isinstance(t, dict):
        raise FormatError(f"{where}{name} = {_show(t)}: expected a table [{name}]")
    return t


def _unknown(t: dict, keys, at: str, what: str) -> None:
    for k in t:
        check_option(k, keys, f"{at} unknown key", sep=f"{what};")


# ---------------------------------------------------------------------------------------
# [task]
# ---------------------------------------------------------------------------------------
def parse_task(data: dict, where: str = "", axis: str = "detail") -> dict | None:
    """The resolved ``[task]`` table, or None without one (the paper's rating task)."""
    t = _table(data, "task", where)
    if t is None:
        return None
    at = f"{where}[task]"
    _unknown(t, _TASK_KEYS, at, "")
    kind = t.get("kind", "rating")
    if kind not in TASKS:
        _fail(at, "kind", kind, " or ".join(f'"{k}"' for k in TASKS))
    out = {"kind": kind}
    if kind == "rating":
        extra = [k for k in t if k != "kind"]
        if extra:
            raise FormatError(f"{at} {extra[0]} = {_show(t[extra[0]])}: the rating task takes no "
                               f"{extra[0]}; expected kind = \"2ifc\" or \"yesno\" with it")
        return out
    lo, hi = AXIS_RANGE[axis]
    ref = t.get("reference", hi if axis == "detail" else None)
    if ref is not None and (not _num(ref) or not lo <= ref <= hi):
        _fail(at, "reference", ref, f"a {axis} level {lo:g} ... {hi:g} (the reference clip's level)")
    out["reference"] = None if ref is None else float(ref) if axis == "detail" else ref
    if axis == "fps" and ref is not None and not _int(ref):
        _fail(at, "reference", ref, "a whole number of frames per second")
    ms = t.get("blank_ms", TASK_DEFAULTS["blank_ms"])
    if not _num(ms) or not 0 <= ms <= 10000:
        _fail(at, "blank_ms", ms, "milliseconds 0 ... 10000 between the two clips")
    if kind == "2ifc":
        out["blank_ms"] = float(ms) if isinstance(ms, float) else int(ms)
    elif "blank_ms" in t:
        _fail(at, "blank_ms", ms, "no blank_ms in a yesno task (one clip per trial)")
    out["question"] = _question(t.get("question"), at)
    conf = t.get("confidence", TASK_DEFAULTS["confidence"])
    if not isinstance(conf, bool):
        _fail(at, "confidence", conf, "true or false (a confidence rating after each answer)")
    pts = t.get("confidence_points", TASK_DEFAULTS["confidence_points"])
    if not _int(pts) or not 2 <= pts <= 10:
        _fail(at, "confidence_points", pts, "a whole number 2 ... 10")
    out["confidence"] = conf
    out["confidence_points"] = pts
    return out


def _question(q, at: str):
    """None (the session language's text), or {language: text}; a plain text is every language's."""
    if q is None:
        return None
    if isinstance(q, str) and q.strip():
        return {lang: q for lang in LANGUAGES}
    if isinstance(q, dict) and q and all(isinstance(v, str) and v.strip() for v in q.values()):
        bad = [k for k in q if k not in LANGUAGES]
        if bad:
            _fail(at, f"question.{bad[0]}", q[bad[0]], f"a language of {', '.join(LANGUAGES)}")
        return dict(q)
    _fail(at, "question", q, 'a text, or a table of texts per language {en = "...", de = "..."}')


# ---------------------------------------------------------------------------------------
# [procedure]
# ---------------------------------------------------------------------------------------
def procedure_axis(data: dict) -> str:
    """The axis the [procedure] names (for resolving [task] reference before the procedure)."""
    p = data.get("procedure")
    axis = p.get("axis", "detail") if isinstance(p, dict) else "detail"
    return axis if axis in AXES else "detail"


def parse_procedure(data: dict, task: dict | None, where: str = "") -> dict | None:
    """The resolved ``[procedure]`` table, or None without one (every clip once, as today)."""
    p = _table(data, "procedure", where)
    if p is None:
        if task is not None and task["kind"] != "rating":
            raise FormatError(f"{where}[task] kind = {_show(task['kind'])}: no [procedure]; "
                               "expected a [procedure] table with the levels to test")
        return None
    at = f"{where}[procedure]"
    kind = p.get("kind")
    if kind not in PROCEDURES:
        _fail(at, "kind", kind, " or ".join(f'"{k}"' for k in PROCEDURES))
    _unknown(p, _PROC_KEYS[kind], at, f" for kind = {_show(kind)}")
    if task is None or task["kind"] == "rating":
        raise FormatError(f"{at} kind = {_show(kind)}: the rating task has no procedure; expected "
                           '[task] kind = "2ifc" or "yesno"')
    axis = p.get("axis", PROCEDURE_DEFAULTS["axis"])
    if axis not in AXES:
        _fail(at, "axis", axis, " or ".join(f'"{a}"' for a in AXES))
    levels = _levels(p.get("levels"), axis, at)
    ref = task.get("reference")
    if ref is None:
        ref = max(levels)
        task["reference"] = ref
    out = {"kind": kind, "axis": axis, "levels": levels}
    if kind == "constant":
        rep = p.get("repeats", PROCEDURE_DEFAULTS["repeats"])
        if not _int(rep) or not 1 <= rep <= 100:
            _fail(at, "repeats", rep, "a whole number 1 ... 100 (trials per level, sequence and "
                  "condition)")
        out["repeats"] = rep
        return out
    dist = [abs(x - ref) for x in levels]
    if any(x < ref for x in levels) and any(x > ref for x in levels):
        _fail(at, "levels", levels, f"levels on one side of the reference {ref:g} (an adaptive "
              "procedure steps along the distance from it)")
    trials = p.get("trials", PROCEDURE_DEFAULTS["trials"])
    if not _int(trials) or not 1 <= trials <= 1000:
        _fail(at, "trials", trials, "a whole number 1 ... 1000 (trials per condition)")
    out["trials"] = trials
    if kind == "staircase":
        out.update(_staircase(p, levels, trials, at))
    else:
        out.update(_quest_plus(p, levels, max(dist), task["kind"], at))
    return out


def _levels(v, axis: str, at: str) -> list:
    lo, hi = AXIS_RANGE[axis]
    if not isinstance(v, list) or len(v) < 2:
        _fail(at, "levels", v, f"a list of at least 2 {axis} levels, e.g. [0.0, 0.5, 1.0]"
              if axis == "detail" else "a list of at least 2 frame rates, e.g. [5, 10, 20]")
    for x in v:
        ok = _int(x) if axis == "fps" else _num(x)
        if not ok or not lo <= x <= hi:
            _fail(at, "levels", v, f"{'whole numbers' if axis == 'fps' else 'numbers'} "
                  f"{lo:g} ... {hi:g} (level {_show(x)})")
    if len(set(v)) != len(v):
        _fail(at, "levels", v, "each level once")
    return [float(x) for x in v] if axis == "detail" else list(v)


def _level_in(v, levels, at: str, key: str):
    if not _num(v) or not any(abs(v - x) < 1e-9 for x in levels):
        _fail(at, key, v, f"one of the levels {', '.join(f'{x:g}' for x in levels)}")
    return v


def _staircase(p: dict, levels: list, trials: int, at: str) -> dict:
    out = {}
    for k, lo, hi in (("n_up", 1, 10), ("n_down", 1, 10), ("stairs", 1, 8),
                      ("estimate_reversals", 1, 100)):
        v = p.get(k, STAIRCASE_DEFAULTS[k])
        if not _int(v) or not lo <= v <= hi:
            _fail(at, k, v, f"a whole number {lo} ... {hi}")
        out[k] = v
    cap = p.get("max_trials", 2 * trials)
    if not _int(cap) or not trials <= cap <= 2000:
        _fail(at, "max_trials", cap, f"a whole number {trials} (trials) ... 2000")
    out["max_trials"] = cap
    unit = p.get("step_unit", STAIRCASE_DEFAULTS["step_unit"])
    if unit not in ("index", "value"):
        _fail(at, "step_unit", unit, '"index" (steps over the list of levels) or "value" '
              "(steps in axis units, snapped to the nearest level)")
    out["step_unit"] = unit
    steps = p.get("step_sizes", default_step_sizes(unit))
    steps = steps if isinstance(steps, list) else [steps]
    if not steps or not all((_int(s) if unit == "index" else _num(s)) and s > 0 for s in steps):
        _fail(at, "step_sizes", p.get("step_sizes"), "a positive step or a list of them (whole "
              "numbers of levels for step_unit = \"index\")")
    out["step_sizes"] = steps
    rev = p.get("reversals", len(steps))
    if not _int(rev) or not len(steps) <= rev <= 100:
        _fail(at, "reversals", rev, f"a whole number {len(steps)} (the number of step sizes) ... 100")
    out["reversals"] = rev
    b = p.get("bounds", [min(levels), max(levels)])
    if not (isinstance(b, list) and len(b) == 2 and all(_num(x) for x in b) and b[0] < b[1]):
        _fail(at, "bounds", b, "[lowest, highest] level the staircase may reach")
    if not any(b[0] - 1e-9 <= x <= b[1] + 1e-9 for x in levels):
        _fail(at, "bounds", b, "bounds that hold at least one of the levels")
    out["bounds"] = [float(x) for x in b]
    rule = p.get("apply_initial_rule", STAIRCASE_DEFAULTS["apply_initial_rule"])
    if not isinstance(rule, bool):
        _fail(at, "apply_initial_rule", rule, "true or false (1-up/1-down until the first reversal)")
    out["apply_initial_rule"] = rule
    start = p.get("start")
    if start is not None:
        starts = start if isinstance(start, list) else [start]
        if len(starts) != out["stairs"] and isinstance(start, list):
            _fail(at, "start", start, f"one start level per staircase ({out['stairs']})")
        lo, hi = out["bounds"]
        for s in starts:
            if _level_in(s, levels, at, "start") < lo - 1e-9 or s > hi + 1e-9:
                _fail(at, "start", start, f"start levels within bounds {lo:g} ... {hi:g}")
        out["start"] = list(starts) * (1 if isinstance(start, list) else out["stairs"])
    else:
        out["start"] = None
    return out


def _grid(p: dict, key: str, default: list, lo: float, hi: float, at: str) -> list:
    v = p.get(key, default)
    v = v if isinstance(v, list) else [v]
    if not v or not all(_num(x) and lo <= x <= hi for x in v) or len(set(v)) != len(v):
        _fail(at, key, p.get(key), f"a number or a list of distinct numbers {lo:g} ... {hi:g}")
    return [float(x) for x in v]


def _quest_plus(p: dict, levels: list, max_dist: float, task: str, at: str) -> dict:
    if max_dist <= 0:
        _fail(at, "levels", levels, "levels other than the reference")
    out = {"thresholds": _grid(p, "thresholds", default_thresholds(max_dist), 1e-9, 1e9, at),
           "slopes": _grid(p, "slopes", SLOPES, 1e-3, 100.0, at),
           "lapses": _grid(p, "lapses", LAPSES, 0.0, 0.5, at),
           "guess": _grid(p, "guess", default_guess(task), 0.0, 0.99, at)}
    for k, grid in (("threshold_prior", "thresholds"), ("slope_prior", "slopes"),
                    ("lapse_prior", "lapses")):
        w = p.get(k)
        if w is None:
            out[k] = None
            continue
        if not (isinstance(w, list) and len(w) == len(out[grid]) and all(_num(x) and x >= 0
                                                                         for x in w) and sum(w) > 0):
            _fail(at, k, w, f"{len(out[grid])} weights >= 0, one per value of {grid} (not all 0)")
        out[k] = [float(x) for x in w]
    start = p.get("start")
    out["start"] = None if start is None else _level_in(start, levels, at, "start")
    return out


def parse_task_procedure(data: dict, where: str = "") -> tuple[dict | None, dict | None]:
    """``([task], [procedure])`` of a study file's tables, resolved and checked together."""
    task = parse_task(data, where, procedure_axis(data))
    return task, parse_procedure(data, task, where)
