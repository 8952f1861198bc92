"""De Luca & Ulivi 1992: learning on the position reference (section 3, eq. 8-11).

mu_k = alpha[e_k] + beta[mu_{k-1}], and the next trial's reference is y_d + mu_k. The memory
holds mu (injection 'position_reference'); convergence needs |beta - alpha w| < 1 (eq. 9) with
w the closed loop from reference to (link) position.
"""

from __future__ import annotations

from ..trial import INJECTION_POSITION_REFERENCE
from .base import PLANT_REFERENCE_TO_OUTPUT, AlphaBetaUpdate


class ReferenceLearning(AlphaBetaUpdate):
    name = "reference_learning"
    injection = INJECTION_POSITION_REFERENCE
    signal = "error"
    plant = PLANT_REFERENCE_TO_OUTPUT
