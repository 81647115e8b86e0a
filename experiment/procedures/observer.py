"""A simulated observer with a known psychometric function (``--observer "weibull:..."``).

``p(d) = guess + (1 - guess - lapse) * (1 - exp(-ln 2 * (d / threshold) ** slope))`` of the
distance ``d = |reference - level|``: at ``d = threshold`` p is halfway between the guess rate
and 1 - lapse (psignifit's threshold, about 75 % correct in 2ifc where guess = 0.5); in yesno
``p`` is the chance of answering "reduced" and ``guess`` the false-alarm rate (default 0).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from experiment.errors import SessionError


@dataclass(frozen=True)
class Weibull:
    threshold: float
    slope: float
    lapse: float = 0.0
    guess: float = 0.5

    def p(self, distance: float) -> float:
        d = max(float(distance), 0.0)
        f = 1.0 - math.exp(-math.log(2.0) * (d / self.threshold) ** self.slope)
        return self.guess + (1.0 - self.guess - self.lapse) * f


class WeibullObserver:
    """Answers 1 with probability :meth:`Weibull.p` (its own seeded numpy generator)."""

    def __init__(self, function: Weibull, seed: int):
        self.function = function
        self.rng = np.random.default_rng(seed)

    def respond(self, distance: float) -> int:
        return int(self.rng.random() < self.function.p(distance))


def parse_observer(spec: str, task: str = "2ifc") -> Weibull:
    """``"weibull:threshold=0.35,slope=3,lapse=0.02[,guess=G]"`` -> :class:`Weibull`
    (guess defaults to 0.5 in 2ifc, 0 in yesno); one-line :class:`SessionError` otherwise."""
    expected = 'expected "weibull:threshold=T,slope=B,lapse=L" (T > 0, B > 0, 0 <= L < 0.5)'
    name, _, rest = str(spec).partition(":")
    if name.strip() != "weibull" or not rest:
        raise SessionError(f"--observer {spec!r}: {expected}")
    vals = {"guess": 0.5 if task == "2ifc" else 0.0, "lapse": 0.0}
    for part in rest.split(","):
        k, eq, v = part.partition("=")
        k = k.strip()
        try:
            if not eq or k not in ("threshold", "slope", "lapse", "guess"):
                raise ValueError
            vals[k] = float(v)
        except ValueError:
            raise SessionError(f"--observer {spec!r}: {part.strip()!r} is not a setting; "
                               f"{expected}") from None
    if "threshold" not in vals or "slope" not in vals or not vals["threshold"] > 0 \
            or not vals["slope"] > 0 or not 0 <= vals["lapse"] < 0.5 \
            or not 0 <= vals["guess"] < 1 - vals["lapse"]:
        raise SessionError(f"--observer {spec!r}: {expected}")
    return Weibull(**vals)
