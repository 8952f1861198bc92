"""The feedback laws the learning is plugged into, vectorised over joints.

Both laws have a per-step call for a real-time loop (arguments are 1-D arrays
over joints; pass ``out`` to reuse a buffer, nothing else is allocated except
what the optional gravity callable returns) and a ``*_series`` call that works
on whole (n_samples, n_joints) trials at once.

Efforts are in the plant's input unit (N m for the arms). For the 1989 arm the
paper's gains are in A/rad and A/(rad/s); multiply by the torque constant
K_M (N m/A) to get the torque gains used here (:func:`amp_gains_to_torque`).
"""

from __future__ import annotations

from typing import Callable, Optional, Sequence

import numpy as np

from .trial import ILCInputError

__all__ = ["JointPD", "MotorPD", "amp_gains_to_torque", "saturate"]


def _gains(name: str, value, n_joints: Optional[int] = None,
           allow_zero: bool = True) -> np.ndarray:
    array = np.atleast_1d(np.asarray(value, dtype=float)).copy()
    if array.ndim != 1:
        raise ILCInputError(f"{name}: expected one value per joint, got shape {array.shape}")
    if n_joints is not None and array.shape[0] != n_joints:
        if array.shape[0] == 1:
            array = np.full(n_joints, array[0])
        else:
            raise ILCInputError(f"{name}: has {array.shape[0]} value(s), expected {n_joints}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: non-finite gain in {array.tolist()}")
    bad = np.flatnonzero(array < 0.0) if allow_zero else np.flatnonzero(array <= 0.0)
    if bad.size:
        relation = "non-negative" if allow_zero else "positive"
        raise ILCInputError(f"{name}: joint {bad[0]} must be {relation}, got {array[bad[0]]}")
    return array


def _limits(effort_limit, n_joints: int) -> Optional[np.ndarray]:
    if effort_limit is None:
        return None
    limit = np.atleast_1d(np.asarray(effort_limit, dtype=float)).copy()
    if limit.shape[0] == 1:
        limit = np.full(n_joints, limit[0])
    if limit.shape != (n_joints,) or np.any(~(limit > 0.0)):
        raise ILCInputError("effort_limit: need one positive value (or inf) per joint, got "
                            f"{limit.tolist()}")
    return limit


def amp_gains_to_torque(gain_amp, torque_constant) -> np.ndarray:
    """Gain in A per unit error times motor torque constant (N m/A) -> N m per unit.

    Parameters
    ----------
    gain_amp : array_like
        Gains in A per unit error (the 1989 paper's Table 1).
    torque_constant : array_like
        K_M per joint, N m/A.

    Returns
    -------
    numpy.ndarray
        Torque gains, N m per unit error.
    """
    return np.asarray(gain_amp, dtype=float) * np.asarray(torque_constant, dtype=float)


def saturate(effort, limit, out=None):
    """Clip ``effort`` to +-``limit``.

    Parameters
    ----------
    effort : array_like
        The efforts.
    limit : array_like or None
        Positive limit(s), broadcast against ``effort``; None: no clipping.
    out : numpy.ndarray, optional
        Buffer for the clipped efforts.

    Returns
    -------
    clipped : numpy.ndarray
        The clipped efforts (``out`` when given).
    saturated : numpy.ndarray of bool
        Where |effort| exceeded the limit.
    """
    effort = np.asarray(effort, dtype=float)
    if limit is None:
        if out is None:
            return effort.copy(), np.zeros(effort.shape, bool)
        out[...] = effort
        return out, np.zeros(effort.shape, bool)
    saturated = np.abs(effort) > limit
    return np.clip(effort, -limit, limit, out=out), saturated


