"""The geared two-joint arm of De Luca, Paesano & Ulivi 1989 (joints 2 and 3).

Per joint i (eq. 13 with the nonlinear terms dropped, as the paper does for
its high-geared arm, and model (16)):

    J_i qddot_i + D_i qdot_i + g_i(q) + f_i = u_i          [u in N m]

Parameters from Table 1: J = 82.5, 26 kg m^2; D = 130, 100 N m s/rad; PD gains
22.7, 47.2 A/rad and 20.4, 12.3 A/(rad/s) with torque constants K_M = 45.7,
27.5 N m/A, so the torque gains are K_P K_M = 1037.39, 1298.0 N m/rad and
K_D K_M = 932.28, 338.25 N m s/rad. Sample period 400 us (the DSP loop).

State layout: [q_joint2, q_joint3, qdot_joint2, qdot_joint3] (rad, rad/s).

Options, all off by default because the paper gives no numbers for them:
  * residual gravity g(q): ~90 % of the load is balanced by springs; the
    paper does not give link masses, so the residual is an amplitude per
    joint (N m). With q = 0 the upward stretched configuration and q3
    relative to link 2, g = -[G2 sin q2 + G3 sin(q2 + q3), G3 sin(q2 + q3)]
    (on the left-hand side: gravity pulls away from upright).
  * Coulomb friction F_c sign(qdot) and static (breakaway) friction F_s: a
    joint at rest (|qdot| below ``stick_velocity``) whose net drive torque is
    below F_s stays stuck for the step.
  * transmission modes (``transmission``): a compliant drive, the torque acting on the joint
    being the commanded torque through H(s) = w^2/(s^2 + 2 zeta w s + w^2) per mode
    (``models.transmission``); the state then carries each mode's torque and its rate.
  * quantisation of the measurements: position 16 bit per 2 pi rad
    (LSB 2 pi / 65536 = 9.59e-5 rad); velocity "11-bit/(rad/sec)" read as
    2^11 counts per rad/s (LSB 1/2048 = 4.88e-4 rad/s: a sign + 11-bit
    converter then spans +-1 rad/s, enough for the 50 deg/s = 0.87 rad/s
    trajectory). Rounding is to the nearest level.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import numpy as np
from scipy.linalg import expm

from ..trial import ILCInputError
from .transmission import TransmissionChain, closed_loop_with_transmission

__all__ = ["Arm1989Parameters", "Arm1989", "POSITION_LSB", "VELOCITY_LSB"]

POSITION_LSB = 2.0 * math.pi / 2 ** 16
VELOCITY_LSB = 1.0 / 2 ** 11


def _vector(name, value, n):
    array = np.asarray(value, dtype=float)
    if array.ndim == 0:
        array = np.full(n, float(array))
    if array.shape != (n,) or not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: expected {n} finite values, got {value!r}")
    return array


@dataclasses.dataclass(frozen=True)
class Arm1989Parameters:
    """Table 1 of the 1989 paper plus the optional non-ideal effects (see module doc)."""

    joint_names: tuple = ("joint2", "joint3")
    inertia: tuple = (82.5, 26.0)              # J_i, kg m^2
    damping: tuple = (130.0, 100.0)            # D_i, N m s/rad
    kp_amp: tuple = (22.7, 47.2)               # K_P,i, A/rad
    kd_amp: tuple = (20.4, 12.3)               # K_D,i, A/(rad/s)
    torque_constant: tuple = (45.7, 27.5)      # K_M,i, N m/A
    sample_period: float = 400e-6
    residual_gravity: tuple = (0.0, 0.0)       # G2, G3 amplitudes, N m
    coulomb_friction: tuple = (0.0, 0.0)       # N m
    static_friction: tuple = (0.0, 0.0)        # breakaway torque, N m (>= Coulomb level to matter)
    stick_velocity: float = 1e-4               # rad/s: below this a joint counts as at rest
    position_resolution: Optional[float] = None  # rad per level, e.g. POSITION_LSB
    velocity_resolution: Optional[float] = None  # rad/s per level, e.g. VELOCITY_LSB
    effort_limit: Optional[tuple] = None       # N m per joint on the total command
    # modes between commanded and acting torque
    transmission: TransmissionChain = TransmissionChain()

    @property
    def kp(self) -> np.ndarray:
        """Torque proportional gains K_P K_M, N m/rad."""
        return np.asarray(self.kp_amp) * np.asarray(self.torque_constant)

    @property
    def kd(self) -> np.ndarray:
        """Torque derivative gains K_D K_M, N m s/rad."""
        return np.asarray(self.kd_amp) * np.asarray(self.torque_constant)

    @property
    def is_linear(self) -> bool:
        """True when the closed loop with a PD law is LTI (no gravity, friction, quantisation,
        limits)."""
        return (not np.any(self.residual_gravity) and not np.any(self.coulomb_friction)
                and not np.any(self.static_friction) and self.position_resolution is None
                and self.velocity_resolution is None and self.effort_limit is None)


class Arm1989:
    """Decoupled linear joints with optional gravity, friction and sensor quantisation."""

    def __init__(self, parameters: Arm1989Parameters = Arm1989Parameters()):
        self.parameters = parameters
        n = len(parameters.joint_names)
        if n != 2 and np.any(parameters.residual_gravity):
            raise ILCInputError("residual_gravity is defined for the two-joint (joint2, joint3) "
                                "arm only")
        self.joint_names = tuple(parameters.joint_names)
        self.inertia = _vector("inertia", parameters.inertia, n)
        self.damping = _vector("damping", parameters.damping, n)
        if np.any(self.inertia <= 0) or np.any(self.damping < 0):
            raise ILCInputError("inertia must be positive and damping non-negative")
        self.residual_gravity = _vector("residual_gravity", parameters.residual_gravity, n)
        self.coulomb = _vector("coulomb_friction", parameters.coulomb_friction, n)
        self.static = _vector("static_friction", parameters.static_friction, n)
        for name, value in (("position_resolution", parameters.position_resolution),
                            ("velocity_resolution", parameters.velocity_resolution)):
            if value is not None and not (np.isfinite(value) and value > 0):
                raise ILCInputError(f"{name} must be positive or None, got {value!r}")
        self._discrete_cache = {}
        # flags checked once: the per-step path must not pay for effects that are off
        self._has_gravity = bool(np.any(self.residual_gravity))
        self._has_coulomb = bool(np.any(self.coulomb))
        self._has_static = bool(np.any(self.static))
        self._zeros = np.zeros(n)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    # --- continuous-time model -------------------------------------------------
    def gravity(self, position) -> np.ndarray:
        """Residual gravity torque g(q) (left-hand side of the dynamics), N m."""
        if not self._has_gravity:
            return self._zeros
        q2, q3 = position[0], position[1]
        outer = self.residual_gravity[1] * math.sin(q2 + q3)
        return -np.array([self.residual_gravity[0] * math.sin(q2) + outer, outer])

    def friction(self, velocity, drive=None) -> np.ndarray:
        """Coulomb friction torque opposing motion (or the drive, at rest), N m."""
        direction = np.sign(velocity)
        if drive is not None:
            resting = np.abs(velocity) < self.parameters.stick_velocity
            if resting.any():
                direction = np.where(resting, np.sign(drive), direction)
        return self.coulomb * direction

    def derivatives(self, state, effort, time: float = 0.0) -> np.ndarray:
        """d/dt [q, qdot] with effort u (N m), friction included."""
        n = self.n_joints
        q, qdot = state[:n], state[n:]
        return np.concatenate([qdot, self.acceleration(q, qdot, effort)])

    def acceleration(self, position, velocity, effort) -> np.ndarray:
        """qddot for effort u: the right-hand side, with friction; zero for a stuck joint."""
        drive = np.asarray(effort, float)
        if self._has_gravity:
            drive = drive - self.gravity(position)
        net = drive - self.damping * velocity
        if self._has_coulomb:
            net = net - self.friction(velocity, drive)
        acceleration = net / self.inertia
        if self._has_static:
            stuck = ((np.abs(velocity) < self.parameters.stick_velocity)
                     & (np.abs(drive) <= self.static))
            acceleration = np.where(stuck, 0.0, acceleration)
        return acceleration

    def inverse_dynamics(self, acceleration, velocity, position=None) -> np.ndarray:
        """u = J qddot + D qdot [+ g(q)] for arrays (n_samples, n_joints); friction not
        included."""
        torque = self.inertia * np.asarray(acceleration) + self.damping * np.asarray(velocity)
        if position is not None and self._has_gravity:
            torque = torque + np.apply_along_axis(self.gravity, 1, np.asarray(position, float))
        return torque

    # --- exact discretisation --------------------------------------------------
    def discretize(self, sample_period: Optional[float] = None):
        """Exact zero-order-hold matrices of the linear part, per joint.

        Returns (phi, gamma) of shapes (n_joints, 2, 2) and (n_joints, 2), with
        [q, qdot]_{n+1} = phi @ [q, qdot]_n + gamma * u_n, from the matrix
        exponential of the augmented matrix [[A, B], [0, 0]] * T.
        """
        period = float(self.parameters.sample_period if sample_period is None else sample_period)
        if not (np.isfinite(period) and period > 0):
            raise ILCInputError(f"sample_period must be positive, got {period!r}")
        if period not in self._discrete_cache:
            phi = np.empty((self.n_joints, 2, 2))
            gamma = np.empty((self.n_joints, 2))
            for i in range(self.n_joints):
                augmented = np.zeros((3, 3))
                augmented[0, 1] = 1.0
                augmented[1, 1] = -self.damping[i] / self.inertia[i]
                augmented[1, 2] = 1.0 / self.inertia[i]
                exponential = expm(augmented * period)
                phi[i] = exponential[:2, :2]
                gamma[i] = exponential[:2, 2]
            self._discrete_cache[period] = (phi, gamma)
        return self._discrete_cache[period]

    def _step_coefficients(self, sample_period):
        key = ("coefficients", sample_period)
        if key not in self._discrete_cache:
            phi, gamma = self.discretize(sample_period)
            self._discrete_cache[key] = (phi[:, 0, 0].copy(), phi[:, 0, 1].copy(),
                                         phi[:, 1, 1].copy(), gamma[:, 0].copy(),
                                         gamma[:, 1].copy())
        return self._discrete_cache[key]

    def step(self, state, effort, sample_period: Optional[float] = None) -> np.ndarray:
        """One sample period with ``effort`` held: exact for the linear part.

        Gravity and Coulomb friction are evaluated at the start of the step and
        held with the effort (a first-order error in T = 400 us); a joint at rest
        whose net drive is below its breakaway torque stays put.
        """
        n = self.n_joints
        return np.concatenate(self.step_split(state[:n], state[n:], effort, sample_period))

    def step_split(self, position, velocity, effort, sample_period: Optional[float] = None):
        """:meth:`step` on (position, velocity) arrays; returns the next pair."""
        p00, p01, p11, g0, g1 = self._step_coefficients(sample_period)
        drive = np.asarray(effort, float)
        if self._has_gravity:
            drive = drive - self.gravity(position)
        net = drive - self.friction(velocity, drive) if self._has_coulomb else drive
        q_next = p00 * position + p01 * velocity + g0 * net
        qdot_next = p11 * velocity + g1 * net
        if self._has_static:
            stuck = ((np.abs(velocity) < self.parameters.stick_velocity)
                     & (np.abs(drive) <= self.static))
            if stuck.any():
                q_next = np.where(stuck, position, q_next)
                qdot_next = np.where(stuck, 0.0, qdot_next)
        if self._has_coulomb:
            # Coulomb friction can stop a joint within a step but never reverse it.
            reversed_ = (qdot_next * velocity < 0.0) & (np.abs(drive) <= self.coulomb)
            if reversed_.any():
                qdot_next = np.where(reversed_, 0.0, qdot_next)
        return q_next, qdot_next

    # --- sensors ---------------------------------------------------------------
    def measure(self, state):
        """(position, velocity) as the resolvers/tachometers report them (quantised if enabled)."""
        n = self.n_joints
        return self.measure_split(state[:n], state[n:])

    def measure_split(self, q, qdot):
        """:meth:`measure` on (position, velocity) arrays."""
        if self.parameters.position_resolution is not None:
            q = (np.round(q / self.parameters.position_resolution)
                 * self.parameters.position_resolution)
        if self.parameters.velocity_resolution is not None:
            qdot = (np.round(qdot / self.parameters.velocity_resolution)
                    * self.parameters.velocity_resolution)
        return q, qdot

    # --- transfer functions (for the learning-filter certificates) ---------------
    def plant_transfer(self, joint: int):
        """p(s) = 1 / (J s^2 + D s) as (num, den), highest power first."""
        return np.array([1.0]), np.array([self.inertia[joint], self.damping[joint], 0.0])

    def closed_loop_transfer(self, joint: int, kp=None, kd=None,
                             transmission: Optional[TransmissionChain] = None):
        """w_i(s) = (K_D s + K_P) / (J s^2 + (D + K_D) s + K_P), eq. (16); torque gains.

        ``transmission``: the loop with those modes between the PD's torque and the joint
        (C P H / (1 + C P H)); None is the rigid loop of eq. (16) whatever this arm's own
        transmission (the certificate's nominal model is the paper's)."""
        kp = self.parameters.kp[joint] if kp is None else float(kp)
        kd = self.parameters.kd[joint] if kd is None else float(kd)
        if transmission:
            return closed_loop_with_transmission(self.inertia[joint], self.damping[joint], kp, kd,
                                                 transmission)
        return (np.array([kd, kp]),
                np.array([self.inertia[joint], self.damping[joint] + kd, kp]))

    def compliant_discretize(self, sample_period: Optional[float] = None):
        """Exact zero-order-hold matrices of a joint with this arm's transmission, per joint:
        (phi, gamma) of shapes (n_joints, 2 + 2m, 2 + 2m) and (n_joints, 2 + 2m) for the state
        [q, qdot, tau_1, tau_1', ...] with the commanded torque held over the period."""
        if not self.parameters.transmission:
            raise ILCInputError("compliant_discretize: this arm has no transmission modes (use "
                                "discretize)")
        period = float(self.parameters.sample_period if sample_period is None else sample_period)
        key = ("compliant", period)
        if key not in self._discrete_cache:
            chain_a, chain_b, chain_c = self.parameters.transmission.state_space()
            size = 2 + chain_a.shape[0]
            phi, gamma = np.empty((self.n_joints, size, size)), np.empty((self.n_joints, size))
            for i in range(self.n_joints):
                augmented = np.zeros((size + 1, size + 1))
                augmented[0, 1] = 1.0
                augmented[1, 1] = -self.damping[i] / self.inertia[i]
                # the acting torque drives the joint
                augmented[1, 2:size] = chain_c / self.inertia[i]
                augmented[2:size, 2:size] = chain_a
                # the commanded torque drives the chain
                augmented[2:size, size] = chain_b
                exponential = expm(augmented * period)
                phi[i], gamma[i] = exponential[:size, :size], exponential[:size, size]
            self._discrete_cache[key] = (phi, gamma)
        return self._discrete_cache[key]

    def feedforward_transfer(self, joint: int, kp=None, kd=None):
        """p / (1 + p c) = 1 / (J s^2 + (D + K_D) s + K_P): from the effort memory v to q
        (eq. 3)."""
        kp = self.parameters.kp[joint] if kp is None else float(kp)
        kd = self.parameters.kd[joint] if kd is None else float(kd)
        return np.array([1.0]), np.array([self.inertia[joint], self.damping[joint] + kd, kp])
