"""Oh, Bien & Suh 1988, Example 2: two uniform links in a vertical plane, eq. (27).

    tau = D(theta) thetaddot + H(theta, thetadot) + G(theta)

    D11 = m1 l^2/3 + 4 m2 l^2/3 + m2 l^2 c2,  D12 = D21 = m2 l^2/3 + m2 l^2 c2/2,  D22 = m2 l^2/3
    H   = [-m2 l^2 s2 (thetadot2^2/2 + thetadot1 thetadot2), m2 l^2 s2 thetadot1^2/2]
    G   = [-(m1/2 + m2) g l c1 - m2 g l c12/2, -m2 g l c12/2]

Reading of the signs. G = dV/dtheta with V = -(m1/2 + m2) g l sin th1 -
(m2/2) g l sin(th1 + th2): the centres of mass are at heights -(l/2) sin th1,
... so theta1 is measured from the horizontal with positive angles pointing
*down* (gravity pulls towards increasing theta1); theta2 is relative to link
1. H as printed has +m2 l^2 s2 thetadot2^2/2 in its first row; the
Christoffel symbols of this D give -m2 l^2 s2 thetadot2^2/2 (as in Lee,
Gonzalez and Fu's tutorial the paper cites), and only that sign conserves
energy. ``coriolis='derived'`` (default) uses the derived sign;
``'as_printed'`` reproduces the paper's text.

State layout: [theta1, theta2, thetadot1, thetadot2] (rad, rad/s); input: joint torques (N m).
Table I: true m1 = m2 = 2 kg, l = 0.5 m; modeled 1.8 kg, 2.2 kg, 0.45 m; g = 9.81 m/s^2.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..trial import ILCInputError

__all__ = ["TwoLink1988Parameters", "TRUE_PARAMETERS", "MODELED_PARAMETERS", "TwoLinkArm1988"]


@dataclasses.dataclass(frozen=True)
class TwoLink1988Parameters:
    mass1: float = 2.0     # kg
    mass2: float = 2.0     # kg
    length: float = 0.5    # m, both links
    gravity: float = 9.81  # m/s^2


TRUE_PARAMETERS = TwoLink1988Parameters()
MODELED_PARAMETERS = TwoLink1988Parameters(mass1=1.8, mass2=2.2, length=0.45)

CORIOLIS_FORMS = ("derived", "as_printed")


class TwoLinkArm1988:
    """Forward and inverse dynamics of eq. (27), vectorised over samples."""

    n_joints = 2
    joint_names = ("joint1", "joint2")

    def __init__(self, parameters: TwoLink1988Parameters = TRUE_PARAMETERS,
                 coriolis: str = "derived"):
        values = np.array([parameters.mass1, parameters.mass2, parameters.length,
                           parameters.gravity])
        if not np.all(np.isfinite(values)) or np.any(values[:3] <= 0) or parameters.gravity < 0:
            raise ILCInputError("masses and length must be positive, gravity >= 0, got "
                                f"{parameters!r}")
        if coriolis not in CORIOLIS_FORMS:
            raise ILCInputError(f"coriolis must be one of {CORIOLIS_FORMS}, got {coriolis!r}")
        self.parameters = parameters
        self.coriolis_form = coriolis
        m1, m2, length = parameters.mass1, parameters.mass2, parameters.length
        self._d11 = m1 * length * length / 3 + 4 * m2 * length * length / 3
        self._d22 = m2 * length * length / 3
        self._h = m2 * length * length                    # m2 l^2
        self._g1 = (0.5 * m1 + m2) * parameters.gravity * length
        self._g2 = 0.5 * m2 * parameters.gravity * length
        self._velocity_sign = -1.0 if coriolis == "derived" else 1.0

    def inertia(self, theta) -> np.ndarray:
        """D(theta): (2, 2) for one configuration or (n, 2, 2) for (n, 2)."""
        theta = np.asarray(theta, dtype=float)
        c2 = np.cos(theta[..., 1])
        matrix = np.empty(theta.shape[:-1] + (2, 2))
        matrix[..., 0, 0] = self._d11 + self._h * c2
        matrix[..., 0, 1] = matrix[..., 1, 0] = self._d22 + 0.5 * self._h * c2
        matrix[..., 1, 1] = self._d22
        return matrix

    def input_matrix(self, theta) -> np.ndarray:
        """D(theta)^-1: the B-tilde_0(t) = D-tilde^-1(theta^D(t)) of eq. (30) for the modeled
        arm."""
        return np.linalg.inv(self.inertia(theta))

    def coriolis(self, theta, theta_dot) -> np.ndarray:
        """H(theta, thetadot)."""
        theta, theta_dot = np.asarray(theta, float), np.asarray(theta_dot, float)
        s2 = np.sin(theta[..., 1])
        w1, w2 = theta_dot[..., 0], theta_dot[..., 1]
        return np.stack([self._h * s2 * (self._velocity_sign * 0.5 * w2 * w2 - w1 * w2),
                         0.5 * self._h * s2 * w1 * w1], axis=-1)

    def gravity(self, theta) -> np.ndarray:
        """G(theta) = dV/dtheta."""
        theta = np.asarray(theta, float)
        c1, c12 = np.cos(theta[..., 0]), np.cos(theta[..., 0] + theta[..., 1])
        return np.stack([-self._g1 * c1 - self._g2 * c12, -self._g2 * c12], axis=-1)

    def potential_energy(self, theta) -> np.ndarray:
        theta = np.asarray(theta, float)
        return -self._g1 * np.sin(theta[..., 0]) - self._g2 * np.sin(theta[..., 0] + theta[..., 1])

    def energy(self, state) -> float:
        theta, theta_dot = state[:2], state[2:]
        return float(0.5 * theta_dot @ self.inertia(theta) @ theta_dot
                     + self.potential_energy(theta))

    def inverse_dynamics(self, theta, theta_dot, theta_ddot) -> np.ndarray:
        """tau = D thetaddot + H + G; arrays (2,) or (n, 2) (the Newton-Euler torque)."""
        theta_ddot = np.asarray(theta_ddot, float)
        inertial = np.einsum("...ij,...j->...i", self.inertia(theta), theta_ddot)
        return inertial + self.coriolis(theta, theta_dot) + self.gravity(theta)

    def forward_dynamics(self, theta, theta_dot, torque) -> np.ndarray:
        """thetaddot = D^-1 (tau - H - G)."""
        rhs = np.asarray(torque, float) - self.coriolis(theta, theta_dot) - self.gravity(theta)
        # Cramer's rule on the 2 x 2 inertia: cheaper than a LAPACK call per step
        c2 = np.cos(np.asarray(theta, float)[..., 1])
        d11, d12, d22 = self._d11 + self._h * c2, self._d22 + 0.5 * self._h * c2, self._d22
        determinant = d11 * d22 - d12 * d12
        return np.stack([(d22 * rhs[..., 0] - d12 * rhs[..., 1]) / determinant,
                         (d11 * rhs[..., 1] - d12 * rhs[..., 0]) / determinant], axis=-1)

    def derivatives(self, state, effort, time: float = 0.0) -> np.ndarray:
        """d/dt [theta, thetadot] for one state; plain floats (the integrator calls this 4x a
        step)."""
        th1, th2, w1, w2 = (float(v) for v in state)
        tau1, tau2 = (float(v) for v in effort)
        s2, c2 = math.sin(th2), math.cos(th2)
        c1, c12 = math.cos(th1), math.cos(th1 + th2)
        r1 = (tau1 - self._h * s2 * (self._velocity_sign * 0.5 * w2 * w2 - w1 * w2)
              + self._g1 * c1 + self._g2 * c12)
        r2 = tau2 - 0.5 * self._h * s2 * w1 * w1 + self._g2 * c12
        d11, d12, d22 = self._d11 + self._h * c2, self._d22 + 0.5 * self._h * c2, self._d22
        determinant = d11 * d22 - d12 * d12
        return np.array([w1, w2, (d22 * r1 - d12 * r2) / determinant,
                         (d11 * r2 - d12 * r1) / determinant])
