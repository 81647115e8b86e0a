"""The simulated observer, ``"weibull:threshold=T,slope=B,lapse=L[,guess=G]"``, defined once.

The lab session (``--simulate --observer``), ``vrc simulate --observer``, the analysis' true
values and the demo read the same spec into the same function (the online page's port is
experiment/online/web/simulate.js, tested against this in Node)::

    p(d) = guess + (1 - guess - lapse) * (1 - exp(-ln 2 * (d / threshold) ** slope))

of the distance ``d = |reference - level|``: at ``d = threshold`` p is halfway between the
guess rate and 1 - lapse (psignifit's threshold, about 75 % correct in 2ifc where guess =
0.5). In yesno ``p`` is the chance of answering "reduced" and ``guess`` the false-alarm rate.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from formats.errors import FormatError

KEYS = ("threshold", "slope", "lapse", "guess")
#: The guess rate where the spec gives none: chance in 2ifc; no false alarms in yesno.
DEFAULT_GUESS = {"2ifc": 0.5, "yesno": 0.0}
#: The refusal's tail (the online page's port says the same: web/simulate.js).
EXPECTED = 'expected "weibull:threshold=T,slope=B,lapse=L" (T > 0, B > 0, 0 <= L < 0.5)'


@dataclass(frozen=True)
class Weibull:
    """A Weibull psychometric function of the distance from the reference."""

    threshold: float
    slope: float
    lapse: float = 0.0
    guess: float = 0.5

    def p(self, distance: float) -> float:
        """p at one distance (negative distances count as 0)."""
        d = max(float(distance), 0.0)
        f = 1.0 - math.exp(-math.log(2.0) * (d / self.threshold) ** self.slope)
        return self.guess + (1.0 - self.guess - self.lapse) * f

    def p_correct(self, x) -> np.ndarray:
        """p at the distances ``x`` (an array; their absolute values)."""
        x = np.abs(np.asarray(x, float))
        f = 1.0 - np.exp(-math.log(2.0) * (x / self.threshold) ** self.slope)
        return self.guess + (1.0 - self.guess - self.lapse) * f

    def respond(self, x, rng: np.random.Generator) -> np.ndarray:
        """1 (correct, or "reduced") or 0, one draw of ``rng`` per value of ``x``."""
        return rng.random(np.shape(x)) < self.p_correct(x)


def parse_observer(spec: str, task: str = "2ifc", *, error=FormatError) -> Weibull:
    """``"weibull:threshold=0.35,slope=3,lapse=0.02[,guess=G]"`` -> :class:`Weibull` (guess
    by default :data:`DEFAULT_GUESS` of ``task``); one-line ``error`` otherwise."""
    name, _, rest = str(spec).partition(":")
    if name.strip() != "weibull" or not rest:
        raise error(f"--observer {spec!r}: {EXPECTED}")
    vals = {"guess": DEFAULT_GUESS.get(task, 0.5), "lapse": 0.0}
    for part in rest.split(","):
        k, eq, v = part.partition("=")
        k = k.strip()
        try:
            if not eq or k not in KEYS:
                raise ValueError
            vals[k] = float(v)
        except ValueError:
            raise error(f"--observer {spec!r}: {part.strip()!r} is not a setting; "
                        f"{EXPECTED}") from None
    if "threshold" not in vals or "slope" not in vals or not vals["threshold"] > 0 \
            or not vals["slope"] > 0 or not 0 <= vals["lapse"] < 0.5 \
            or not 0 <= vals["guess"] < 1 - vals["lapse"]:
        raise error(f"--observer {spec!r}: {EXPECTED}")
    return Weibull(**vals)