class JointPD:
    """u' = K_P (q_d - q) + K_D (qdot_d - qdot) [+ g(q)]   (De Luca et al. 1989, eq. 14).

    ``gravity`` is an optional callable q -> g(q) (same shape as q) for the
    gravity compensation term; the 1989 experiments ran without it because
    springs balance ~90 % of the load. ``effort_limit`` clips the total command
    (feedback + feedforward) in :meth:`command`, and ``saturated`` records which
    joints hit the limit on the last call.

    Parameters
    ----------
    kp, kd : array_like
        Non-negative torque gains per joint (N m/rad, N m s/rad); one value is broadcast
        to every joint of ``kp``.
    gravity : callable, optional
        q -> g(q), added to the feedback.
    effort_limit : float or array_like, optional
        Positive limit (or inf) per joint on the total command; None: unlimited.
    joint_names : sequence of str, optional
        One per gain.

    Raises
    ------
    ILCInputError
        Negative or non-finite gains, mismatched lengths, or a gravity that is not callable.
    """

    def __init__(self, kp, kd, gravity: Optional[Callable] = None, effort_limit=None,
                 joint_names: Optional[Sequence[str]] = None):
        self.kp = _gains("kp", kp)
        n_joints = self.kp.shape[0]
        self.kd = _gains("kd", kd, n_joints)
        if gravity is not None and not callable(gravity):
            raise ILCInputError("gravity must be a callable q -> g(q) or None")
        self.gravity = gravity
        self.effort_limit = _limits(effort_limit, n_joints)
        self.joint_names = tuple(joint_names) if joint_names is not None else None
        if self.joint_names is not None and len(self.joint_names) != n_joints:
            raise ILCInputError(f"joint_names has {len(self.joint_names)} names for {n_joints} "
                                "gains")
        self.saturated = np.zeros(n_joints, dtype=bool)
        self._scratch = np.empty(n_joints)

    @property
    def n_joints(self) -> int:
        return self.kp.shape[0]

    def feedback(self, position_reference, velocity_reference, position, velocity,
                 out=None) -> np.ndarray:
        """u' for one sample.

        Parameters
        ----------
        position_reference, velocity_reference, position, velocity : array_like, shape (n_joints,)
            q_d, qdot_d, q, qdot.
        out : numpy.ndarray, optional
            Buffer for the result.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
        """
        out = np.subtract(position_reference, position, out=out)
        out *= self.kp
        np.subtract(velocity_reference, velocity, out=self._scratch)
        self._scratch *= self.kd
        out += self._scratch
        if self.gravity is not None:
            out += self.gravity(position)
        return out

    def command(self, feedback_effort, feedforward=None, out=None) -> np.ndarray:
        """Total effort u' + v, clipped to the limit; updates ``saturated``.

        Parameters
        ----------
        feedback_effort : array_like, shape (n_joints,)
            u'.
        feedforward : array_like, optional
            v; None: no feedforward.
        out : numpy.ndarray, optional
            Buffer for the result.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
        """
        if out is None:
            out = np.array(feedback_effort, dtype=float)
        else:
            out[...] = feedback_effort
        if feedforward is not None:
            out += feedforward
        if self.effort_limit is not None:
            np.greater(np.abs(out), self.effort_limit, out=self.saturated)
            np.clip(out, -self.effort_limit, self.effort_limit, out=out)
        return out

    def feedback_series(self, position_reference, velocity_reference, position,
                        velocity) -> np.ndarray:
        """u' for whole trials (unclipped).

        Parameters
        ----------
        position_reference, velocity_reference, position, velocity : array_like
            Shape (n_samples, n_joints).

        Returns
        -------
        numpy.ndarray, shape (n_samples, n_joints)
        """
        effort = self.kp * (np.asarray(position_reference) - position) \
            + self.kd * (np.asarray(velocity_reference) - velocity)
        if self.gravity is not None:
            effort = effort + np.apply_along_axis(self.gravity, 1, np.asarray(position, float))
        return effort


