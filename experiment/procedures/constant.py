"""The method of constant stimuli: every level x repeats x sequences x conditions, shuffled.

The list is built in a fixed order (conditions in the study's order, sequences in the set's
order, levels as the study lists them, then the repeats) and shuffled with
``rng.permutation(N)``, the same draw as today's main-trial order (experiment/design.py); for
2ifc one ``rng.random()`` per trial then places the test clip (first or second, in the shuffled
order). The answers change nothing: the whole order is known from the seed and the ID.
"""
from __future__ import annotations

from experiment.procedures.base import Pick, Procedure


class ConstantStimuli(Procedure):
    """Method of constant stimuli (``[procedure] kind = "constant"``)."""

    kind = "constant"

    def __init__(self, *args):
        super().__init__(*args)
        rep = int(self.proc.get("repeats", 1))
        plan = [(c, q, x) for c in self.conditions for q in self.sequences for x in self.levels
                for _ in range(rep)]
        order = self.rng.permutation(len(plan))
        self.plan = []
        for k, i in enumerate(order, start=1):
            c, q, x = plan[int(i)]
            self.plan.append(Pick(n=k, condition=c, sequence_id=q, level=x,
                                  distance=self.distance(x), stair_id=c,
                                  test_interval=self.draw_interval()))

    def _next(self) -> Pick | None:
        return self.plan[self.done] if self.done < len(self.plan) else None

    def _add(self, response: int) -> None:
        pass        # the order does not depend on the answers

    @property
    def planned(self) -> tuple[int, int]:
        return len(self.plan), len(self.plan)
