"""Staircases: PsychoPy's ``data.StairHandler`` (n-up/n-down, step sizes, reversals), one or
several per condition, interleaved by ``MultiStairHandler`` (interleave.py).

The staircase walks the levels within ``bounds`` ordered by their distance from the reference
(the ladder: index 0 = the hardest, closest to the reference; the last = the easiest). A correct
(2ifc) or "reduced" (yesno) answer counts as PsychoPy's 1 and, after ``n_down`` of them, steps
down the ladder (harder); ``n_up`` 0s step up. ``step_unit = "index"`` (default): PsychoPy's
``stepType="lin"`` on the ladder's index, so every step lands on a level; ``"value"``: lin steps
in axis units on the distance, snapped to the nearest level after each answer. The running
estimate is the mean distance of the last ``estimate_reversals`` reversals.
"""
from __future__ import annotations

import math

import numpy as np

from experiment.errors import SessionError
from experiment.procedures.interleave import Adaptive


class Staircase(Adaptive):
    """``[procedure] kind = "staircase"``."""

    kind = "staircase"
    stair_type = "simple"

    def _ladder(self) -> None:
        lo, hi = self.proc["bounds"]
        inside = [x for x in self.levels if lo - 1e-9 <= x <= hi + 1e-9]
        if not inside:
            raise SessionError(f"[procedure] bounds = {self.proc['bounds']}: no level inside; "
                               "expected bounds that hold at least one level")
        self.ladder = sorted(inside, key=self.distance)
        self.ladder_d = np.array([self.distance(x) for x in self.ladder])
        self.by_index = self.proc.get("step_unit", "index") == "index"

    def _stairs(self):
        self._ladder()
        p, n = self.proc, int(self.proc.get("stairs", 1))
        last = len(self.ladder) - 1
        if p.get("start"):
            starts = [self._rung(x) for x in p["start"]]
        else:       # from the easiest level; several: spread from the easiest to the hardest
            starts = [last - round(k * last / (n - 1)) if n > 1 else last for k in range(n)]
        out = []
        for c in self.conditions:
            for k in range(n):
                sid = c if n == 1 else f"{c}/{k + 1}"
                by_i = self.by_index
                start = float(starts[k]) if by_i else float(self.ladder_d[starts[k]])
                kw = {"label": sid, "startVal": start,
                      "nTrials": self._min_trials(), "nReversals": int(p["reversals"]),
                      "stepSizes": list(p["step_sizes"]), "nUp": int(p["n_up"]),
                      "nDown": int(p["n_down"]), "stepType": "lin",
                      "minVal": 0.0 if by_i else float(self.ladder_d[0]),
                      "maxVal": float(last) if by_i else float(self.ladder_d[-1]),
                      "applyInitialRule": bool(p["apply_initial_rule"]), "autoLog": False}
                out.append((sid, c, kw))
        return out

    def _rung(self, level) -> int:
        for i, x in enumerate(self.ladder):
            if abs(x - float(level)) < 1e-9:
                return i
        raise SessionError(f"[procedure] start = {level}: not a level within bounds "
                           f"{self.proc['bounds']}; expected one of {self.ladder}")

    def _per_stair(self, total: int) -> int:
        return math.ceil(total / int(self.proc.get("stairs", 1)))

    def _min_trials(self) -> int:
        return self._per_stair(int(self.proc["trials"]))

    def _cap(self) -> int:
        return self._per_stair(int(self.proc["max_trials"]))

    def rung_of(self, value) -> int:
        if self.by_index:
            return int(min(max(round(float(value)), 0), len(self.ladder) - 1))
        return int(np.argmin(np.abs(self.ladder_d - float(value))))

    def level_of(self, value) -> float:
        return self.ladder[self.rung_of(value)]

    def _after_response(self, stair) -> None:
        if not self.by_index:       # snap the next value to the nearest level's distance
            stair._nextIntensity = float(self.ladder_d[self.rung_of(stair._nextIntensity)])

    def estimate(self, stair_id: str) -> float | None:
        h = self.handler.get(stair_id)
        if h is None or not h.reversalIntensities:
            return None
        last = h.reversalIntensities[-int(self.proc["estimate_reversals"]):]
        return float(np.mean([self.ladder_d[self.rung_of(v)] for v in last]))
