"""De Luca & Ulivi 1992: two-link arm with elastic joints in a vertical plane.

Model (1) with the blocks of eq. (13), parameters (16)-(17), no damping:

    M1(q) qddot + M2 thetaddot + c(q, qdot) + K_E (q - theta) + e1(q) = 0
    M2^T qddot  + M3 thetaddot              + K_E (theta - q)         = u

    M1 = [[a1 + 2 a2 cos q2, a3 + a2 cos q2], [a3 + a2 cos q2, a3]]
    M2 = [[0, a6], [0, 0]],   M3 = diag(a4, a5),   K_E = diag(k1, k2)
    c  = [-a2 sin q2 (q2dot^2 + 2 q1dot q2dot), a2 sin q2 q1dot^2]
    e1 = [a7 cos q1 + a8 cos(q1 + q2), a8 cos(q1 + q2)]

e1 is the gradient of U(q) = a7 sin q1 + a8 sin(q1 + q2): q = 0 is the arm
stretched horizontally (maximum gravity load), q1 measured from the
horizontal, q2 relative to link 1. Units: rad, N m, kg m^2.

State layout: [q1, q2, theta1, theta2, q1dot, q2dot, theta1dot, theta2dot].
Joint names: 'link1', 'link2' (the tracked outputs are the link angles).
"""

from __future__ import annotations

import dataclasses
import math
import numpy as np
from scipy import signal

from ..control import MotorPD
from ..trial import ILCInputError

__all__ = ["ElasticArm1992Parameters", "ElasticArm1992", "ElasticLinearisation", "NominalMotion"]


@dataclasses.dataclass(frozen=True)
class ElasticArm1992Parameters:
    """Eqs. (16), (17) and (19) of the paper; T_c = 2.5 ms."""

    a: tuple = (11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456, 189.17, 52.928)  # a1..a8
    stiffness: tuple = (29800.0, 14210.0)     # k1, k2, N m/rad
    kp: tuple = (24000.0, 5300.0)             # K_P of (19), N m/rad
    kd: tuple = (1800.0, 450.0)               # K_V of (19), N m s/rad
    sample_period: float = 0.0025
    gravity_scale: float = 1.0                # 1: full e1 in the simulated arm
    joint_names: tuple = ("link1", "link2")


@dataclasses.dataclass(frozen=True)
class NominalMotion:
    """Motor trajectory and torque that reproduce a link trajectory exactly (eqs. 5-7)."""

    motor_position: np.ndarray      # theta_d, (n_samples, 2)
    motor_velocity: np.ndarray
    motor_acceleration: np.ndarray
    effort: np.ndarray              # u_d


