"""Joint-space quantities from PyBullet, in the simulator's published coordinates.

PyBullet's joint coordinates differ from the published ones only by a per-joint
scale (rotor angle phi = n theta for elastic-arm motors, 1 elsewhere):
q_bullet = scale * q, tau_bullet = tau / scale, so M = S M_bullet S, h = S h_bullet.
"""

from __future__ import annotations

from typing import Callable, Optional

import numpy as np

from .bullet import import_pybullet

p = import_pybullet()


class JointSpaceDynamics:
    def __init__(self, call: Callable, body: int, scale: np.ndarray):
        self._call = call
        self._body = body
        self._scale = scale
        self._outer = np.outer(scale, scale)
        # Most arms have no gear-scaled joint: skip the scaling (a few us a call, several calls a
        # step).
        self._unit_scale = bool(np.all(scale == 1.0))
        self._zeros = [0.0] * len(scale)

    def mass_matrix(self, positions: np.ndarray) -> np.ndarray:
        if self._unit_scale:
            return np.array(self._call(p.calculateMassMatrix, self._body, positions.tolist()))
        bullet = self._call(p.calculateMassMatrix, self._body, (positions * self._scale).tolist())
        return np.asarray(bullet) * self._outer

    def bias_torque(self, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """h(q, qd): Coriolis, centrifugal and gravity torques (inverse dynamics at qdd = 0)."""
        if self._unit_scale:
            return np.array(self._call(p.calculateInverseDynamics, self._body, positions.tolist(),
                                       velocities.tolist(), self._zeros))
        bullet = self._call(p.calculateInverseDynamics, self._body,
                            (positions * self._scale).tolist(),
                            (velocities * self._scale).tolist(), self._zeros)
        return np.asarray(bullet) * self._scale

    def implicit_torque(self, positions, velocities, torque, armature, slope, physics_step,
                        stick_slip=None,
                        published_order: Optional[np.ndarray] = None) -> np.ndarray:
        """The torque to give PyBullet so that its explicit step does what we want.

        Wanted: (M + A + h B) qdd = tau - h(q, qd), with A the armature and B the
        damping slope (backward Euler on damping: stable for any step h), plus
        stick-slip dry friction computed from the same effective inertia.
        PyBullet computes qdd = M^-1 (tau_applied - h), so tau_applied =
        tau - (A + h B) qdd gives exactly the wanted qdd.
        """
        added = armature + physics_step * slope
        inertia = self.mass_matrix(positions)
        inertia.flat[::len(added) + 1] += added
        acceleration = solve(inertia, torque - self.bias_torque(positions, velocities))
        if stick_slip is not None:
            order = published_order if published_order is not None else np.arange(len(positions))
            inverse = np.linalg.inv(inertia)
            dry_published = stick_slip.stick_slip_torque(velocities[order],
                                                         inverse[np.ix_(order, order)],
                                                         acceleration[order], physics_step)
            dry = np.empty_like(dry_published)
            dry[order] = dry_published
            torque = torque + dry
            acceleration = acceleration + inverse @ dry
        return torque - added * acceleration


def solve(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """matrix^-1 vector; a 2 x 2 (the two-joint arms, every physics step) by Cramer's rule, which
    takes a microsecond where LAPACK's call overhead takes several. The mass matrix plus armature
    is symmetric positive definite, so the determinant is far from zero."""
    if matrix.shape == (2, 2):
        (a, b), (c, d) = matrix.tolist()
        x, y = vector.tolist()
        determinant = a * d - b * c
        return np.array([(d * x - b * y) / determinant, (a * y - c * x) / determinant])
    return np.linalg.solve(matrix, vector)
