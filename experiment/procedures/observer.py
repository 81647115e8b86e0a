"""A simulated observer with a known psychometric function (``--observer "weibull:..."``).

The function and its spec are defined once in :mod:`formats.observer` (``p(d)`` of the
distance ``d = |reference - level|``, halfway between the guess rate and 1 - lapse at ``d =
threshold``); here the session's answering observer, drawing from its own seeded generator.
"""
from __future__ import annotations


import numpy as np

from experiment.errors import SessionError
from formats.observer import Weibull, parse_observer as _parse

__all__ = ["Weibull", "WeibullObserver", "parse_observer"]


class WeibullObserver:
    """Answers 1 with probability :meth:`Weibull.p` (its own seeded numpy generator)."""

    def __init__(self, function: Weibull, seed: int):
        self.function = function
        self.rng = np.random.default_rng(seed)

    def respond(self, distance: float) -> int:
        return int(self.rng.random() < self.function.p(distance))


def parse_observer(spec: str, task: str = "2ifc") -> Weibull:
    """``"weibull:threshold=0.35,slope=3,lapse=0.02[,guess=G]"`` -> :class:`Weibull`
    (:func:`formats.observer.parse_observer`); one-line :class:`SessionError` otherwise."""
    return _parse(spec, task, error=SessionError)