class _Taylor:
    """Truncated Taylor series in time: row k holds f^(k)(t) / k! for every sample."""

    def __init__(self, coefficients):
        self.c = np.asarray(coefficients, dtype=float)

    @classmethod
    def from_derivatives(cls, derivatives):
        factorials = np.cumprod([1.0] + list(range(1, len(derivatives))))
        return cls(np.asarray(derivatives) / factorials[:, None])

    @property
    def order(self):
        return self.c.shape[0] - 1

    def derivative(self, k: int = 1) -> np.ndarray:
        """Samples of the k-th derivative."""
        return self.c[k] * float(np.prod(np.arange(1, k + 1)))

    def shifted(self, k: int) -> "_Taylor":
        """The series of the k-th derivative (k orders shorter)."""
        n = self.order
        scale = np.array([np.prod(np.arange(j + 1, j + k + 1)) for j in range(n - k + 1)], float)
        return _Taylor(self.c[k:] * scale[:, None])

    def truncated(self, order: int) -> "_Taylor":
        return _Taylor(self.c[:order + 1])

    def __add__(self, other):
        if isinstance(other, _Taylor):
            order = min(self.order, other.order)
            return _Taylor(self.c[:order + 1] + other.c[:order + 1])
        result = self.c.copy()
        result[0] = result[0] + other
        return _Taylor(result)

    __radd__ = __add__

    def __neg__(self):
        return _Taylor(-self.c)

    def __sub__(self, other):
        return self + (-other)

    def __mul__(self, other):
        if not isinstance(other, _Taylor):
            return _Taylor(self.c * other)
        order = min(self.order, other.order)
        product = np.zeros((order + 1,) + self.c.shape[1:])
        for k in range(order + 1):
            product[k] = np.sum(self.c[:k + 1] * other.c[k::-1][:k + 1], axis=0)
        return _Taylor(product)

    __rmul__ = __mul__

    def sin_cos(self):
        """(sin f, cos f) by the recurrences s_k = (1/k) sum j f_j c_{k-j}, c_k = -(1/k) sum j f_j
        s_{k-j}."""
        n = self.order
        s = np.zeros_like(self.c)
        c = np.zeros_like(self.c)
        s[0], c[0] = np.sin(self.c[0]), np.cos(self.c[0])
        for k in range(1, n + 1):
            j = np.arange(1, k + 1)[:, None]
            s[k] = np.sum(j * self.c[1:k + 1] * c[k - 1::-1][:k], axis=0) / k
            c[k] = -np.sum(j * self.c[1:k + 1] * s[k - 1::-1][:k], axis=0) / k
        return _Taylor(s), _Taylor(c)


