"""De Luca & Ulivi 1992: learning on the position reference (section 3, eq. 8-11).

mu_k = alpha[e_k] + beta[mu_{k-1}], and the next trial's reference is y_d + mu_k. The memory
holds mu (injection 'position_reference'); convergence needs |beta - alpha w| < 1 (eq. 9) with
w the closed loop from reference to (link) position.
"""

from __future__ import annotations

from ..trial import INJECTION_POSITION_REFERENCE
from .base import (PLANT_REFERENCE_TO_OUTPUT, ContractionTerms, UpdateLaw, _describe_filter, apply_per_joint,
                   per_joint_filters)


class ReferenceLearning(UpdateLaw):
    name = "reference_learning"
    injection = INJECTION_POSITION_REFERENCE

    def __init__(self, alpha, beta=1.0):
        self.alpha = per_joint_filters(alpha, "alpha")
        self.beta = per_joint_filters(beta, "beta")

    def parameters(self):
        return {"alpha": self.alpha.describe(_describe_filter), "beta": self.beta.describe(_describe_filter)}

    def contraction_terms(self, joint):
        return ContractionTerms(self.beta.for_joint(joint), self.alpha.for_joint(joint), "error",
                                PLANT_REFERENCE_TO_OUTPUT)

    def _next_values(self, trial, memory):
        period = trial.sample_period
        learned = apply_per_joint(self.alpha, trial.error, trial.joint_names, period)
        remembered = apply_per_joint(self.beta, memory.values, trial.joint_names, period)
        return learned + remembered, {}
