"""De Luca, Paesano, Ulivi 1989: v_{k+1} = alpha[u'_k] + beta[v_k] (eq. 4).

u' is the feedback controller's own effort on trial k, v_k the memory played on it. The
iteration converges where |beta - alpha w| < 1 (eq. 6), w the closed loop (eq. 16 for a PD
joint, ``systems.pd_closed_loop``). beta is the low pass that gives up learning above the
band where the model is trusted (the paper: alpha = 0.25, beta = 1/(1 + 0.008 s)).
"""

from __future__ import annotations

from ..trial import INJECTION_EFFORT
from .base import PLANT_CLOSED_LOOP, AlphaBetaUpdate


class DeLucaPaesanoUlivi(AlphaBetaUpdate):
    name = "de_luca_paesano_ulivi"
    injection = INJECTION_EFFORT
    signal = "feedback_effort"
    plant = PLANT_CLOSED_LOOP
