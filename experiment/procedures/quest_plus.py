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
from questplus.qp import QuestPlusWeibull

from experiment.procedures.interleave import Adaptive


def halfway_threshold(t: float, slope: float) -> float:
    """The distance where questplus' Weibull (scale t, slope) is halfway up."""
    return float(t) * math.log(2.0) ** (1.0 / float(slope))


def posterior_means(qp, names) -> list[float]:
    """questplus' ``param_estimate`` (method "mean") of some parameters, on the posterior's
    numpy array: the same sums without xarray's per-call overhead (a few ms per trial)."""
    dims = list(qp.posterior.dims)
    post = np.asarray(qp.posterior.values, float)
    out = []
    for name in names:
        i = dims.index(name)
        marginal = post.sum(axis=tuple(k for k in range(post.ndim) if k != i))
        out.append(float(np.dot(marginal, np.asarray(qp.param_domain[name], float))))
    return out


def next_intensity(qp) -> float:
    """questplus' ``next_stim`` ("min_entropy") on numpy arrays laid out as questplus' xarray
    lays them out (posterior dims, then response, intensity), so the sums run in the same
    order; the likelihoods are transposed once. tests/test_procedures.py checks the choice
    against questplus' own on every trial of full runs."""
    cache = qp.__dict__.get("_vrc_likelihoods")
    dims = tuple(qp.posterior.dims)
    if cache is None or cache[0] != dims:
        lik = qp.likelihoods.transpose(*dims, "response", "intensity")
        cache = (dims, np.asarray(lik.values, float), np.asarray(lik["intensity"].values))
        qp.__dict__["_vrc_likelihoods"] = cache
    _, lik, intensities = cache
    post = np.asarray(qp.posterior.values, float)
    new = post[..., None, None] * lik
    params = tuple(range(post.ndim))
    pk = new.sum(axis=params)
    new = new / pk
    with np.errstate(divide="ignore", invalid="ignore"):
        h = -np.nansum(new * np.log(new), axis=params)
    eh = (pk * h).sum(axis=0)
    i = int(np.argmin(eh))
    qp.entropy = float(eh[i])
    return float(intensities[i])


class FastQuestPlusWeibull(QuestPlusWeibull):
    """questplus' Weibull QUEST+ with :func:`next_intensity` (xarray's per-operation overhead
    made the library's own take 5-15 ms per trial; the numpy one well under 1 ms)."""

    @property
    def next_intensity(self) -> float:
        return next_intensity(self)


def _fast(qp):
    if type(qp) is QuestPlusWeibull and qp.stim_selection == "min_entropy":
        qp.__class__ = FastQuestPlusWeibull
    return qp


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

    def __init__(self, *args):
        super().__init__(*args)
        for h in self.multi.staircases:
            _fast(h._qp)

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
        t, slope = posterior_means(h._qp, ("threshold", "slope"))
        return halfway_threshold(t, slope)

    def posterior(self, stair_id: str) -> dict[str, list[float]]:
        """The marginal posteriors (threshold, slope, lowerAsymptote, lapseRate) as lists."""
        return {k: [float(x) for x in v] for k, v in self.handler[stair_id].posterior.items()}
