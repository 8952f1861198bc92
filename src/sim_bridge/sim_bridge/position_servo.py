"""The position-controlled arm's own servo behind a joint_trajectory_controller. No ROS here.

A position-controlled arm closes its position loop itself; joint_trajectory_controller only
writes the setpoint it samples from the trajectory. This models that inner loop as a PD per
joint from the sampled (position, velocity) setpoint, run every simulation step:

    u_i = kp_i (p_i - x_i) + kd_i (v_i - xdot_i),   clipped at the actuated joint's effort limit,

where p, v are the setpoint of commanded joint i and x, xdot the measured position and velocity
of its fed-back joint: the joint itself on a rigid arm; on an elastic-joint arm the motor
(``servo.fed_back_joints``), as De Luca & Ulivi 1992's motor PD feeds back motor variables only
while the reference is the link's. Unlike that law the servo has no model in it (no gravity
feed-forward, no theta_d = q_d + K^-1 e1(q_d)): what gravity and the springs make the arm lag
is left for the learning to take out, as a real arm's servo leaves it for its user.

The effort u goes to the joint that drives commanded joint i: itself, or the motor of its
elastic transmission. Before any trajectory and after a reset the servo holds the positions it
was given (``hold``), as joint_trajectory_controller holds position on activation.
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence, Tuple

import numpy as np

from .errors import SimulatorInputError
from .trajectory_interpolation import ActiveTrajectory, Setpoint, TrajectoryCommand

STAMP_TOLERANCE = 1e-9  # s: header stamps are whole nanoseconds, step times are k * period


@dataclasses.dataclass(frozen=True)
class ServoJoints:
    """Which joints the servo commands, feeds back and drives, pairwise (indices into the
    simulator's published joint order for the fed-back ones)."""

    commanded: Tuple[str, ...]   # the trajectory's joints (the links of an elastic arm)
    fed_back: Tuple[str, ...]    # measured joints the PD compares the setpoint with
    actuated: Tuple[str, ...]    # joints the effort goes to
    fed_back_index: np.ndarray   # in the published order
    commanded_index: np.ndarray  # in the published order


def servo_joints(commanded: Sequence[str], fed_back: Optional[Sequence[str]],
                 published: Sequence[str], actuated: Sequence[str],
                 driver_of: dict) -> ServoJoints:
    """Check the servo's joints against the robot. ``driver_of``: link joint -> its motor for
    elastic transmissions. SimulatorInputError names what does not fit."""
    commanded = tuple(commanded)
    fed_back = tuple(fed_back) if fed_back else commanded
    if not commanded:
        raise SimulatorInputError("command.joints is empty: the servo needs joints to command")
    if len(set(commanded)) != len(commanded):
        raise SimulatorInputError(f"command.joints names a joint twice: {list(commanded)}")
    unknown = [name for name in commanded + fed_back if name not in published]
    if unknown:
        raise SimulatorInputError(f"servo joint(s) {unknown} are not the robot's; its joints "
                                  f"are {list(published)}")
    if len(fed_back) != len(commanded):
        raise SimulatorInputError(f"servo.fed_back_joints {list(fed_back)} must pair "
                                  f"one-to-one with command.joints {list(commanded)}")
    drivers = []
    for name in commanded:
        driver = name if name in actuated else driver_of.get(name)
        if driver is None:
            raise SimulatorInputError(f"command.joints: nothing drives {name}; actuated joints "
                                      f"are {list(actuated)}")
        drivers.append(driver)
    if len(set(drivers)) != len(drivers):
        raise SimulatorInputError(f"command.joints {list(commanded)} share a drive: "
                                  f"{drivers}")
    return ServoJoints(commanded, fed_back, tuple(drivers),
                       np.array([list(published).index(name) for name in fed_back]),
                       np.array([list(published).index(name) for name in commanded]))


def per_joint_gain(value, joints: Sequence[str], label: str) -> np.ndarray:
    """One gain for all joints or one per joint, non-negative and finite."""
    gains = np.array(value, dtype=float).reshape(-1)
    if gains.size == 1:
        gains = np.full(len(joints), gains[0])
    if gains.size != len(joints):
        raise SimulatorInputError(f"{label} has {gains.size} values for the servo's "
                                  f"{len(joints)} joints {list(joints)}")
    if not np.all(np.isfinite(gains)) or np.any(gains < 0.0):
        raise SimulatorInputError(f"{label} must be finite and >= 0, got {gains.tolist()}")
    return gains


class PositionServo:
    """Samples the trajectory in force at each step and computes the PD's efforts."""

    def __init__(self, joints: ServoJoints, kp, kd, effort_limits: Sequence[float],
                 control_period: float):
        self.joints = joints
        self.kp = per_joint_gain(kp, joints.commanded, "servo.kp")
        self.kd = per_joint_gain(kd, joints.commanded, "servo.kd")
        self._limits = np.array(effort_limits, dtype=float)
        self._period = float(control_period)
        self._active: Optional[ActiveTrajectory] = None
        self._pending: Optional[TrajectoryCommand] = None
        self._setpoint = Setpoint.at_rest(np.zeros(len(joints.commanded)))
        self.trajectories_started = 0

    @property
    def setpoint(self) -> Setpoint:
        """The setpoint of the last step (or the held one)."""
        return self._setpoint

    @property
    def active(self) -> Optional[ActiveTrajectory]:
        return self._active

    @property
    def pending(self) -> Optional[TrajectoryCommand]:
        return self._pending

    def hold(self, positions: Sequence[float]) -> None:
        """Hold ``positions`` (commanded-joint order) at rest; drop every trajectory."""
        self._active = self._pending = None
        self._setpoint = Setpoint.at_rest(positions)

    def receive(self, trajectory: TrajectoryCommand) -> None:
        """Take ``trajectory`` (checked) over at its start time; a newer one replaces it until
        then."""
        self._pending = trajectory

    def efforts(self, now: float, positions: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """The efforts (actuated order of ``joints``) over the step from ``now``, from the
        measured published ``positions``, ``velocities``."""
        sample_time = now + self._period
        pending = self._pending
        # A trajectory takes over at the step whose setpoint time reaches its start (start now:
        # this step), from the setpoint in force.
        if pending is not None and pending.start_time <= sample_time + STAMP_TOLERANCE:
            self._start(pending, now)
        if self._active is not None:
            # The setpoint for the end of the step, as the controller writes the one for its next
            # cycle (command_next_, sampled one period ahead).
            self._setpoint = self._active.sample(sample_time)
        setpoint, index = self._setpoint, self.joints.fed_back_index
        effort = (self.kp * (setpoint.positions - positions[index])
                  + self.kd * (setpoint.velocities - velocities[index]))
        return np.clip(effort, -self._limits, self._limits)

    def _start(self, trajectory: TrajectoryCommand, now: float) -> None:
        self._pending = None
        start = trajectory.start_time if trajectory.start_time != 0.0 else now
        ordered = trajectory.for_joints(self.joints.commanded, self._setpoint)
        self._active = ActiveTrajectory(ordered, start, now, self._setpoint)
        self.trajectories_started += 1
