"""The task and procedure of a study dict, with every default resolved (docs/study.md).

``experiment`` does not import ``stimuli``: the build checked the study file
(``stimuli/stimset/tasks.py``) and wrote the resolved tables into ``settings.study``. A study
dict from elsewhere (a test, an older set, a hand-made dict) gets the same defaults here;
tests/test_procedures.py checks that the two agree on every example study.
"""
from __future__ import annotations

from experiment.errors import SessionError
from formats.options import check_option

TASKS = ("rating", "2ifc", "yesno")
PROCEDURES = ("constant", "staircase", "quest_plus")
AXES = ("detail", "fps")
#: The default question of each task, per session language.
QUESTIONS = {
    "2ifc": {"en": "In which clip did the players move more naturally?",
             "de": "In welchem Clip bewegten sich die Spieler natürlicher?"},
    "yesno": {"en": "Was the animation complete or reduced?",
              "de": "War die Animation vollständig oder reduziert?"},
}
_SLOPES = [1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0]
_LAPSES = [0.0, 0.01, 0.02, 0.04]
_YESNO_GUESS = [0.0, 0.05, 0.1, 0.2]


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
    if kind == "2ifc":
        t.setdefault("blank_ms", 500)
    t.setdefault("question", None)
    t.setdefault("confidence", False)
    t.setdefault("confidence_points", 4)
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
    if p.setdefault("axis", "detail") not in AXES:
        raise SessionError(f"{where} axis = {p['axis']!r}: expected detail or fps")
    levels = p.get("levels")
    if not isinstance(levels, list) or len(levels) < 2 or len(set(levels)) != len(levels):
        raise SessionError(f"{where} levels = {levels!r}: expected a list of at least 2 distinct levels")
    task = task_of(study)
    if task["kind"] == "rating":
        raise SessionError(f"{where}: the rating task has no procedure; expected [task] kind "
                           "2ifc or yesno")
    if p["kind"] == "constant":
        p.setdefault("repeats", 1)
        return p
    p.setdefault("trials", 50)
    if p["kind"] == "staircase":
        _staircase_defaults(p)
    else:
        dmax = max(abs(x - task["reference"]) for x in levels)
        p.setdefault("thresholds", [round(dmax * (k + 1) / 20, 10) for k in range(20)])
        p.setdefault("slopes", list(_SLOPES))
        p.setdefault("lapses", list(_LAPSES))
        p.setdefault("guess", [0.5] if task["kind"] == "2ifc" else list(_YESNO_GUESS))
        for k in ("thresholds", "slopes", "lapses", "guess"):
            p[k] = [float(x) for x in (p[k] if isinstance(p[k], list) else [p[k]])]
        for k in ("threshold_prior", "slope_prior", "lapse_prior", "start"):
            p.setdefault(k, None)
    return p


def _staircase_defaults(p: dict) -> None:
    for k, v in (("max_trials", 2 * p["trials"]), ("stairs", 1), ("n_up", 1), ("n_down", 3),
                 ("step_unit", "index"), ("apply_initial_rule", True),
                 ("estimate_reversals", 6), ("start", None)):
        p.setdefault(k, v)
    p.setdefault("step_sizes", [2, 1] if p["step_unit"] == "index" else [0.2, 0.1])
    if not isinstance(p["step_sizes"], list):
        p["step_sizes"] = [p["step_sizes"]]
    p.setdefault("reversals", len(p["step_sizes"]))
    p.setdefault("bounds", [float(min(p["levels"])), float(max(p["levels"]))])
    if p["start"] is not None and not isinstance(p["start"], list):
        p["start"] = [p["start"]] * p["stairs"]
