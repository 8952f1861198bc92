"""A trial as one joint trajectory, and the robot's states back on the trial's grid. No rclpy.

What a joint_trajectory_controller (JTC) is sent is the trial's reference plus the learned offset,
q_d + mu (De Luca & Ulivi's position-reference memory), sampled on the reference's grid. The
points are that signal's cubic spline (scipy's CubicSpline) evaluated every ``point_period`` s,
positions and velocities from the same spline, so that JTC's own cubic (Hermite) interpolation
between two points, which uses both, runs along the spline; its end velocities are the
reference's plus mu's slope at the start (a reference from rest is sent from rest), and zero at
the end, which JTC requires. Hermite interpolation
with exact velocities errs by at most (2 pi f h)^4 / 384 of a component of f Hz: points every
h = 10 ms keep a 5 Hz component within 3e-5 and a 20 Hz one within 0.7 %. The point period is a
whole number of sample periods, so that the points fall on samples and the last point is the
reference's last sample.

The recording: JTC's robot publishes joint_states on its own clock (joint_state_broadcaster's
order, any extra joints); the tracked joints' positions and velocities are picked by name and
interpolated linearly onto the trial's grid, start + n T in the robot's time, which the trajectory
was stamped to start at.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import List, Optional, Sequence

import numpy as np
from scipy.interpolate import CubicSpline

from ilc_core.trial import ILCInputError
from ilc_core.trial_bag import JOINT_TRAJECTORY, typestore
from ilc_formats.stamps import NANOSECONDS


class TrialAborted(Exception):
    """The trial cannot go on; the message is the abort reason."""


@dataclasses.dataclass(frozen=True)
class PlannedTrajectory:
    """The points of one trajectory_msgs/JointTrajectory: ``times`` s from its start (strictly
    increasing), ``positions`` / ``velocities`` of shape (points, joints); ``start_ns`` is its
    header stamp (the robot's time; 0: start on receipt)."""

    joint_names: tuple
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    start_ns: int = 0
    # s from the header stamp to the trial's sample 0 (its first point): the settle segment
    trial_start: float = 0.0

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def trial_start_ns(self) -> int:
        """The robot's time of the trial's sample 0."""
        return int(self.start_ns) + int(round(self.trial_start * NANOSECONDS))

    def starting_at(self, start_ns: int) -> "PlannedTrajectory":
        return dataclasses.replace(self, start_ns=int(start_ns))


def samples_per_point(point_period: float, sample_period: float) -> int:
    """``point_period`` as a whole number (>= 1) of sample periods; ILCInputError if it is not."""
    ratio = point_period / sample_period
    count = int(round(ratio))
    if count < 1 or abs(ratio - count) > 1e-6 * max(1.0, ratio):
        raise ILCInputError(f"trajectory.point_period {point_period:g} s is not a whole number of "
                            f"sample periods ({sample_period:g} s)")
    return count


def trial_trajectory(joint_names: Sequence[str], sample_period: float, played: np.ndarray,
                     point_period: float, end_velocities: Optional[np.ndarray] = None,
                     settle_time: float = 0.0) -> PlannedTrajectory:
    """The trajectory of the signal ``played`` (q_d + mu, shape (samples, joints), sample n at
    n T): a point every ``point_period`` s from 0 to the last sample (which is always a point).
    ``end_velocities`` (2, joints): the spline's velocity at the first and the last sample (the
    reference's, plus mu's slope there: a reference from rest starts the spline at rest); None:
    not-a-knot ends. ``settle_time`` > 0: the first point (the trial's sample 0) comes that long
    after the trajectory's start, so that JTC moves the setpoint from where it holds the arm to
    q_d(0) + mu(0) and the arm settles there before the trial."""
    played = np.asarray(played, dtype=float)
    n_samples = played.shape[0]
    if played.ndim != 2 or played.shape[1] != len(joint_names) or n_samples < 2:
        raise ILCInputError(f"a trajectory needs (samples >= 2, {len(joint_names)}) values, got "
                            f"shape {played.shape}")
    if not np.all(np.isfinite(played)):
        raise ILCInputError("the trajectory to send has non-finite values")
    step = samples_per_point(point_period, sample_period)
    indices = list(range(0, n_samples, step))
    if indices[-1] != n_samples - 1:
        indices.append(n_samples - 1)
    grid = np.arange(n_samples) * sample_period
    ends = "not-a-knot" if end_velocities is None else (
        (1, np.asarray(end_velocities[0], dtype=float)),
        (1, np.asarray(end_velocities[1], dtype=float)))
    spline = CubicSpline(grid, played, axis=0, bc_type=ends)
    times = grid[indices]
    velocities = spline(times, 1)
    # JTC refuses a trajectory that does not end at rest (allow_nonzero_velocity_at_trajectory_end
    # is false by default): the last point's velocity is exactly zero.
    velocities[-1] = 0.0
    return PlannedTrajectory(tuple(joint_names), times + settle_time, played[indices], velocities,
                             trial_start=float(settle_time))


def trajectory_cdr(trajectory: PlannedTrajectory) -> bytes:
    """The trajectory as a serialized (CDR, little-endian) trajectory_msgs/JointTrajectory, as the
    bag stores it: the same fields the node publishes (rosbags' serializer, whose bytes its
    reader takes back; FastCDR's trailing padding it refuses)."""
    store = _store()
    types = store.types

    def duration(seconds: float):
        sec, nanosec = divmod(int(round(float(seconds) * NANOSECONDS)), NANOSECONDS)
        return types["builtin_interfaces/msg/Duration"](sec=sec, nanosec=nanosec)

    sec, nanosec = divmod(int(trajectory.start_ns), NANOSECONDS)
    empty = np.zeros(0)
    message = types[JOINT_TRAJECTORY](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec), frame_id=""),
        joint_names=list(trajectory.joint_names),
        points=[types["trajectory_msgs/msg/JointTrajectoryPoint"](
            positions=np.asarray(p, dtype=float), velocities=np.asarray(v, dtype=float),
            accelerations=empty, effort=empty, time_from_start=duration(t))
            for t, p, v in zip(trajectory.times, trajectory.positions, trajectory.velocities)])
    return bytes(store.serialize_cdr(message, JOINT_TRAJECTORY))


