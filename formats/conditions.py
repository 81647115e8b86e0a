"""The conditions of a study: the paper's names, their features and labels, defined once.

A condition is a set of features. The paper's four (section 5) cross two of them, the running
and the kicking animation: ``none`` (neither), ``run``, ``kick``, ``both``. A study file may name
its own conditions (docs/study.md ``[[conditions]]``) and add the features ``camera``, ``fps``,
``view_span`` and ``detail``; :data:`FEATURE_KEYS` lists every feature a condition table of the
manifest's ``settings.study`` may hold (the analysis crosses every key but the name).

To add a feature: a field of :class:`formats.study.Condition`, its key in :data:`FEATURE_KEYS`
and :data:`formats.study.CONDITION_KEYS`, its check in :func:`formats.study.check_study`, its
value in :meth:`formats.study.Study.to_dict`, and a line in docs/study.md.
"""
from __future__ import annotations

#: The paper's conditions, in its order (1 none, 2 running only, 3 kicking only, 4 both).
PAPER_CONDITIONS: tuple[str, ...] = ("none", "run", "kick", "both")
#: Their features: (running animation, kicking animation).
PAPER_FEATURES: dict[str, tuple[bool, bool]] = {
    "none": (False, False), "run": (True, False), "kick": (False, True), "both": (True, True)}
#: Their labels in tables and figures.
PAPER_LABELS: dict[str, str] = {"none": "no animation", "run": "running only",
                                "kick": "kicking only", "both": "running + kicking"}
#: The features of a condition table in ``settings.study["conditions"]`` (``detail`` only where
#: the study varies it).
FEATURE_KEYS: tuple[str, ...] = ("run", "kick", "camera", "fps", "view_span", "detail")


def paper_features(name: str) -> tuple[bool, bool] | tuple[None, None]:
    """(run, kick) of a paper condition; (None, None) for another name."""
    return PAPER_FEATURES.get(name, (None, None))


def paper_name_of(run, kick) -> str | None:
    """The paper's condition with these (run, kick) features (None if they are not booleans)."""
    for name, flags in PAPER_FEATURES.items():
        if flags == (run, kick):
            return name
    return None


def default_label(run: bool, kick: bool, detail: float = 1.0) -> str:
    """'running + kicking' etc. from the features (table and figure labels)."""
    parts = [w for w, on in (("running", run), ("kicking", kick)) if on]
    text = " + ".join(parts) if parts else "no animation"
    return text + (f" (detail {detail:g})" if detail != 1.0 and parts else "")
