"""The study behind the data: its conditions and grade scale, from the data's own files.

``analysis`` imports neither ``experiment`` nor ``stimuli``: the study is the plain dict that
the build wrote into the stimulus set's manifest (``settings.study``) and the session copied
into ``session.json["study"]`` (docs/study.md). Where it comes from, in this order:

1. ``session.json["study"]`` beside a participant's trials.csv;
2. the stimulus set's ``manifest.json`` (``--stimuli DIR``): ``settings.study``, else its
   ``settings.conditions`` with the paper's grade scale (a set from before study files);
3. the paper's study: :data:`analysis.defaults.CONDITIONS`, grades 0..12.
"""
from __future__ import annotations

import json
from pathlib import Path

from analysis import defaults
from analysis.errors import AnalysisError
from formats.errors import FormatError
from formats.study import equivalence_bound_value, paper_study_dict
from formats.tasks import TASKS


def paper_study(conditions=None) -> dict:
    """The paper's study (or its ``conditions`` only, for an older set that named them): the
    names, features and grade scale of :func:`formats.study.paper_study_dict`."""
    d = paper_study_dict(conditions)
    return {"name": d["name"],
            "conditions": [{k: v for k, v in c.items() if k in ("name", "run", "kick")
                            and v is not None} for c in d["conditions"]],
            "session": {k: d["session"][k] for k in ("grade_min", "grade_max")}}


def _read_json(path: Path) -> dict | None:
    try:
        d = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    return d if isinstance(d, dict) else None


def check_study(study, where: str) -> dict:
    """The study dict if it names its conditions (each once) and a sane grade scale."""
    if not isinstance(study, dict):
        raise AnalysisError(f"{where}: the study is {type(study).__name__}, expected a table")
    conds = study.get("conditions")
    if not isinstance(conds, list) or not conds or not all(
            isinstance(c, dict) and isinstance(c.get("name"), str) for c in conds):
        raise AnalysisError(f"{where}: the study's conditions: expected a list of "
                            "{name, run, kick, ...} tables")
    names = [c["name"] for c in conds]
    if len(set(names)) != len(names):
        raise AnalysisError(f"{where}: the study names a condition twice ({', '.join(names)})")
    kind = task_of(study)["kind"]
    if kind not in TASKS:
        raise AnalysisError(f"{where}: the study's [task] kind = {kind!r}: expected one of "
                            f"{', '.join(TASKS)}")
    lo, hi = grade_range(study)
    if not lo < hi:
        raise AnalysisError(f"{where}: the study's grade_min {lo:g} is not below grade_max {hi:g}")
    return study


def study_of_manifest_file(manifest_path: str | Path) -> tuple[dict | None, str]:
    """``settings.study`` of a manifest (or its ``settings.conditions``), and where from."""
    m = _read_json(Path(manifest_path))
    if m is None:
        return None, ""
    settings = m.get("settings") or {}
    if isinstance(settings.get("study"), dict):
        src = f"{manifest_path} (settings.study)"
        return check_study(settings["study"], src), src
    if isinstance(settings.get("conditions"), list) and settings["conditions"]:
        return paper_study(settings["conditions"]), f"{manifest_path} (settings.conditions)"
    return None, ""


def study_for_file(trials_path: str | Path, manifest_path: str | Path | None = None
                   ) -> tuple[dict, str]:
    """The study one trials.csv was collected under, and the file it came from."""
    sp = Path(trials_path).parent / "session.json"
    if sp.is_file():
        info = _read_json(sp)
        if info is not None and isinstance(info.get("study"), dict):
            return check_study(info["study"], str(sp)), str(sp)
    if manifest_path is not None and Path(manifest_path).name == "manifest.json":
        st, src = study_of_manifest_file(manifest_path)
        if st is not None:
            return st, src
    return paper_study(), "the paper's design (no study recorded)"


def task_of(study: dict) -> dict:
    """The study's ``[task]`` as the build resolved it; ``{"kind": "rating"}`` without one."""
    t = study.get("task") if isinstance(study, dict) else None
    return dict(t) if isinstance(t, dict) and "kind" in t else {"kind": "rating"}


def procedure_of(study: dict) -> dict | None:
    """The study's ``[procedure]`` (kind, axis, levels, ...) as the build resolved it, or None."""
    p = study.get("procedure") if isinstance(study, dict) else None
    return dict(p) if isinstance(p, dict) else None


def condition_names(study: dict) -> list[str]:
    """The study's condition names, in presentation-table order."""
    return [c["name"] for c in study["conditions"]]


def grade_range(study: dict) -> tuple[float, float]:
    """(grade_min, grade_max) of the study's grade scale (the paper's 0..12 where unset)."""
    sess = study.get("session") or {}
    lo, hi = sess.get("grade_min"), sess.get("grade_max")
    return (float(defaults.GRADE_MIN if lo is None else lo),
            float(defaults.GRADE_MAX if hi is None else hi))


def equivalence_bound(study: dict, where: str = "the study") -> tuple[float, str, str]:
    """``[analysis] equivalence_bound`` of a study: (value, unit "grade points" or "dz", where from).

    A number is in grade points, a text "D dz" a standardised paired difference; unset, the
    default: :data:`analysis.defaults.EQUIVALENCE_BOUND_SHARE` of the grade scale's range.

    Examples
    --------
    >>> equivalence_bound({"analysis": {"equivalence_bound": 0.5}})
    (0.5, 'grade points', 'the study')
    >>> equivalence_bound({"conditions": []})[:2]
    (1.0, 'grade points')
    """
    v = (study.get("analysis") or {}).get("equivalence_bound") if isinstance(study, dict) else None
    src = where
    if v is None:
        lo, hi = grade_range(study if isinstance(study, dict) else {})
        v = (hi - lo) * defaults.EQUIVALENCE_BOUND_SHARE
        src = f"the default, {defaults.EQUIVALENCE_BOUND_SHARE:.3g} of the grade scale {lo:g}..{hi:g}"
    try:
        num, dz = equivalence_bound_value(v)
    except FormatError:
        raise AnalysisError(f"{where}: [analysis] equivalence_bound = {v!r}: expected a positive "
                            f'number (grade points) or a text like "0.5 dz"') from None
    return num, ("dz" if dz else "grade points"), src
