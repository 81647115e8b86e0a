"""The trial-level linear mixed model: participants and sequences as crossed random factors.

The ANOVA averages each participant's trials per condition and so treats the 12 sequences as the
only ones of interest; when effects vary between stimuli that inflates false positives (Judd,
Westfall & Kenny 2012). The mixed model keeps every trial:

    grade_mean ~ condition + (1 | participant) + (1 | sequence_id)

(lme4's notation): condition in treatment coding against the study's first condition, crossed
random intercepts for participant and sequence. statsmodels' ``MixedLM`` fits it by REML with the
whole data set as one group and the two random factors as variance components; the fixed effects'
tests are Wald z tests (normal approximation, no Satterthwaite or Kenward-Roger df), the test of
the condition term a likelihood-ratio test of ML fits with and without it. Reference: lme4's
``lmer`` (tests/fixtures/lme4/).
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd
from scipy import stats as sps

from analysis import defaults
from analysis.errors import AnalysisError


def _fit(data: pd.DataFrame, formula: str, reml: bool):
    import statsmodels.formula.api as smf

    vc = {"participant": "0 + C(participant)", "sequence": "0 + C(sequence_id)"}
    model = smf.mixedlm(formula, data, groups=np.ones(len(data)), re_formula="0", vc_formula=vc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # BFGS with a tight gradient tolerance: statsmodels' default stopping rule leaves the
        # variance components ~1e-4 (relative) from the REML optimum that lme4 finds. BFGS may
        # stop at the optimum with a "precision loss" flag; L-BFGS is the second opinion then.
        fit = model.fit(reml=reml, method="bfgs", gtol=1e-10)
        if not fit.converged:
            alt = model.fit(reml=reml, method="lbfgs", gtol=1e-10)
            agree = abs(alt.llf - fit.llf) < 1e-6
            fit = alt if alt.llf > fit.llf else fit
            fit.converged = bool(fit.converged or alt.converged and agree)
    return model, fit


def mixed_model(trials: pd.DataFrame, conditions: list[str], alpha: float = defaults.ALPHA) -> dict:
    """Fit the model to the main trials (``participant, sequence_id, condition, grade_mean``).

    Returns results.json's ``mixed`` object: ``fitted`` (False with ``reason`` where it cannot be
    fitted), ``fixed`` (name -> estimate, se, z, p, ci_low, ci_high; ``"Intercept"`` is the
    reference condition's mean, the others its difference from it), ``variances`` (participant,
    sequence, residual), ``lrt`` (chi2, df, p of the condition term; ML fits), ``reference``,
    ``n_trials``, ``n_participants``, ``n_sequences``, ``singular``, ``method``.
    """
    conds = list(conditions)
    d, code = _model_data(trials, conds)
    base = {"reference": conds[0], "n_trials": int(len(d)),
            "n_participants": int(d["participant"].nunique()),
            "n_sequences": int(d["sequence_id"].nunique()),
            "method": "statsmodels MixedLM, REML, crossed random intercepts (variance components); "
                      "Wald z tests; likelihood-ratio test of condition from ML fits"}
    present = [c for c in conds if (d["cc"] == code[c]).any()]
    why = (f"only {base['n_participants']} participant(s)" if base["n_participants"] < 2 else
           f"only {base['n_sequences']} sequence(s)" if base["n_sequences"] < 2 else
           f"the reference condition {conds[0]} has no trials" if conds[0] not in present else
           "only one condition has trials" if len(present) < 2 else "")
    if why:
        return base | {"fitted": False, "reason": f"the mixed model needs at least 2 participants, "
                                                  f"2 sequences and 2 conditions: {why}"}
    formula = "grade_mean ~ C(cc, Treatment(reference='c0'))"
    try:
        _, fit = _fit(d, formula, reml=True)
        _, ml1 = _fit(d, formula, reml=False)
        _, ml0 = _fit(d, "grade_mean ~ 1", reml=False)
    except (np.linalg.LinAlgError, ValueError, FloatingPointError, ZeroDivisionError) as exc:
        return base | {"fitted": False, "reason": f"the mixed model could not be fitted ({exc})"}
    fixed = _fixed_effects(fit, code, present, alpha)
    vc = dict(zip(fit.model.exog_vc.names, np.asarray(fit.vcomp, dtype=float)))
    var = {"participant": vc["participant"], "sequence": vc["sequence"], "residual": float(fit.scale)}
    total = sum(var.values())
    singular = [k for k in ("participant", "sequence") if var[k] <= 1e-6 * total]
    chi2 = max(0.0, 2.0 * (float(ml1.llf) - float(ml0.llf)))
    df = len(present) - 1
    if not all(np.isfinite(v) for v in [*var.values(), chi2] + [f["se"] for f in fixed.values()]):
        return base | {"fitted": False, "reason": "the mixed model did not converge (non-finite estimates)"}
    return base | {
        "fitted": True, "reason": "", "fixed": fixed, "variances": var,
        "icc": {k: var[k] / total for k in ("participant", "sequence")},
        "singular": singular,
        "converged": bool(fit.converged and ml1.converged and ml0.converged),
        "reml_loglik": float(fit.llf),
        "lrt": {"chi2": chi2, "df": df, "p": float(sps.chi2.sf(chi2, df)),
                "ml_loglik_full": float(ml1.llf), "ml_loglik_null": float(ml0.llf)}}


def _model_data(trials: pd.DataFrame, conds: list[str]) -> tuple[pd.DataFrame, dict[str, str]]:
    """The trials of ``conds`` with a grade, and the conditions' codes: c0, c1, ... in design
    order (column ``cc``; the names need not be identifiers), c0 the reference."""
    d = trials[["participant", "sequence_id", "condition", "grade_mean"]].dropna().copy()
    d["participant"] = d["participant"].astype(str)
    d["sequence_id"] = d["sequence_id"].astype(str)
    d = d[d["condition"].astype(str).isin(conds)]
    code = {c: f"c{i}" for i, c in enumerate(conds)}
    d["cc"] = d["condition"].astype(str).map(code)
    return d, code


def _fixed_effects(fit, code: dict[str, str], present: list[str], alpha: float) -> dict:
    """The REML fit's fixed effects: the intercept (the reference's mean) and each present
    condition's difference from it, with Wald z tests and (1 - alpha) CIs."""
    z = float(sps.norm.isf(alpha / 2))
    names = {"Intercept": "Intercept"} | {f"C(cc, Treatment(reference='c0'))[T.{code[c]}]": c
                                         for c in present[1:]}
    fixed = {}
    for key, name in names.items():
        est, se = float(fit.fe_params[key]), float(fit.bse_fe[key])
        fixed[name] = {"estimate": est, "se": se, "z": est / se,
                       "p": float(2 * sps.norm.sf(abs(est / se))),
                       "ci_low": est - z * se, "ci_high": est + z * se}
    return fixed