@functools.lru_cache(maxsize=1)
def _store():
    return typestore()


def move_trajectory(joint_names: Sequence[str], target: Sequence[float],
                    duration: float) -> PlannedTrajectory:
    """One point: ``target`` at rest after ``duration`` s (JTC interpolates from where the arm
    is); the repositioning move of reset.mode trajectory."""
    target = np.asarray(target, dtype=float).reshape(1, -1)
    return PlannedTrajectory(tuple(joint_names), np.array([float(duration)]), target,
                             np.zeros_like(target))


@dataclasses.dataclass
class StateLog:
    """The tracked joints' states as received (stamps in ns, the robot's time), picked by name
    from each joint_states message."""

    joint_names: tuple
    stamps_ns: List[int] = dataclasses.field(default_factory=list)
    positions: List[np.ndarray] = dataclasses.field(default_factory=list)
    velocities: List[Optional[np.ndarray]] = dataclasses.field(default_factory=list)

    def add(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
            velocities: Sequence[float]) -> None:
        """Record one state; TrialAborted naming a missing joint or a non-finite value."""
        position, velocity = picked(self.joint_names, names, positions, velocities)
        if self.stamps_ns and stamp_ns <= self.stamps_ns[-1]:
            return  # a state republished (the same stamp), or one from before the last
        self.stamps_ns.append(int(stamp_ns))
        self.positions.append(position)
        self.velocities.append(velocity)

    @property
    def last_stamp_ns(self) -> Optional[int]:
        return self.stamps_ns[-1] if self.stamps_ns else None


def picked(joint_names: Sequence[str], names: Sequence[str], positions: Sequence[float],
           velocities: Sequence[float]):
    """(positions, velocities or None) of ``joint_names`` from one state; TrialAborted naming a
    missing joint, a position missing or a non-finite value."""
    missing = [name for name in joint_names if name not in names]
    if missing:
        raise TrialAborted(f"joint_states has no joint(s) {missing} (it names {list(names)})")
    if len(positions) != len(names):
        raise TrialAborted(f"joint_states has {len(names)} names but {len(positions)} positions")
    order = [list(names).index(name) for name in joint_names]
    position = np.asarray([positions[i] for i in order], dtype=float)
    velocity = (np.asarray([velocities[i] for i in order], dtype=float)
                if len(velocities) == len(names) else None)
    for what, values in (("position", position), ("velocity", velocity)):
        if values is not None and not np.all(np.isfinite(values)):
            bad = int(np.argmax(~np.isfinite(values)))
            raise TrialAborted(f"joint_states {what} of {joint_names[bad]} is not finite "
                               f"({values[bad]!r})")
    return position, velocity


@dataclasses.dataclass(frozen=True)
class Resampled:
    """The states on the grid: ``count`` samples (the grid points the log covers from sample 0
    on), positions and velocities of shape (count, joints); ``velocity_source`` says whether
    the robot's velocities were used or the positions differentiated (a robot without them)."""

    count: int
    stamps_ns: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    velocity_source: str


def resample(log: StateLog, start_ns: int, sample_period: float, n_samples: int) -> Resampled:
    """The log's states at start + n T, n = 0 .. (as far as the log reaches, at most n_samples),
    linearly interpolated between the two states around each."""
    grid = start_ns + np.rint(np.arange(n_samples) * sample_period * NANOSECONDS).astype(np.int64)
    stamps = np.asarray(log.stamps_ns, dtype=np.int64)
    joints = len(log.joint_names)
    if stamps.size == 0 or stamps[0] > grid[0]:
        empty = np.zeros((0, joints))
        return Resampled(0, grid[:0], empty, empty, "joint_states")
    count = int(np.searchsorted(grid, stamps[-1], side="right"))
    times = (stamps - start_ns) / NANOSECONDS
    at = (grid[:count] - start_ns) / NANOSECONDS
    positions = np.asarray(log.positions)
    position = np.column_stack([np.interp(at, times, positions[:, j]) for j in range(joints)]) \
        if count else np.zeros((0, joints))
    if all(v is not None for v in log.velocities):
        velocities = np.asarray(log.velocities)
        velocity = (np.column_stack([np.interp(at, times, velocities[:, j])
                                     for j in range(joints)])
                    if count else np.zeros((0, joints)))
        source = "joint_states"
    else:
        velocity = (np.gradient(position, sample_period, axis=0) if count > 1
                    else np.zeros_like(position))
        source = "differentiated positions"
    return Resampled(count, grid[:count], position, velocity, source)


def settled(log: StateLog, target: np.ndarray, since_ns: int, settle_time: float,
            position_tolerance: float) -> bool:
    """Whether every state of the last ``settle_time`` s (robot time, from ``since_ns`` on) is
    within ``position_tolerance`` rad of ``target`` on every joint, over a whole settle_time."""
    if not log.stamps_ns or log.stamps_ns[-1] - since_ns < settle_time * NANOSECONDS:
        return False
    window_start = log.stamps_ns[-1] - int(math.ceil(settle_time * NANOSECONDS))
    for stamp, position in zip(reversed(log.stamps_ns), reversed(log.positions)):
        if stamp < window_start:
            break
        if np.max(np.abs(position - target)) > position_tolerance:
            return False
    return True