class MotorPD:
    """Motor-side PD of De Luca & Ulivi 1992, eqs. (2)-(3):

        theta_d = q_d + K_E^-1 e1(q_d),   u = K_P (theta_d - theta) - K_D thetadot + e1(q_d).

    Only motor position and velocity are fed back. ``link_reference`` is the
    reference input v of Fig. 1, i.e. y_d + mu when a learned memory is
    played: the memory shifts the link reference *before* theta_d and the
    gravity term are computed. Then a constant offset mu moves the regulated
    link set-point by exactly mu (property P4 applied to q_d + mu), so the
    loop from v to q has unit static gain in every configuration, the w(s)
    the learning filters are designed on. Adding mu to theta_d instead gives
    a static gain [K_P (I + K_E^-1 G0) + G0]^-1 K_P from the offset to q
    (G0 = d e1/d q), which is I only where the gravity gradient vanishes
    (e.g. the horizontal q = 0 of the paper's linearisation).

    Parameters
    ----------
    kp, kd : array_like
        Non-negative motor-side torque gains per joint.
    stiffness : array_like
        K_E, positive joint stiffness per joint.
    gravity : callable
        q -> e1(q), the gravity term.
    effort_limit : float or array_like, optional
        Positive limit (or inf) per joint; None: unlimited.
    joint_names : sequence of str, optional
        One per gain.
    """

    def __init__(self, kp, kd, stiffness, gravity: Callable, effort_limit=None,
                 joint_names: Optional[Sequence[str]] = None):
        self.kp = _gains("kp", kp)
        n_joints = self.kp.shape[0]
        self.kd = _gains("kd", kd, n_joints)
        self.stiffness = _gains("stiffness", stiffness, n_joints, allow_zero=False)
        if not callable(gravity):
            raise ILCInputError("gravity must be a callable q -> e1(q)")
        self.gravity = gravity
        self.effort_limit = _limits(effort_limit, n_joints)
        self.joint_names = tuple(joint_names) if joint_names is not None else None
        self.saturated = np.zeros(n_joints, dtype=bool)
        self._scratch = np.empty(n_joints)

    @property
    def n_joints(self) -> int:
        return self.kp.shape[0]

    def motor_reference(self, link_reference) -> np.ndarray:
        """theta_d = q_d + K_E^-1 e1(q_d) (eq. 3).

        Parameters
        ----------
        link_reference : array_like, shape (n_joints,) or (n_samples, n_joints)
            The link reference v (y_d + mu with a memory played).

        Returns
        -------
        numpy.ndarray
            theta_d, the shape of ``link_reference``.
        """
        link_reference = np.asarray(link_reference, dtype=float)
        if link_reference.ndim == 1:
            return link_reference + self.gravity(link_reference) / self.stiffness
        return (link_reference
                + np.apply_along_axis(self.gravity, 1, link_reference) / self.stiffness)

    def feedback(self, link_reference, motor_position, motor_velocity, out=None) -> np.ndarray:
        """u for one sample; clipped to the limit (``saturated`` is updated).

        Parameters
        ----------
        link_reference, motor_position, motor_velocity : array_like, shape (n_joints,)
            v, theta, thetadot.
        out : numpy.ndarray, optional
            Buffer for the result.

        Returns
        -------
        numpy.ndarray, shape (n_joints,)
        """
        gravity = self.gravity(link_reference)
        out = np.divide(gravity, self.stiffness, out=out)
        out += link_reference
        out -= motor_position
        out *= self.kp
        np.multiply(self.kd, motor_velocity, out=self._scratch)
        out -= self._scratch
        out += gravity
        if self.effort_limit is not None:
            np.greater(np.abs(out), self.effort_limit, out=self.saturated)
            np.clip(out, -self.effort_limit, self.effort_limit, out=out)
        return out

    def feedback_series(self, link_reference, motor_position, motor_velocity) -> np.ndarray:
        """u for whole trials (unclipped).

        Parameters
        ----------
        link_reference, motor_position, motor_velocity : array_like
            Shape (n_samples, n_joints).

        Returns
        -------
        numpy.ndarray, shape (n_samples, n_joints)
        """
        link_reference = np.asarray(link_reference, dtype=float)
        gravity = np.apply_along_axis(self.gravity, 1, link_reference)
        theta_d = link_reference + gravity / self.stiffness
        return self.kp * (theta_d - motor_position) - self.kd * motor_velocity + gravity
