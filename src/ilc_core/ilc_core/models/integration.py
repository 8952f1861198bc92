"""Fixed-step explicit integrators for the plant models.

The input is held constant over each step (zero-order hold, what a sampled
controller does) unless the caller passes a callable of time. 'rk2' is
Heun's method (explicit trapezoidal rule), the "2nd order Runge-Kutta" used by
De Luca & Ulivi 1992; 'rk4' is the classical fourth-order method, offered to
check the accuracy of 'rk2' at the paper's 2.5 ms step.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from ..trial import ILCInputError

__all__ = ["METHODS", "integrate_step"]

METHODS = ("rk2", "rk4")


def _input_at(effort, time):
    return effort(time) if callable(effort) else effort


def integrate_step(derivatives: Callable, state: np.ndarray, effort, time: float, step: float,
                   method: str = "rk4", substeps: int = 1) -> np.ndarray:
    """Advance ``state`` by ``step`` seconds; ``derivatives(state, effort, time)``.

    ``effort`` is an array held over the step or a callable time -> effort
    (e.g. a first-order hold). ``substeps`` splits the step for accuracy.
    """
    if method not in METHODS:
        raise ILCInputError(f"integration method must be one of {METHODS}, got {method!r}")
    substeps = int(substeps)
    if substeps < 1:
        raise ILCInputError(f"substeps must be >= 1, got {substeps}")
    h = step / substeps
    x = np.asarray(state, dtype=float)
    t = float(time)
    for _ in range(substeps):
        if method == "rk2":
            k1 = derivatives(x, _input_at(effort, t), t)
            k2 = derivatives(x + h * k1, _input_at(effort, t + h), t + h)
            x = x + 0.5 * h * (k1 + k2)
        else:
            half = t + 0.5 * h
            k1 = derivatives(x, _input_at(effort, t), t)
            k2 = derivatives(x + 0.5 * h * k1, _input_at(effort, half), half)
            k3 = derivatives(x + 0.5 * h * k2, _input_at(effort, half), half)
            k4 = derivatives(x + h * k3, _input_at(effort, t + h), t + h)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        t += h
    return x