class ElasticArm1992:
    """The nonlinear elastic-joint arm, its inverse (eqs. 5-7) and linearisation (14)."""

    def __init__(self, parameters: ElasticArm1992Parameters = ElasticArm1992Parameters()):
        a = np.asarray(parameters.a, dtype=float)
        if a.shape != (8,) or not np.all(np.isfinite(a)):
            raise ILCInputError(f"a: expected the eight coefficients a1..a8, got {parameters.a!r}")
        self.parameters = parameters
        self.a1, self.a2, self.a3, self.a4, self.a5, self.a6, self.a7, self.a8 = a
        self.stiffness = np.asarray(parameters.stiffness, dtype=float)
        if self.stiffness.shape != (2,) or np.any(self.stiffness <= 0):
            raise ILCInputError("stiffness: need two positive values, got "
                                f"{parameters.stiffness!r}")
        self.gravity_scale = float(parameters.gravity_scale)
        self.joint_names = tuple(parameters.joint_names)
        self._inertia = np.zeros((4, 4))
        self._inertia[0, 3] = self._inertia[3, 0] = self.a6
        self._inertia[2, 2], self._inertia[3, 3] = self.a4, self.a5
        self._k1, self._k2 = float(self.stiffness[0]), float(self.stiffness[1])

    n_joints = 2
    n_states = 8

    # --- model blocks ------------------------------------------------------------
    def link_inertia(self, q) -> np.ndarray:
        """M1(q)."""
        c2 = np.cos(q[1])
        return np.array([[self.a1 + 2 * self.a2 * c2, self.a3 + self.a2 * c2],
                         [self.a3 + self.a2 * c2, self.a3]])

    def inertia(self, q) -> np.ndarray:
        """The 4 x 4 inertia matrix [[M1(q), M2], [M2^T, M3]]."""
        matrix = self._inertia.copy()
        matrix[:2, :2] = self.link_inertia(q)
        return matrix

    def gravity(self, q) -> np.ndarray:
        """e1(q), scaled by ``gravity_scale``."""
        outer = self.a8 * np.cos(q[0] + q[1])
        return self.gravity_scale * np.array([self.a7 * np.cos(q[0]) + outer, outer])

    def coriolis(self, q, qdot) -> np.ndarray:
        """H_B1(q, qdot) qdot."""
        s2 = np.sin(q[1])
        return np.array([-self.a2 * s2 * (qdot[1] ** 2 + 2 * qdot[0] * qdot[1]),
                         self.a2 * s2 * qdot[0] ** 2])

    def static_motor_position(self, q) -> np.ndarray:
        """theta = q + K_E^-1 e1(q): the motor angles holding the links at rest at q (eq. 3)."""
        q = np.asarray(q, dtype=float)
        return q + self.gravity(q) / self.stiffness

    def rest_state(self, q, deformation: bool = True) -> np.ndarray:
        """At rest at link angles q; motors at the static deflection, or at q (no deformation)."""
        q = np.asarray(q, dtype=float)
        theta = self.static_motor_position(q) if deformation else q.copy()
        return np.concatenate([q, theta, np.zeros(4)])

    # --- dynamics --------------------------------------------------------------
    def accelerations(self, state, effort) -> np.ndarray:
        """[qddot, thetaddot], solving the 4 x 4 inertia system at every call.

        The solve uses the block structure (M3 diagonal, M2 = a6 e1 e2^T): the
        Schur complement M1 - M2 M3^-1 M2^T = M1 - diag(a6^2/a5, 0) gives qddot,
        then thetaddot = M3^-1 (u + K_E (q - theta) - M2^T qddot). Plain floats,
        because the integrator calls this 2-4 times per 2.5 ms step.
        """
        q1, q2, th1, th2, w1, w2 = (float(v) for v in state[:6])
        u1, u2 = (float(v) for v in effort)
        a2, a3, a6 = self.a2, self.a3, self.a6
        s2, c2 = math.sin(q2), math.cos(q2)
        c12 = math.cos(q1 + q2)
        k1, k2 = self._k1, self._k2
        e1 = k1 * (q1 - th1)
        e2 = k2 * (q2 - th2)
        outer = self.gravity_scale * self.a8 * c12
        r1 = (a2 * s2 * (w2 * w2 + 2.0 * w1 * w2) - e1
              - (self.gravity_scale * self.a7 * math.cos(q1) + outer))
        r2 = -a2 * s2 * w1 * w1 - e2 - outer
        r3, r4 = u1 + e1, u2 + e2
        m11 = self.a1 + 2.0 * a2 * c2 - a6 * a6 / self.a5
        m12 = a3 + a2 * c2
        rhs1 = r1 - a6 * r4 / self.a5
        determinant = m11 * a3 - m12 * m12
        qdd1 = (a3 * rhs1 - m12 * r2) / determinant
        qdd2 = (m11 * r2 - m12 * rhs1) / determinant
        return np.array([qdd1, qdd2, r3 / self.a4, (r4 - a6 * qdd1) / self.a5])

    def derivatives(self, state, effort, time: float = 0.0) -> np.ndarray:
        """d/dt of the state; ``effort`` is the motor torque u (N m)."""
        return np.concatenate([state[4:8], self.accelerations(state, effort)])

    def energy(self, state) -> float:
        """Kinetic + elastic + gravitational energy (conserved when u = 0: no damping)."""
        q, theta, velocity = state[0:2], state[2:4], state[4:8]
        kinetic = 0.5 * velocity @ self.inertia(q) @ velocity
        elastic = 0.5 * np.sum(self.stiffness * (q - theta) ** 2)
        potential = self.gravity_scale * (self.a7 * np.sin(q[0]) + self.a8 * np.sin(q[0] + q[1]))
        return float(kinetic + elastic + potential)

    def motor_pd(self, kp=None, kd=None, effort_limit=None) -> MotorPD:
        """The stabilising law (2)-(3) with gains (19) and this arm's e1 and K_E."""
        p = self.parameters
        return MotorPD(p.kp if kp is None else kp, p.kd if kd is None else kd, self.stiffness,
                       self.gravity, effort_limit=effort_limit, joint_names=self.joint_names)

    # --- inverse (eqs. 4-7) -----------------------------------------------------
    def nominal_motion(self, reference) -> NominalMotion:
        """theta_d(t) and u_d(t) for a link reference q_d(t), evaluated sample by sample.

        With M2 strictly upper triangular, (5) gives theta_d2 = w_d2 / k2 and
        theta_d1 = (w_d1 + a6 thetaddot_d2) / k1, where
        w_d = M1(q_d) qddot_d + c(q_d, qdot_d) + K_E q_d + e1(q_d); then (7)
        u_d = M2^T qddot_d + M3 thetaddot_d + K_E (theta_d - q_d). thetaddot_d1
        needs the 4th derivative of w_d2, hence q_d up to the 6th: the time
        derivatives are propagated exactly with truncated Taylor series, so
        ``reference`` must carry its analytic pieces (reference.derivative(6)).
        Pointwise values only: where a derivative of q_d up to the 6th jumps
        (the quintic's 3rd-5th at t = 0 and t_f) the exact u_d would contain
        impulses, which no sampled torque reproduces.
        """
        if reference.n_joints != 2:
            raise ILCInputError(f"reference has {reference.n_joints} joints, the elastic arm "
                                "has 2")
        derivatives = np.stack([reference.derivative(k) for k in range(7)])  # (7, n, 2)
        q1 = _Taylor.from_derivatives(derivatives[:, :, 0])
        q2 = _Taylor.from_derivatives(derivatives[:, :, 1])
        q1d, q2d = q1.shifted(1), q2.shifted(1)
        q1dd, q2dd = q1.shifted(2), q2.shifted(2)
        s2, c2 = q2.sin_cos()
        _, c1 = q1.sin_cos()
        _, c12 = (q1 + q2).sin_cos()
        g = self.gravity_scale
        k1, k2 = self.stiffness
        w1 = ((self.a1 + 2 * self.a2 * c2) * q1dd + (self.a3 + self.a2 * c2) * q2dd
              - self.a2 * s2 * (q2d * q2d + 2.0 * q1d * q2d) + k1 * q1
              + g * (self.a7 * c1 + self.a8 * c12)).truncated(4)
        w2 = ((self.a3 + self.a2 * c2) * q1dd + self.a3 * q2dd + self.a2 * s2 * (q1d * q1d)
              + k2 * q2 + g * self.a8 * c12).truncated(4)
        theta2 = w2 * (1.0 / k2)
        theta1 = (w1.truncated(2) + self.a6 * theta2.shifted(2)) * (1.0 / k1)
        theta = np.column_stack([theta1.derivative(0), theta2.derivative(0)])
        theta_dot = np.column_stack([theta1.derivative(1), theta2.derivative(1)])
        theta_ddot = np.column_stack([theta1.derivative(2), theta2.derivative(2)])
        position, acceleration = derivatives[0], derivatives[2]
        effort = np.empty_like(position)
        effort[:, 0] = self.a4 * theta_ddot[:, 0] + k1 * (theta[:, 0] - position[:, 0])
        effort[:, 1] = (self.a6 * acceleration[:, 0] + self.a5 * theta_ddot[:, 1]
                        + k2 * (theta[:, 1] - position[:, 1]))
        return NominalMotion(theta, theta_dot, theta_ddot, effort)

    # --- linearisation (eq. 14) -------------------------------------------------
    def gravity_jacobian(self, q0) -> np.ndarray:
        """d e1 / d q at q0 (symmetric: e1 is a gradient)."""
        s1, s12 = np.sin(q0[0]), np.sin(q0[0] + q0[1])
        return -self.gravity_scale * np.array([[self.a7 * s1 + self.a8 * s12, self.a8 * s12],
                                               [self.a8 * s12, self.a8 * s12]])

    def linearise(self, q0=(0.0, 0.0), kp=None, kd=None) -> "ElasticLinearisation":
        """Linear model (14) at rest at q0 with the motor PD (2)-(3), linearised too.

        Delta u = K_P (Delta theta_d - Delta theta) - K_D Delta thetadot + G0 Delta v,
        Delta theta_d = (I + K_E^-1 G0) Delta v, G0 = d e1/d q (q0): the closed
        loop from the link reference v to the link angles. At q0 = 0 (the
        paper's point) G0 = 0 and this reduces to (15) with Delta theta_d = Delta v.
        The coupling terms c(q, qdot) are quadratic in velocity and vanish.
        """
        q0 = np.asarray(q0, dtype=float)
        kp = np.diag(np.asarray(self.parameters.kp if kp is None else kp, float))
        kd = np.diag(np.asarray(self.parameters.kd if kd is None else kd, float))
        inertia = self.inertia(q0)
        ke = np.diag(self.stiffness)
        g0 = self.gravity_jacobian(q0)
        stiffness = np.block([[ke + g0, -ke], [-ke, ke]])
        inverse = np.linalg.inv(inertia)
        zeros, eye = np.zeros((4, 4)), np.eye(4)
        a_open = np.block([[zeros, eye], [-inverse @ stiffness, zeros]])
        b_open = np.vstack([np.zeros((4, 2)), inverse @ np.vstack([np.zeros((2, 2)), np.eye(2)])])
        c_link = np.hstack([np.eye(2), np.zeros((2, 6))])
        # motor feedback: Delta u = -K_P Delta theta - K_D Delta thetadot + F Delta v
        feedback = np.hstack([np.zeros((2, 2)), kp, np.zeros((2, 2)), kd])
        reference_gain = kp @ (np.eye(2) + np.diag(1.0 / self.stiffness) @ g0) + g0
        a_closed = a_open - b_open @ feedback
        b_closed = b_open @ reference_gain
        # eq. (18)
        effective = inertia[:2, :2] + inertia[2:, 2:] + inertia[:2, 2:] + inertia[2:, :2]
        return ElasticLinearisation(a_closed, b_closed, c_link, np.zeros((2, 2)), a_open, b_open,
                                    effective_inertia=effective, kp=np.diag(kp).copy(),
                                    kd=np.diag(kd).copy())


