"""QUEST+: PsychoPy's ``data.QuestPlusHandler`` (the ``questplus`` package) per condition,
interleaved by ``MultiStairHandler`` (interleave.py).

The stimulus domain is the levels' distances from the reference; the parameter grid and its
prior are the study's ``thresholds``, ``slopes``, ``lapses`` (weights ``threshold_prior``,
``slope_prior``, ``lapse_prior``, uniform where unset) and ``guess`` (2ifc: 0.5; yesno: the
false-alarm rates to consider). The function is questplus' linear Weibull
``p = 1 - lapse - (1 - guess - lapse) exp(-(x / t)^slope)``; the next stimulus minimises the
expected entropy (deterministic: no random numbers). The running estimate is the posterior
mean, reported as the distance where p is halfway between guess and 1 - lapse (psignifit's
threshold, as the analysis defines it): ``t * ln(2)^(1 / slope)``.
"""
from __future__ import annotations

import math

import numpy as np

from experiment.procedures.interleave import Adaptive


def halfway_threshold(t: float, slope: float) -> float:
    """The distance where questplus' Weibull (scale t, slope) is halfway up."""
    return float(t) * math.log(2.0) ** (1.0 / float(slope))


class QuestPlus(Adaptive):
    """``[procedure] kind = "quest_plus"``."""

    kind = "quest_plus"
    stair_type = "questplus"

    def _stairs(self):
        p = self.proc
        self.intensities = np.array(sorted({self.distance(x) for x in self.levels}))
        self.level_at = {self.distance(x): x for x in self.levels}
        prior = {k: np.asarray(p[w], float) for k, w in
                 (("threshold", "threshold_prior"), ("slope", "slope_prior"),
                  ("lapseRate", "lapse_prior")) if p.get(w) is not None}
        start = None if p.get("start") is None else self.distance(p["start"])
        out = []
        for c in self.conditions:
            kw = {"label": c, "nTrials": int(p["trials"]), "intensityVals": self.intensities,
                  "thresholdVals": np.asarray(p["thresholds"], float),
                  "slopeVals": np.asarray(p["slopes"], float),
                  "lowerAsymptoteVals": np.asarray(p["guess"], float),
                  "lapseRateVals": np.asarray(p["lapses"], float), "responseVals": [1, 0],
                  # threshold, slope, lapse only: questplus orders a partial prior by its own
                  # dimensions (a full one by the dict's, which PsychoPy lists differently)
                  "prior": prior or None, "startIntensity": start,
                  "psychometricFunc": "weibull", "stimScale": "linear",
                  "stimSelectionMethod": "minEntropy", "paramEstimationMethod": "mean"}
            out.append((c, c, kw))
        return out

    def _min_trials(self) -> int:
        return int(self.proc["trials"])

    def _cap(self) -> int:
        return int(self.proc["trials"])

    def level_of(self, value) -> float:
        i = int(np.argmin(np.abs(self.intensities - float(value))))
        return self.level_at[float(self.intensities[i])]

    def params(self, stair_id: str) -> dict:
        """The posterior means of threshold (questplus' t), slope, guess, lapse."""
        return dict(self.handler[stair_id].paramEstimate)

    def estimate(self, stair_id: str) -> float | None:
        h = self.handler.get(stair_id)
        if h is None or not h.data:
            return None
        est = h.paramEstimate
        return halfway_threshold(est["threshold"], est["slope"])

    def posterior(self, stair_id: str) -> dict[str, list[float]]:
        """The marginal posteriors (threshold, slope, lowerAsymptote, lapseRate) as lists."""
        return {k: [float(x) for x in v] for k, v in self.handler[stair_id].posterior.items()}
