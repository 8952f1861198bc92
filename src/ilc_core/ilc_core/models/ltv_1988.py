"""Oh, Bien & Suh 1988, Example 1: a linear time-varying, periodic system, eq. (19).

    xdot = A(t) x + B u,   A(t) = [[0, 1], [-(2 + 5t), -(3 + 2t)]],   B = [0, 1]^T

with t replaced by t - floor(t) so that A has period T = 1 s. State layout:
[x1, x2]; in a trial x1 is the 'position' and x2 (= x1dot, since the first
row of A is [0, 1]) the 'velocity' of the single channel 'x'. Within one
trial the closed interval [0, T] keeps its own time, so the last sample of
a trial uses A(T) rather than wrapping to A(0).
"""

from __future__ import annotations

import math

import numpy as np

from ..trial import ILCInputError

__all__ = ["LTV1988"]


class LTV1988:
    n_joints = 1
    joint_names = ("x",)

    def __init__(self, period: float = 1.0):
        if not (np.isfinite(period) and period > 0):
            raise ILCInputError(f"period must be positive, got {period!r}")
        self.period = float(period)

    def periodic_time(self, time: float) -> float:
        time = float(time)
        if 0.0 <= time <= self.period:
            return time
        return time - self.period * math.floor(time / self.period)

    def a_matrix(self, time: float) -> np.ndarray:
        t = self.periodic_time(time)
        return np.array([[0.0, 1.0], [-(2.0 + 5.0 * t), -(3.0 + 2.0 * t)]])

    def b_matrix(self, time: float = 0.0) -> np.ndarray:
        return np.array([[0.0], [1.0]])

    def derivatives(self, state, effort, time: float = 0.0) -> np.ndarray:
        t = self.periodic_time(time)
        x1, x2 = state[0], state[1]
        u = float(np.asarray(effort).reshape(-1)[0])
        return np.array([x2, -(2.0 + 5.0 * t) * x1 - (3.0 + 2.0 * t) * x2 + u])

    def input_for_state_trajectory(self, time, position, velocity, acceleration) -> np.ndarray:
        """u = xdot2 - a21 x1 - a22 x2: the exact input for a state trajectory with x2 = x1dot."""
        t = np.array([self.periodic_time(value) for value in np.asarray(time, float)])
        return (np.asarray(acceleration, float) + (2.0 + 5.0 * t) * np.asarray(position, float)
                + (3.0 + 2.0 * t) * np.asarray(velocity, float))
