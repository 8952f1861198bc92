"""Reference trajectories sampled on a fixed grid, with analytic derivatives.

A :class:`Reference` holds per-sample position, velocity and acceleration (and
jerk where the profile defines it) of shape (n_samples, n_joints). Sample n is
at time n * sample_period; builders include the end point, so a profile of
duration D at period T has round(D / T) + 1 samples and its last sample is the
final rest value.

Builders that come from the founding papers compute their derivatives from the
polynomial pieces (scipy.interpolate.PPoly), never by finite differences, and
keep the pieces so that higher derivatives (needed e.g. by the elastic-joint
inverse, which uses up to the 6th) are exact too.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

import numpy as np
from scipy.interpolate import CubicSpline, PPoly

from .trial import ILCInputError, SampledSeries, as_series, check_joint_names, check_sample_period

__all__ = [
    "Reference",
    "piecewise_polynomial_reference",
    "back_and_forth_trapezoid",
    "deluca_1989_reference",
    "quintic_point_to_point",
    "deluca_ulivi_1992_reference",
    "kavli_1992_reference",
    "oh_1988_two_link_reference",
    "oh_1988_example1_reference",
    "reference_from_samples",
    "reference_from_csv",
]

# Rounding slack when a duration is meant to be a whole number of periods.
_GRID_TOLERANCE = 1e-9


@dataclasses.dataclass(frozen=True, eq=False)
class Reference(SampledSeries):
    """A joint-space reference on a fixed time grid.

    ``piecewise`` (optional) is one scalar scipy PPoly per joint giving
    position as a function of time; when present, :meth:`derivative` is exact
    for any order. ``unit`` names the position unit ('rad', or 'resolver
    units' for Kavli's robot); velocities are unit/s, accelerations unit/s^2.
    """

    joint_names: tuple
    sample_period: float
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: Optional[np.ndarray] = None
    unit: str = "rad"
    description: str = ""
    piecewise: Optional[tuple] = dataclasses.field(default=None, repr=False)

    def __post_init__(self):
        names = check_joint_names(self.joint_names)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "sample_period", check_sample_period(self.sample_period))
        position = as_series("reference position", self.position, len(names))
        object.__setattr__(self, "position", position)
        n_samples = position.shape[0]
        for field in ("velocity", "acceleration", "jerk"):
            value = getattr(self, field)
            if value is not None:
                object.__setattr__(self, field, as_series(
                    f"reference {field}", value, len(names), n_samples))
        if self.piecewise is not None:
            pieces = tuple(self.piecewise)
            if len(pieces) != len(names):
                raise ILCInputError(
                    f"piecewise: has {len(pieces)} polynomial(s), expected one per joint "
                    f"({len(names)})")
            object.__setattr__(self, "piecewise", pieces)

    @property
    def n_samples(self) -> int:
        return self.position.shape[0]

    @property
    def duration(self) -> float:
        """Time of the last sample (the grid includes both ends)."""
        return (self.n_samples - 1) * self.sample_period

    def derivative(self, order: int) -> np.ndarray:
        """Samples of the ``order``-th time derivative, shape (n_samples, n_joints).

        Exact from the polynomial pieces when the reference has them; otherwise
        only the stored orders 0-2 (and 3 when jerk is stored) are available.
        At a breakpoint the right-hand piece is used (the value the trajectory
        takes from that instant on).
        """
        order = int(order)
        if order < 0:
            raise ILCInputError(f"derivative order must be >= 0, got {order}")
        if self.piecewise is not None:
            time = self.time
            return np.column_stack([
                piece.derivative(order)(time) if order else piece(time)
                for piece in self.piecewise])
        stored = (self.position, self.velocity, self.acceleration, self.jerk)
        if order < len(stored) and stored[order] is not None:
            return stored[order]
        raise ILCInputError(
            f"derivative of order {order} is not available: this reference has no analytic pieces")

    def index_at(self, time: float) -> int:
        """Index of the sample at or just before ``time``, held at both ends."""
        index = int(math.floor(float(time) / self.sample_period + _GRID_TOLERANCE))
        return min(max(index, 0), self.n_samples - 1)

    def at(self, time: float):
        """(position, velocity, acceleration) rows at ``time`` (sample-and-hold).

        Returns views into the stored arrays, so a 1 kHz control loop can call
        it every cycle without allocating; do not write into them.
        """
        index = self.index_at(time)
        return self.position[index], self.velocity[index], self.acceleration[index]


def _grid(duration: float, sample_period: float, name: str = "duration") -> np.ndarray:
    period = check_sample_period(sample_period)
    duration = float(duration)
    if not np.isfinite(duration) or duration <= 0.0:
        raise ILCInputError(f"{name} must be a positive number of seconds, got {duration!r}")
    if duration < period:
        raise ILCInputError(f"{name} {duration} s is shorter than the sample period {period} s")
    n_intervals = int(math.floor(duration / period + _GRID_TOLERANCE))
    return np.arange(n_intervals + 1) * period


def piecewise_polynomial_reference(joint_names: Sequence[str], sample_period: float,
                                   duration: float, pieces: Sequence[PPoly], unit: str = "rad",
                                   description: str = "") -> Reference:
    """Sample one scalar PPoly per joint (position vs time) on [0, duration]."""
    names = check_joint_names(joint_names)
    pieces = tuple(pieces)
    if len(pieces) != len(names):
        raise ILCInputError(f"pieces: got {len(pieces)} polynomial(s) for {len(names)} joint(s)")
    time = _grid(duration, sample_period)
    columns = [[piece(time)] + [piece.derivative(k)(time) for k in (1, 2, 3)] for piece in pieces]
    position, velocity, acceleration, jerk = (np.column_stack([c[k] for c in columns])
                                              for k in range(4))
    return Reference(names, sample_period, position, velocity, acceleration, jerk, unit=unit,
                     description=description, piecewise=pieces)


def _ppoly(breaks: Sequence[float], ascending_coefficients: Sequence[Sequence[float]]) -> PPoly:
    """PPoly from per-piece coefficients in ascending powers of the local time."""
    degree = max(len(c) for c in ascending_coefficients) - 1
    table = np.zeros((degree + 1, len(ascending_coefficients)))
    for piece, coefficients in enumerate(ascending_coefficients):
        for power, value in enumerate(coefficients):
            table[degree - power, piece] = value
    return PPoly(table, np.asarray(breaks, dtype=float))


def _positive(name: str, value, joint: Optional[str] = None) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        where = f" for joint {joint}" if joint else ""
        raise ILCInputError(f"{name}{where} must be positive and finite, got {value!r}")
    return value


def _per_joint(name: str, value, n_joints: int) -> np.ndarray:
    array = np.broadcast_to(np.asarray(value, dtype=float), (n_joints,)).copy() \
        if np.ndim(value) == 0 else np.asarray(value, dtype=float)
    if array.shape != (n_joints,):
        raise ILCInputError(f"{name}: expected one value per joint ({n_joints}), got shape "
                            f"{array.shape}")
    if not np.all(np.isfinite(array)):
        raise ILCInputError(f"{name}: non-finite value in {array.tolist()}")
    return array


def _trapezoid_stroke_time(travel: float, max_velocity: float, max_acceleration: float) -> float:
    distance = abs(travel)
    if distance * max_acceleration >= max_velocity ** 2:
        return distance / max_velocity + max_velocity / max_acceleration
    return 2.0 * math.sqrt(distance / max_acceleration)


def _trapezoid_pieces(t0: float, p0: float, travel: float, vmax: float, amax: float):
    """Breaks and ascending local coefficients of one trapezoidal stroke."""
    sign = 1.0 if travel >= 0 else -1.0
    distance = abs(travel)
    if distance == 0.0:
        return [t0], [], p0
    if distance * amax >= vmax ** 2:
        ramp, peak = vmax / amax, vmax
        cruise = distance / vmax - ramp
    else:  # triangular profile: never reaches the speed limit
        ramp = math.sqrt(distance / amax)
        peak, cruise = amax * ramp, 0.0
    ramp_distance = 0.5 * amax * ramp ** 2
    breaks, coefficients = [t0, t0 + ramp], [[p0, 0.0, sign * 0.5 * amax]]
    p1 = p0 + sign * ramp_distance
    if cruise > 0.0:
        breaks.append(breaks[-1] + cruise)
        coefficients.append([p1, sign * peak])
        p1 += sign * peak * cruise
    breaks.append(breaks[-1] + ramp)
    coefficients.append([p1, sign * peak, -sign * 0.5 * amax])
    return breaks, coefficients, p0 + travel


def back_and_forth_trapezoid(joint_names: Sequence[str], start, travel, max_velocity,
                             max_acceleration, sample_period: float, dwell: float = 0.0,
                             final_hold: float = 0.0, stroke_time: Optional[float] = None,
                             unit: str = "rad", description: str = "") -> Reference:
    """Forward trapezoidal-velocity stroke, dwell, the same stroke back, final hold.

    All joints start each stroke together. The stroke window is the slowest
    joint's stroke time (or ``stroke_time`` if longer); a faster joint waits at
    its end point for the rest of the window, so both return strokes start at
    the same instant. A joint whose travel is too short to reach
    ``max_velocity`` gets a triangular profile.
    """
    names = check_joint_names(joint_names)
    n = len(names)
    start = _per_joint("start", start, n)
    travel = _per_joint("travel", travel, n)
    vmax = _per_joint("max_velocity", max_velocity, n)
    amax = _per_joint("max_acceleration", max_acceleration, n)
    for i, name in enumerate(names):
        _positive("max_velocity", vmax[i], name)
        _positive("max_acceleration", amax[i], name)
    for label, value in (("dwell", dwell), ("final_hold", final_hold)):
        if not np.isfinite(value) or value < 0.0:
            raise ILCInputError(f"{label} must be a non-negative number of seconds, got {value!r}")
    window = max(_trapezoid_stroke_time(travel[i], vmax[i], amax[i]) for i in range(n))
    if stroke_time is not None:
        if not np.isfinite(stroke_time) or stroke_time < window - 1e-12:
            raise ILCInputError(
                f"stroke_time {stroke_time!r} s is shorter than the slowest joint's stroke "
                f"({window:.6g} s)")
        window = float(stroke_time)
    duration = 2.0 * window + dwell + final_hold
    pieces = []
    for i in range(n):
        breaks, coefficients = [], []
        for stroke_start, p_from, signed in ((0.0, start[i], travel[i]),
                                             (window + dwell, start[i] + travel[i], -travel[i])):
            b, c, p_to = _trapezoid_pieces(stroke_start, p_from, signed, vmax[i], amax[i])
            if breaks and b[0] > breaks[-1]:  # hold between strokes
                coefficients.append([p_from])
                breaks.append(b[0])
            breaks.extend(b if not breaks else b[1:])
            coefficients.extend(c)
        coefficients.append([start[i]])
        breaks.append(duration + 1.0)  # hold past the end so sampling never extrapolates
        pieces.append(_ppoly(breaks, coefficients))
    return piecewise_polynomial_reference(names, sample_period, duration, pieces, unit,
                                          description)


def deluca_1989_reference(sample_period: float = 400e-6, final_hold: float = 0.1,
                          dwell: float = 0.0) -> Reference:
    """The two-joint test trajectory of De Luca, Paesano & Ulivi 1989 (Fig. 5), in rad.

    Joints 2 and 3 each move from -80 deg to +80 deg (160 deg, symmetric about
    the upward stretched configuration q = 0) and back, with trapezoidal
    velocity: 50 deg/s top speed for both, 40 and 50 deg/s^2 ramps. A stroke
    then takes 160/50 + 50/40 = 4.45 s for joint 2 and 160/50 + 50/50 = 4.2 s
    for joint 3; the return starts at 4.45 s for both, so the motion ends at
    8.9 s, and a 0.1 s final hold makes the "about 9 s" total exactly 9 s
    (22,501 samples at 400 us).
    """
    deg = math.pi / 180.0
    return back_and_forth_trapezoid(
        ("joint2", "joint3"), start=-80.0 * deg, travel=160.0 * deg, max_velocity=50.0 * deg,
        max_acceleration=(40.0 * deg, 50.0 * deg), sample_period=sample_period, dwell=dwell,
        final_hold=final_hold, description="De Luca, Paesano, Ulivi 1989, Fig. 5")


_QUINTIC = (0.0, 0.0, 0.0, 10.0, -15.0, 6.0)  # 10 s^3 - 15 s^4 + 6 s^5


def _quintic_move(start: float, travel: float, move_time: float):
    """Ascending coefficients, in local time, of eq. (22) scaled to a move."""
    coefficients = [travel * c / move_time ** k for k, c in enumerate(_QUINTIC)]
    coefficients[0] = start
    return coefficients


def quintic_point_to_point(joint_names: Sequence[str], start, final, move_time: float,
                           duration: float, sample_period: float, unit: str = "rad",
                           description: str = "") -> Reference:
    """q(t) = q0 + (qf - q0)(10 s^3 - 15 s^4 + 6 s^5), s = t/tf, then hold until ``duration``.

    De Luca & Ulivi 1992 eq. (22): zero velocity and acceleration at both ends.
    """
    names = check_joint_names(joint_names)
    start = _per_joint("start", start, len(names))
    final = _per_joint("final", final, len(names))
    move_time = _positive("move_time", move_time)
    if duration < move_time:
        raise ILCInputError(f"duration {duration!r} s is shorter than move_time {move_time} s")
    pieces = []
    for q0, qf in zip(start, final):
        move = _quintic_move(q0, qf - q0, move_time)
        pieces.append(_ppoly([0.0, move_time, duration + 1.0], [move, [qf]]))
    return piecewise_polynomial_reference(names, sample_period, duration, pieces, unit,
                                          description)


def deluca_ulivi_1992_reference(sample_period: float = 0.0025, duration: float = 1.5) -> Reference:
    """Both links 0 -> 1 rad in tf = 1 s by eq. (22), held to 1.5 s (the paper's run)."""
    return quintic_point_to_point(("link1", "link2"), 0.0, 1.0, 1.0, duration, sample_period,
                                  description="De Luca & Ulivi 1992, eq. (22)")


def kavli_1992_reference(sample_period: float = 0.01, delay: float = 0.5,
                         final_hold: float = 0.0) -> Reference:
    """Kavli's polynomial test trajectory (Fig. 9), in resolver units.

    d(t) = -1500 + 204800 t^3 - 245760 t^4 + 78643.2 t^5 on [0, 1.25] s is
    eq. (22)'s quintic with 40000 units of travel over 1.25 s, so it ends at
    d(1.25) = -1500 + 400000 - 600000 + 240000 = 38500 at rest. After the
    ``delay`` the mirrored stroke d(2.5 + delay - t) brings it back to -1500;
    by the quintic's symmetry that is 38500 - 40000 s((t - 1.75)/1.25).
    """
    move_time, low, high = 1.25, -1500.0, 38500.0
    if not np.isfinite(delay) or delay < 0.0 or not np.isfinite(final_hold) or final_hold < 0.0:
        raise ILCInputError(f"delay and final_hold must be non-negative seconds, got {delay!r}, "
                            f"{final_hold!r}")
    back_start = move_time + delay
    duration = back_start + move_time + final_hold
    forward = _quintic_move(low, high - low, move_time)
    backward = _quintic_move(high, low - high, move_time)
    breaks = ([0.0, move_time] + ([back_start] if delay > 0 else [])
              + [back_start + move_time, duration + 1.0])
    coefficients = [forward] + ([[high]] if delay > 0 else []) + [backward, [low]]
    return piecewise_polynomial_reference(("axis1",), sample_period, duration,
                                          [_ppoly(breaks, coefficients)], unit="resolver units",
                                          description="Kavli 1992, Fig. 9")


def oh_1988_two_link_reference(sample_period: float = 0.001) -> Reference:
    """Oh, Bien & Suh 1988 eq. (28) on [0, 1] s, joints ('joint1', 'joint2'), rad.

    theta1 = -5/3 t^3 + 5/2 t^2 (0 -> 5/6), theta2 = 5/3 t^3 - 5/2 t^2 - 5/6 (-5/6 -> -5/3);
    zero velocity at both ends, acceleration +-5 rad/s^2 at t = 0.
    """
    first = _ppoly([0.0, 2.0], [[0.0, 0.0, 2.5, -5.0 / 3.0]])
    second = _ppoly([0.0, 2.0], [[-5.0 / 6.0, 0.0, -2.5, 5.0 / 3.0]])
    return piecewise_polynomial_reference(("joint1", "joint2"), sample_period, 1.0,
                                          [first, second],
                                          description="Oh, Bien, Suh 1988, eq. (28)")


def oh_1988_example1_reference(sample_period: float = 0.001) -> Reference:
    """Example 1's desired state (20): one 'joint' named 'x', position x1 = t^3 (4 - 3t).

    Its velocity is x2 = 12 t^2 (1 - t), as the paper's second state (x2 = dx1/dt).
    """
    piece = _ppoly([0.0, 2.0], [[0.0, 0.0, 0.0, 4.0, -3.0]])
    return piecewise_polynomial_reference(("x",), sample_period, 1.0, [piece], unit="state units",
                                          description="Oh, Bien, Suh 1988, Example 1, eq. (20)")


def scaled(reference: Reference, joint_names: Sequence[str], scale, offset,
           unit: Optional[str] = None) -> Reference:
    """offset + scale x ``reference``, one column per joint; a one-axis profile (Kavli's) drives
    every joint. Kavli's profile is in resolver units: the scale makes it radians on a robot."""
    names = tuple(joint_names)
    if reference.n_joints not in (1, len(names)):
        raise ILCInputError(f"a reference of {reference.n_joints} joints cannot drive "
                            f"{len(names)} joints {list(names)}")
    columns = np.zeros(len(names), dtype=int) if reference.n_joints == 1 else np.arange(len(names))
    scale, offset = np.asarray(scale, dtype=float), np.asarray(offset, dtype=float)
    return Reference(names, reference.sample_period,
                     offset + scale * reference.position[:, columns],
                     scale * reference.velocity[:, columns],
                     scale * reference.acceleration[:, columns], unit=unit or reference.unit,
                     description=f"{reference.description}, x {scale.tolist()} + "
                                 f"{offset.tolist()}")


def reference_from_samples(time, positions, joint_names: Sequence[str], sample_period: float,
                           boundary: str = "not-a-knot", unit: str = "rad",
                           description: str = "") -> Reference:
    """Resample a user's trajectory onto a fixed grid starting at its first time.

    Each joint is interpolated by a C2 cubic spline through the given points
    (scipy CubicSpline; ``boundary`` 'not-a-knot', 'clamped' for zero end
    velocity, or 'natural'); velocity, acceleration and jerk are the spline's
    analytic derivatives, so they are smooth and consistent with the position,
    but a spline through a coarsely sampled corner rings: give samples at
    least as dense as the features you want kept. The grid runs from the first
    time to the last whole period not after the last time.
    """
    names = check_joint_names(joint_names)
    time = np.asarray(time, dtype=float).ravel()
    positions = as_series("positions", positions, len(names), time.shape[0])
    if time.shape[0] < 2:
        raise ILCInputError("time: need at least two samples to build a reference")
    if not np.all(np.isfinite(time)):
        bad = int(np.argmax(~np.isfinite(time)))
        raise ILCInputError(f"time: non-finite value at sample {bad}")
    steps = np.diff(time)
    if np.any(steps <= 0.0):
        bad = int(np.argmax(steps <= 0.0)) + 1
        raise ILCInputError(f"time: not strictly increasing at sample {bad} ({time[bad - 1]} -> "
                            f"{time[bad]})")
    if boundary not in ("not-a-knot", "clamped", "natural"):
        raise ILCInputError("boundary must be 'not-a-knot', 'clamped' or 'natural', got "
                            f"{boundary!r}")
    local = time - time[0]
    pieces = tuple(_spline_ppoly(local, positions[:, j], boundary) for j in range(len(names)))
    return piecewise_polynomial_reference(names, sample_period, local[-1], pieces, unit,
                                          description or "resampled from samples (cubic spline)")


def _spline_ppoly(time: np.ndarray, values: np.ndarray, boundary: str) -> PPoly:
    spline = CubicSpline(time, values, bc_type=boundary)
    return PPoly(spline.c, spline.x)


def reference_from_csv(path, sample_period: float, joint_names: Optional[Sequence[str]] = None,
                       boundary: str = "not-a-knot", unit: str = "rad") -> Reference:
    """Read 'time, joint_a, joint_b, ...' (header row with names) and resample it.

    ``joint_names`` selects and orders columns by header name; by default all
    columns after the first are joints, in file order.
    """
    try:
        with open(path, "r", encoding="utf-8") as handle:
            header = [name.strip() for name in handle.readline().strip().split(",")]
            data = np.loadtxt(handle, delimiter=",", ndmin=2)
    except (OSError, ValueError) as error:
        raise ILCInputError(f"{path}: cannot read a numeric CSV with a header row "
                            f"({error})") from error
    if len(header) < 2 or data.shape[1] != len(header):
        raise ILCInputError(f"{path}: expected a header 'time, joint, ...' matching "
                            f"{data.shape[1]} columns")
    columns = header[1:]
    names = list(columns) if joint_names is None else list(joint_names)
    missing = [name for name in names if name not in columns]
    if missing:
        raise ILCInputError(f"{path}: no column for joint(s) {missing}; columns are {columns}")
    selected = data[:, [1 + columns.index(name) for name in names]]
    return reference_from_samples(data[:, 0], selected, names, sample_period, boundary, unit,
                                  description=f"from {path}")