@dataclasses.dataclass(frozen=True, eq=False)
class ElasticLinearisation:
    """State-space model (x = [dq, dtheta, dqdot, dthetadot]) of the linearised arm.

    (a, b, c, d): closed loop from the link reference Delta v to Delta q (the
    W(s) whose diagonal w11, w22 the learning filters (20) are designed on);
    (a_open, b_open, c): open loop from Delta u to Delta q.
    """

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    a_open: np.ndarray
    b_open: np.ndarray
    effective_inertia: np.ndarray   # M_eff(q0), eq. (18)
    kp: np.ndarray
    kd: np.ndarray

    def transfer(self, output: int, input_: int, closed_loop: bool = True):
        """(num, den), highest power of s first, of one element of W(s) (or of the open loop)."""
        a, b = (self.a, self.b) if closed_loop else (self.a_open, self.b_open)
        num, den = signal.ss2tf(a, b, self.c[output:output + 1], np.zeros((1, b.shape[1])),
                                input=input_)
        num = np.trim_zeros(np.where(np.abs(num[0]) < 1e-12 * np.max(np.abs(num[0])), 0.0, num[0]),
                            "f")
        return num, den

    def diagonal_transfers(self):
        """[(num, den) of w11, (num, den) of w22]."""
        return [self.transfer(0, 0), self.transfer(1, 1)]

    def frequency_response(self, omega, output: int, input_: int) -> np.ndarray:
        num, den = self.transfer(output, input_)
        return signal.freqs(num, den, worN=np.asarray(omega, float))[1]

    def modes(self):
        """Closed-loop (natural frequency rad/s, damping ratio) pairs, slowest first."""
        eigenvalues = np.linalg.eigvals(self.a)
        upper = eigenvalues[eigenvalues.imag >= -1e-9]
        modes = sorted((float(abs(lam)), float(-lam.real / abs(lam))) for lam in upper)
        return modes

    def decoupled_natural_frequencies(self) -> np.ndarray:
        """sqrt(K_P,i / M_eff,ii): a rigid single-joint estimate per loop, rad/s."""
        return np.sqrt(self.kp / np.diag(self.effective_inertia))
