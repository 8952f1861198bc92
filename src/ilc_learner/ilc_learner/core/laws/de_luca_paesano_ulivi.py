"""De Luca, Paesano, Ulivi 1989: v_{k+1} = alpha[u'_k] + beta[v_k] (eq. 4).

u' is the feedback controller's own effort on trial k, v_k the memory played on it. The
iteration converges where |beta - alpha w| < 1 (eq. 6), w the closed loop (eq. 16 for a PD
joint, ``systems.pd_closed_loop``). beta is the low pass that gives up learning above the
band where the model is trusted (the paper: alpha = 0.25, beta = 1/(1 + 0.008 s)).
"""

from __future__ import annotations

from ..trial import INJECTION_EFFORT
from .base import (PLANT_CLOSED_LOOP, ContractionTerms, UpdateLaw, _describe_filter, apply_per_joint,
                   per_joint_filters)


class DeLucaPaesanoUlivi(UpdateLaw):
    name = "de_luca_paesano_ulivi"
    injection = INJECTION_EFFORT

    def __init__(self, alpha, beta=1.0):
        self.alpha = per_joint_filters(alpha, "alpha")
        self.beta = per_joint_filters(beta, "beta")

    def parameters(self):
        return {"alpha": self.alpha.describe(_describe_filter), "beta": self.beta.describe(_describe_filter)}

    def contraction_terms(self, joint):
        return ContractionTerms(self.beta.for_joint(joint), self.alpha.for_joint(joint), "feedback_effort",
                                PLANT_CLOSED_LOOP)

    def _next_values(self, trial, memory):
        effort = trial.require("feedback_effort", self.name)
        period = trial.sample_period
        learned = apply_per_joint(self.alpha, effort, trial.joint_names, period)
        remembered = apply_per_joint(self.beta, memory.values, trial.joint_names, period)
        return learned + remembered, {}
