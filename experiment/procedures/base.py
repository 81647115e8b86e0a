"""What every procedure shares: the trial it picks, the fields it writes, its random numbers.

A procedure picks the main trials of a 2ifc or yesno study one at a time
(:meth:`Procedure.next_trial`), learns the answer (:meth:`Procedure.add_response`: 1 = correct
in 2ifc, 1 = "reduced" in yesno) and says what to write on the trial row
(:meth:`Procedure.row_fields`, the columns :data:`COLUMNS`, docs/trials.md). Every random
choice (the constant method's order, the interleaving, the sequence shown, the 2ifc interval)
comes from one ``numpy.random.default_rng(participant seed)`` (experiment/design.py), drawn in
a fixed order, so a procedure's choices are a pure function of (experiment seed, participant,
answers): :func:`experiment.procedures.rebuild` replays the answers and is exactly where an
uninterrupted session would be, and the online twin (numpy_random.js: PCG64) can draw the same.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from experiment.design import participant_seed
from experiment.errors import SessionError
from formats.trials import PROCEDURE_COLUMNS

#: The trial-row columns a procedure fills (docs/trials.md: written by procedure-based tasks).
COLUMNS = PROCEDURE_COLUMNS


@dataclass(frozen=True)
class Pick:
    """One trial a procedure chose. ``level`` is the test clip's level on the axis, ``distance``
    ``|reference - level|`` (what the psychometric function is of); ``test_interval`` is 1 or 2
    (which clip of a 2ifc trial is the test clip) and None in yesno; ``n`` numbers the
    procedure's trials 1..; ``stair_id`` is the condition, or ``condition/k`` for the k-th of
    several interleaved staircases."""

    n: int
    condition: str
    sequence_id: str
    level: float
    distance: float
    stair_id: str
    test_interval: int | None


def procedure_rng(experiment_seed: int, participant: str) -> np.random.Generator:
    """The participant's generator (the seed of experiment/design.py, recorded in session.json)."""
    return np.random.default_rng(participant_seed(experiment_seed, participant))


def fmt(v) -> str:
    """A number as a trial-row cell ('' for none): shortest round-trip text."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return ""
    if isinstance(v, (int, np.integer)) and not isinstance(v, bool):
        return str(int(v))
    return repr(float(v))


class Procedure(ABC):
    """The interface of the three procedures (constant, staircase, quest_plus)."""

    kind = ""

    def __init__(self, study: dict, task: dict, proc: dict, sequences: list[str],
                 rng: np.random.Generator):
        if not sequences:
            raise SessionError("the stimulus set has no sequences; expected at least one")
        self.study, self.task, self.proc = study, task, proc
        self.sequences = list(sequences)
        self.conditions = [c["name"] for c in study["conditions"]]
        # detail levels are numbers 0 ... 1; fps levels whole frame rates (written as such)
        num = float if proc.get("axis", "detail") == "detail" else int
        self.reference = num(task["reference"])
        self.levels = [num(x) for x in proc["levels"]]
        self.rng = rng
        self.pending: Pick | None = None
        self.done = 0

    # -- the interface -------------------------------------------------------------------
    def next_trial(self) -> Pick | None:
        """The next trial (the same one until it is answered), or None when all are done."""
        if self.pending is None:
            self.pending = self._next()
        return self.pending

    def add_response(self, response) -> None:
        """The answer to the pending trial: 1/True (2ifc correct, yesno "reduced") or 0/False."""
        if self.pending is None:
            raise SessionError("add_response without a pending trial; call next_trial first")
        if response not in (0, 1):
            raise SessionError(f"response {response!r}: expected 1 (correct / reduced) or 0")
        self._add(int(response))
        self.pending = None
        self.done += 1

    def estimate(self, stair_id: str) -> float | None:
        """The running threshold estimate of a staircase or condition (a distance), or None."""
        return None

    def estimates(self) -> dict[str, float | None]:
        """Every stair's (or condition's) running estimate."""
        return {}

    def row_fields(self, pick: Pick, response) -> dict[str, str]:
        """The :data:`COLUMNS` of a trial row, as text (after :meth:`add_response`)."""
        return {"procedure": self.kind, "axis": self.proc["axis"], "intensity": fmt(pick.level),
                "distance": fmt(pick.distance), "stair_id": pick.stair_id,
                "test_interval": fmt(pick.test_interval), "response": fmt(int(response)),
                "estimate": fmt(self.estimate(pick.stair_id))}

    @property
    @abstractmethod
    def planned(self) -> tuple[int, int]:
        """(fewest, most) main trials this procedure may run."""

    # -- shared helpers ------------------------------------------------------------------
    def distance(self, level):
        return abs(self.reference - level)

    def draw_interval(self) -> int | None:
        """2ifc: which clip is the test clip (1 or 2, one rng.random() per trial); yesno: None."""
        if self.task["kind"] != "2ifc":
            return None
        return 1 if self.rng.random() < 0.5 else 2

    @abstractmethod
    def _next(self) -> Pick | None:
        """The next trial's pick (None when the procedure is done)."""

    @abstractmethod
    def _add(self, response: int) -> None:
        """Take the answer to the last pick."""
