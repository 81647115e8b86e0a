"""The study a session runs: read from the stimulus set (its manifest's ``settings.study``).

``experiment`` does not import ``stimuli``: the study arrives as the plain dict that
``stimuli.stimset.study.Study.to_dict`` wrote into the manifest (docs/study.md). A set built
before studies existed (format_version 1 without ``settings.study``) means the paper's study:
its conditions (``settings.conditions``, default none/run/kick/both), 0..12 grades, 10
practice trials and a break every 16 trials (:data:`experiment.defaults`).
"""
from __future__ import annotations

from experiment import defaults
from experiment.errors import SessionError
from formats.conditions import FEATURE_KEYS
from formats.study import PAPER_SESSION, paper_study_dict

#: The keys of a condition table the session reads (formats.conditions).
CONDITION_KEYS = ("name",) + FEATURE_KEYS[:5]


def paper_study(conditions=None) -> dict:
    """The paper's study as a study dict (what an old set without ``settings.study`` means;
    :func:`formats.study.paper_study_dict`)."""
    return paper_study_dict(conditions)


def study_of(manifest: dict, where: str = "manifest.json") -> dict:
    """The study of a stimulus set's manifest (checked), or the paper's for an older set."""
    settings = manifest.get("settings") or {}
    study = settings.get("study")
    if study is None:
        return paper_study(settings.get("conditions"))
    if not isinstance(study, dict):
        raise SessionError(f"{where}: settings.study is {type(study).__name__}, expected a table")
    conds = study.get("conditions")
    if not isinstance(conds, list) or len(conds) < 1:
        raise SessionError(f"{where}: settings.study.conditions: expected a list of conditions")
    names = []
    for i, c in enumerate(conds):
        if not isinstance(c, dict) or not isinstance(c.get("name"), str):
            raise SessionError(f"{where}: settings.study.conditions[{i}]: expected a table with "
                               "a name")
        names.append(c["name"])
    if len(set(names)) != len(names):
        raise SessionError(f"{where}: settings.study.conditions: a condition name twice "
                           f"({', '.join(names)}); expected each once")
    sess = study.get("session") or {}
    gmin, gmax = sess.get("grade_min", defaults.GRADE_MIN), sess.get("grade_max", defaults.GRADE_MAX)
    if not (isinstance(gmin, int) and isinstance(gmax, int)) or gmin >= gmax:
        raise SessionError(f"{where}: settings.study.session grade_min = {gmin!r}, grade_max = "
                           f"{gmax!r}: expected whole numbers with grade_min < grade_max")
    check_task(study, where)
    return study


def check_task(study: dict, where: str) -> None:
    """The study's [task] and [procedure] (2ifc, yesno; docs/study.md), if any, resolve."""
    from experiment.procedures.spec import procedure_of, task_of   # procedures import design
    try:
        task_of(study)
        procedure_of(study)
    except SessionError as exc:
        raise SessionError(f"{where}: settings.{exc}") from None


def condition_names(study: dict) -> list[str]:
    """The study's condition names in presentation-table order."""
    return [c["name"] for c in study["conditions"]]


def session_setting(study: dict, key: str):
    """A [session] value of the study, else the paper's default."""
    v = (study.get("session") or {}).get(key)
    return PAPER_SESSION[key] if v is None else v


def grade_range(study: dict) -> tuple[int, int]:
    return int(session_setting(study, "grade_min")), int(session_setting(study, "grade_max"))


def anchors(study: dict, texts: dict) -> tuple[str, str]:
    """The grade scale's end labels: the study's, else the session language's."""
    lo, hi = session_setting(study, "anchor_low"), session_setting(study, "anchor_high")
    return (lo if lo is not None else texts["anchor_low"],
            hi if hi is not None else texts["anchor_high"])


def simulated_condition_effect(study: dict) -> dict[str, float]:
    """The simulated participant's effect of each condition, from its animation features: a
    condition with running and kicking off gets the paper's 'none' effect, and so on (so a
    study of other names or cameras still gives the analysis an effect to find)."""
    by_features = {tuple(v): defaults.SIM_CONDITION_EFFECT[k]
                   for k, v in defaults.CONDITION_FEATURES.items()}
    out = {}
    for c in study["conditions"]:
        feats = (c.get("run"), c.get("kick"))
        out[c["name"]] = by_features.get(feats, defaults.SIM_CONDITION_EFFECT.get(c["name"], 0.0))
    return out
