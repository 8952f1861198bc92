"""A trajectory_msgs/JointTrajectory sampled as ros2_controllers' joint_trajectory_controller does.

No ROS here: ``trajectory_servo`` turns the message into a ``TrajectoryCommand`` and the servo
(``position_servo``) samples it once per simulation step. Written from reading the Jazzy
sources of joint_trajectory_controller, not copied from them:

* trajectory.cpp, ``Trajectory::interpolate_between_points``: the segment's degree follows what
  BOTH its points give: positions only -> linear, positions and velocities -> cubic Hermite,
  positions, velocities and accelerations -> quintic (``interpolate_segment``);
* trajectory.cpp, ``Trajectory::sample``: a header stamp of zero starts the trajectory when it is
  first sampled, otherwise at the stamp; before the first point the setpoint runs from the state
  before the trajectory (``state_before_traj_msg``) to the first point; after the last point
  the last point holds (``ActiveTrajectory.sample``);
* joint_trajectory_controller.cpp, ``validate_trajectory_msg``: what is refused (unknown or
  repeated joints, no points, fields of the wrong length, time_from_start not strictly
  increasing, a non-zero velocity at the last point, a trajectory that ends in the past) and
  ``fill_partial_goal``: joints left out hold their position with zero velocity
  (``TrajectoryCommand.for_joints``).

Where this differs from the controller, deliberately:
NaN/inf values are refused (the controller does not check); accelerations without velocities
are refused (the controller's interpolation has no branch for them); the state before the
trajectory is the setpoint in force, as with the controller's ``interpolate_from_desired_state``
(its default interpolates from the measured state); and a trajectory stamped in the future
takes over at its start time, not on arrival, so that what the arm does depends on simulation
time only, not on when the message happened to arrive.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from .errors import SimulatorInputError

# The controller refuses a last point faster than this (std::numeric_limits<float>::epsilon()).
FINAL_VELOCITY_TOLERANCE = float(np.finfo(np.float32).eps)


@dataclasses.dataclass(frozen=True)
class Setpoint:
    """What the servo is asked for at one instant, one value per joint (servo order)."""

    positions: np.ndarray      # rad
    velocities: np.ndarray     # rad/s
    accelerations: np.ndarray  # rad/s^2

    @classmethod
    def at_rest(cls, positions: Sequence[float]) -> "Setpoint":
        held = np.array(positions, dtype=float)
        return cls(held, np.zeros_like(held), np.zeros_like(held))


@dataclasses.dataclass(frozen=True)
class TrajectoryPoint:
    """One point of a JointTrajectory; None: the message left the field empty."""

    time_from_start: float                  # s
    positions: np.ndarray
    velocities: Optional[np.ndarray] = None
    accelerations: Optional[np.ndarray] = None


@dataclasses.dataclass(frozen=True)
class TrajectoryCommand:
    """A checked JointTrajectory: ``start_time`` in simulation seconds, 0.0 = "start now"."""

    joint_names: Tuple[str, ...]
    start_time: float
    points: Tuple[TrajectoryPoint, ...]

    @property
    def end_time(self) -> float:
        """Simulation time of the last point (for a start-now trajectory: its duration)."""
        return self.start_time + self.points[-1].time_from_start

    def for_joints(self, joints: Sequence[str], held: Setpoint) -> "TrajectoryCommand":
        """The trajectory in ``joints`` order; joints it leaves out hold ``held``'s position with
        zero velocity and acceleration (fill_partial_goal)."""
        order = [self.joint_names.index(name) if name in self.joint_names else None
                 for name in joints]
        if order == list(range(len(self.joint_names))):
            return self

        def arrange(values: Optional[np.ndarray], fill: np.ndarray) -> Optional[np.ndarray]:
            if values is None:
                return None
            return np.array([values[i] if i is not None else fill[j]
                             for j, i in enumerate(order)])

        rest = np.zeros(len(joints))
        points = tuple(TrajectoryPoint(point.time_from_start,
                                       arrange(point.positions, held.positions),
                                       arrange(point.velocities, rest),
                                       arrange(point.accelerations, rest))
                       for point in self.points)
        return TrajectoryCommand(tuple(joints), self.start_time, points)


def _field(values, label: str, index: int, joint_count: int, required: bool
           ) -> Optional[np.ndarray]:
    if len(values) == 0:
        if required:
            raise SimulatorInputError(f"trajectory point {index} has no positions")
        return None
    if len(values) != joint_count:
        raise SimulatorInputError(f"trajectory point {index} has {len(values)} {label} for "
                                  f"{joint_count} joints")
    array = np.array(values, dtype=float)
    if not np.all(np.isfinite(array)):
        raise SimulatorInputError(f"trajectory point {index} has non-finite {label} "
                                  f"{array.tolist()}")
    return array


def checked_trajectory(joint_names: Sequence[str], start_time: float,
                       points: Sequence[Tuple[float, Sequence[float], Sequence[float],
                                              Sequence[float]]],
                       allowed_joints: Sequence[str], now: float) -> TrajectoryCommand:
    """A ``TrajectoryCommand`` from a message's fields, or SimulatorInputError naming the problem.

    ``points``: (time_from_start s, positions, velocities, accelerations) each; empty sequences
    for fields the message left out. ``start_time`` and ``now`` in simulation seconds.
    """
    names = tuple(str(name) for name in joint_names)
    if not names:
        raise SimulatorInputError("trajectory has no joint_names")
    if len(set(names)) != len(names):
        raise SimulatorInputError(f"trajectory names a joint twice: {list(names)}")
    unknown = [name for name in names if name not in allowed_joints]
    if unknown:
        raise SimulatorInputError(f"trajectory for unknown joint(s) {unknown}; the servo's "
                                  f"joints are {list(allowed_joints)}")
    if not points:
        raise SimulatorInputError("trajectory has no points")
    if not math.isfinite(start_time):
        raise SimulatorInputError(f"trajectory start time must be finite, got {start_time}")
    checked = []
    for index, (time_from_start, positions, velocities, accelerations) in enumerate(points):
        if not math.isfinite(time_from_start) or time_from_start < 0.0:
            raise SimulatorInputError(f"trajectory point {index} has time_from_start "
                                      f"{time_from_start} s (must be finite and >= 0)")
        if checked and time_from_start <= checked[-1].time_from_start:
            raise SimulatorInputError(
                f"trajectory time_from_start is not strictly increasing: point {index - 1} at "
                f"{checked[-1].time_from_start} s, point {index} at {time_from_start} s")
        point = TrajectoryPoint(float(time_from_start),
                                _field(positions, "positions", index, len(names), True),
                                _field(velocities, "velocities", index, len(names), False),
                                _field(accelerations, "accelerations", index, len(names), False))
        if point.accelerations is not None and point.velocities is None:
            raise SimulatorInputError(f"trajectory point {index} has accelerations but no "
                                      "velocities (quintic segments need both)")
        checked.append(point)
    last = checked[-1]
    if last.velocities is not None and np.any(np.abs(last.velocities)
                                              > FINAL_VELOCITY_TOLERANCE):
        moving = [name for name, v in zip(names, last.velocities)
                  if abs(v) > FINAL_VELOCITY_TOLERANCE]
        raise SimulatorInputError(f"trajectory's last point has a non-zero velocity for "
                                  f"{moving} (as joint_trajectory_controller, the arm must end "
                                  "at rest)")
    trajectory = TrajectoryCommand(names, float(start_time), tuple(checked))
    if start_time != 0.0 and trajectory.end_time < now:
        raise SimulatorInputError(f"trajectory starts at {start_time:.6f} s and ends at "
                                  f"{trajectory.end_time:.6f} s, before the simulation time "
                                  f"{now:.6f} s")
    return trajectory


def interpolate_segment(time_a: float, a: TrajectoryPoint, time_b: float, b: TrajectoryPoint,
                        sample_time: float) -> Setpoint:
    """The setpoint at ``sample_time`` in [time_a, time_b] between points a and b.

    The polynomial's degree is the most both points allow (interpolate_between_points):
    linear through the positions, the cubic Hermite matching positions and velocities at both
    ends, or the quintic also matching accelerations.
    """
    duration = time_b - time_a
    tau = min(max(sample_time - time_a, 0.0), duration)
    p0, p1 = a.positions, b.positions
    if duration <= 0.0:
        return Setpoint(p1.copy(), np.zeros_like(p1), np.zeros_like(p1))
    if a.velocities is None or b.velocities is None:
        slope = (p1 - p0) / duration
        return Setpoint(p0 + slope * tau, slope, np.zeros_like(p0))
    v0, v1 = a.velocities, b.velocities
    rise = p1 - p0
    if a.accelerations is None or b.accelerations is None:
        # p(tau) = p0 + v0 tau + c2 tau^2 + c3 tau^3 with p(T) = p1, p'(T) = v1
        c2 = (3.0 * rise - (2.0 * v0 + v1) * duration) / duration ** 2
        c3 = (-2.0 * rise + (v0 + v1) * duration) / duration ** 3
        return Setpoint(p0 + tau * (v0 + tau * (c2 + tau * c3)),
                        v0 + tau * (2.0 * c2 + 3.0 * c3 * tau),
                        2.0 * c2 + 6.0 * c3 * tau)
    a0, a1 = a.accelerations, b.accelerations
    # p(tau) = p0 + v0 tau + a0/2 tau^2 + c3 tau^3 + c4 tau^4 + c5 tau^5, matching p, p', p'' at T
    T = duration
    c3 = (20.0 * rise - (8.0 * v1 + 12.0 * v0) * T - (3.0 * a0 - a1) * T ** 2) / (2.0 * T ** 3)
    c4 = (-30.0 * rise + (14.0 * v1 + 16.0 * v0) * T + (3.0 * a0 - 2.0 * a1) * T ** 2) / (
        2.0 * T ** 4)
    c5 = (12.0 * rise - 6.0 * (v1 + v0) * T + (a1 - a0) * T ** 2) / (2.0 * T ** 5)
    c2 = 0.5 * a0
    return Setpoint(p0 + tau * (v0 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5)))),
                    v0 + tau * (2.0 * c2 + tau * (3.0 * c3 + tau * (4.0 * c4 + tau * 5.0 * c5))),
                    2.0 * c2 + tau * (6.0 * c3 + tau * (12.0 * c4 + tau * 20.0 * c5)))


class ActiveTrajectory:
    """A trajectory in force: started at ``start_time``, taken over from ``before`` (the
    setpoint at ``before_time``). Joints in the trajectory's order."""

    def __init__(self, trajectory: TrajectoryCommand, start_time: float, before_time: float,
                 before: Setpoint):
        self.trajectory = trajectory
        self.start_time = start_time
        self.before_time = before_time
        first = trajectory.points[0]
        # The state before carries the fields the first point has, so the segment to the first
        # point has the degree of the rest (set_point_before_trajectory_msg).
        self._before = TrajectoryPoint(
            0.0, before.positions,
            before.velocities if first.velocities is not None else None,
            before.accelerations if first.accelerations is not None else None)
        self._times = [start_time + point.time_from_start for point in trajectory.points]
        last = trajectory.points[-1]
        zeros = np.zeros_like(last.positions)
        self._final = Setpoint(last.positions,
                               last.velocities if last.velocities is not None else zeros,
                               last.accelerations if last.accelerations is not None else zeros)

    @property
    def end_time(self) -> float:
        return self._times[-1]

    def sample(self, sample_time: float) -> Setpoint:
        """The setpoint at ``sample_time`` (simulation s), not before ``before_time``."""
        times, points = self._times, self.trajectory.points
        if sample_time < times[0]:
            return interpolate_segment(self.before_time, self._before, times[0], points[0],
                                       sample_time)
        if sample_time >= times[-1]:
            return self._final
        # the segment [t_i, t_i+1) that holds sample_time
        index = bisect.bisect_right(times, sample_time) - 1
        return interpolate_segment(times[index], points[index], times[index + 1],
                                   points[index + 1], sample_time)
