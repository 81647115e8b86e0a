"""Adaptive procedures: PsychoPy's ``data.MultiStairHandler`` interleaving one handler per
condition (or several staircases per condition), with the participant's random numbers.

PsychoPy draws each pass's order of the running handlers (``method="random"``: every running
handler once per pass, shuffled) from ``self._rng``, a legacy ``RandomState``. :class:`_Interleaved`
hands it the participant's PCG64 ``Generator`` instead: ``Generator.shuffle`` of a list draws
exactly as ``Generator.permutation`` (one ``random_interval`` per element), which the online
twin's numpy_random.js already ports. Then, per trial: the pass order (when a pass starts),
the sequence (each handler walks its own ``rng.permutation(n_sequences)``, a new one when it
is used up), and for 2ifc the test clip's interval (``rng.random() < 0.5``: first).
"""
from __future__ import annotations

import contextlib
from abc import abstractmethod
import warnings

from experiment.procedures.base import Pick, Procedure


@contextlib.contextmanager
def quiet_psychopy():
    """PsychoPy's QUEST+ logs a 'being tested' notice and warns about the MultiStairHandler's
    'label' key on every construction; neither is news to a participant's session log."""
    from psychopy import logging as plog
    level = plog.console.level
    plog.console.setLevel(plog.CRITICAL + 1)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            yield
            plog.flush()        # PsychoPy writes its log at flush: while the console is quiet
    finally:
        plog.console.setLevel(level)


def interleaved(rng, stair_type: str, conditions: list[dict], n_trials: int):
    """A ``MultiStairHandler`` whose pass order comes from ``rng`` (see the module docstring)."""
    from psychopy.data import MultiStairHandler

    class _Interleaved(MultiStairHandler):
        @property
        def _rng(self):
            return rng

        @_rng.setter
        def _rng(self, _legacy):
            pass        # PsychoPy's RandomState(randomSeed): replaced by the participant's

    with quiet_psychopy():
        return _Interleaved(stairType=stair_type, method="random", conditions=conditions,
                            nTrials=n_trials, autoLog=False)


class Adaptive(Procedure):
    """The shared part of the staircase and QUEST+: interleaving, sequences, trial caps."""

    stair_type = ""

    def __init__(self, *args):
        super().__init__(*args)
        self.stairs = self._stairs()            # [(stair_id, condition, handler kwargs)]
        self.condition_of = {sid: c for sid, c, _ in self.stairs}
        self.cap = self._cap()                  # most trials per stair
        self.queue: dict[str, list[int]] = {sid: [] for sid, _, _ in self.stairs}
        self.multi = interleaved(self.rng, self.stair_type, [kw for _, _, kw in self.stairs],
                                 self._min_trials())
        self.handler = {h.condition["label"]: h for h in self.multi.staircases}

    def _next(self) -> Pick | None:
        try:
            value, cond = next(self.multi)
        except StopIteration:
            return None
        sid = cond["label"]
        if not self.queue[sid]:
            self.queue[sid] = [int(i) for i in self.rng.permutation(len(self.sequences))]
        seq = self.sequences[self.queue[sid].pop(0)]
        level = self.level_of(value)
        return Pick(n=self.done + 1, condition=self.condition_of[sid], sequence_id=seq,
                    level=level, distance=self.distance(level), stair_id=sid,
                    test_interval=self.draw_interval())

    def _add(self, response: int) -> None:
        stair = self.multi.currentStaircase
        self.multi.addResponse(response)
        self._after_response(stair)
        if stair in self.multi.runningStaircases and len(stair.data) >= self.cap:
            stair.finished = True               # its trials are done: out of the passes
            self.multi.runningStaircases.remove(stair)

    def _after_response(self, stair) -> None:
        pass

    def estimates(self) -> dict[str, float | None]:
        return {sid: self.estimate(sid) for sid, _, _ in self.stairs}

    @property
    def planned(self) -> tuple[int, int]:
        return len(self.stairs) * self._min_trials(), len(self.stairs) * self.cap

    # -- per procedure -------------------------------------------------------------------
    @abstractmethod
    def _stairs(self) -> list[tuple[str, str, dict]]:
        """(stair id, condition, settings) of each interleaved stair."""

    @abstractmethod
    def _min_trials(self) -> int:
        """The fewest trials one stair may run."""

    @abstractmethod
    def _cap(self) -> int:
        """The most trials one stair may run."""

    @abstractmethod
    def level_of(self, value) -> float:
        """The set's level for a handler's intensity."""
