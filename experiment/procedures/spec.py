"""The task and procedure of a study dict, with every default resolved (docs/study.md).

``experiment`` does not import ``stimuli``: the build checked the study file
(``formats/tasks.py``) and wrote the resolved tables into ``settings.study``. A study
dict from elsewhere (a test, an older set, a hand-made dict) gets the same defaults here;
tests/test_procedures.py checks that the two agree on every example study.
"""
from __future__ import annotations

from experiment.errors import SessionError
from formats.tasks import (AXES, LAPSES, PROCEDURE_DEFAULTS, PROCEDURES, SLOPES,
                           STAIRCASE_DEFAULTS, TASK_DEFAULTS, TASKS, default_guess,
                           default_step_sizes, default_thresholds)
from formats.options import check_option

#: The default question of each task, per session language.
QUESTIONS = {
    "2ifc": {"en": "In which clip did the players move more naturally?",
             "de": "In welchem Clip bewegten sich die Spieler natürlicher?"},
    "yesno": {"en": "Was the animation complete or reduced?",
              "de": "War die Animation vollständig oder reduziert?"},
}


def task_of(study: dict) -> dict:
    """The study's ``[task]`` resolved; the paper's rating task where it has none."""
    t = dict(study.get("task") or {"kind": "rating"})
    kind = t.setdefault("kind", "rating")
    check_option(kind, TASKS, f"study {study.get('name', '?')}: [task] kind =", error=SessionError)
    if kind == "rating":
        return t
    proc = study.get("procedure") or {}
    if t.get("reference") is None:
        t["reference"] = 1.0 if proc.get("axis", "detail") == "detail" else max(proc["levels"])
    for k, v in TASK_DEFAULTS.items():
        if k != "blank_ms" or kind == "2ifc":
            t.setdefault(k, v)
    return t


def question(task: dict, language: str) -> str:
    """The question of a 2ifc or yesno task in a session language (the study's, else ours)."""
    q = task.get("question") or {}
    return q.get(language) or q.get("en") or QUESTIONS[task["kind"]].get(language) \
        or QUESTIONS[task["kind"]]["en"]


def procedure_of(study: dict) -> dict | None:
    """The study's ``[procedure]`` resolved, or None (every clip once, the paper's design)."""
    p = study.get("procedure")
    if p is None:
        return None
    where = f"study {study.get('name', '?')}: [procedure]"
    p = dict(p)
    check_option(p.get("kind"), PROCEDURES, f"{where} kind =", error=SessionError)
    if p.setdefault("axis", PROCEDURE_DEFAULTS["axis"]) not in AXES:
        raise SessionError(f"{where} axis = {p['axis']!r}: expected detail or fps")
    levels = p.get("levels")
    if not isinstance(levels, list) or len(levels) < 2 or len(set(levels)) != len(levels):
        raise SessionError(f"{where} levels = {levels!r}: expected a list of at least 2 distinct levels")
    task = task_of(study)
    if task["kind"] == "rating":
        raise SessionError(f"{where}: the rating task has no procedure; expected [task] kind "
                           "2ifc or yesno")
    if p["kind"] == "constant":
        p.setdefault("repeats", PROCEDURE_DEFAULTS["repeats"])
        return p
    p.setdefault("trials", PROCEDURE_DEFAULTS["trials"])
    if p["kind"] == "staircase":
        _staircase_defaults(p)
    else:
        dmax = max(abs(x - task["reference"]) for x in levels)
        p.setdefault("thresholds", default_thresholds(dmax))
        p.setdefault("slopes", list(SLOPES))
        p.setdefault("lapses", list(LAPSES))
        p.setdefault("guess", default_guess(task["kind"]))
        for k in ("thresholds", "slopes", "lapses", "guess"):
            p[k] = [float(x) for x in (p[k] if isinstance(p[k], list) else [p[k]])]
        for k in ("threshold_prior", "slope_prior", "lapse_prior", "start"):
            p.setdefault(k, None)
    return p


def _staircase_defaults(p: dict) -> None:
    p.setdefault("max_trials", 2 * p["trials"])
    for k, v in STAIRCASE_DEFAULTS.items():
        p.setdefault(k, v)
    p.setdefault("step_sizes", default_step_sizes(p["step_unit"]))
    if not isinstance(p["step_sizes"], list):
        p["step_sizes"] = [p["step_sizes"]]
    p.setdefault("reversals", len(p["step_sizes"]))
    p.setdefault("bounds", [float(min(p["levels"])), float(max(p["levels"]))])
    if p["start"] is not None and not isinstance(p["start"], list):
        p["start"] = [p["start"]] * p["stairs"]
