"""The motor torque commands an ``ArmSimulator`` holds between steps.

A command holds until replaced or until older than the command timeout (simulation time since
its stamp), then drops to zero; what acts is then saturated at the effort limit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, Optional, Sequence, Tuple

import numpy as np

from .errors import SimulatorInputError
from .joint_layout import JointLayout

_KEPT_NAME_TUPLES = 64  # a controller sends the same names every time: a few tuples suffice


class EffortCommands:
    """The latest command of each actuated joint (actuated order), with its stamp."""

    def __init__(self, joints: JointLayout, effort_limits: np.ndarray, timeout: float):
        self._joints = joints
        self._names = joints.actuated_joint_names
        self._limits = effort_limits
        self._negative_limits = -effort_limits
        self._timeout = timeout
        # Name tuples validated before, and their indices: the per-step path skips the checks.
        self._indices_by_names: Dict[Tuple[str, ...], np.ndarray] = {}
        self.clear()

    def clear(self) -> None:
        """No command: every joint at zero, never commanded."""
        size = len(self._names)
        self._values = np.zeros(size)
        self._stamps = np.full(size, -math.inf)
        self._ever = np.zeros(size, dtype=bool)

    def acting(self, now: float) -> Tuple[np.ndarray, Tuple[str, ...], Tuple[str, ...]]:
        """The torque that acts from ``now`` on, and the joints saturated and timed out."""
        stale = (now - self._stamps) > self._timeout * (1.0 + 1e-9) + 1e-12
        # The per-step fast path: name tuples only when there is something to name, and
        # count_nonzero because ndarray.any() costs microseconds on tiny arrays.
        any_stale = np.count_nonzero(stale)
        commanded = np.where(stale, 0.0, self._values) if any_stale else self._values
        applied = np.minimum(np.maximum(commanded, self._negative_limits), self._limits)
        saturated = (tuple(name for name, c, a in zip(self._names, commanded, applied) if c != a)
                     if np.count_nonzero(commanded != applied) else ())
        timed_out = (tuple(name for name, s, seen in zip(self._names, stale, self._ever)
                           if s and seen)
                     if any_stale and np.count_nonzero(stale & self._ever) else ())
        return applied, saturated, timed_out

    def set_by_name(self, names: Sequence[str], efforts: Sequence[float],
                    stamp: Optional[float], now: float) -> None:
        """Hold ``efforts`` (N m) for the joints ``names`` from ``stamp`` (None: ``now``) on.

        Raises SimulatorInputError, applying nothing, on unknown names or non-finite values.
        """
        try:
            indices = self._indices_by_names.get(names if isinstance(names, tuple)
                                                 else tuple(names))
        except TypeError:  # unhashable names: the full checks below say what is wrong
            indices = None
        if indices is not None and self._set_known_names(indices, efforts, stamp, now):
            return
        names = [str(name) for name in names]
        try:
            values = [float(value) for value in efforts]
        except (TypeError, ValueError) as error:
            raise SimulatorInputError(f"efforts must be numbers: {error}") from None
        if len(names) != len(values):
            raise SimulatorInputError(f"effort command has {len(names)} names but "
                                      f"{len(values)} values")
        if len(set(names)) != len(names):
            raise SimulatorInputError(f"effort command names a joint twice: {names}")
        unknown = [name for name in names if name not in self._names]
        if unknown:
            passive = [name for name in unknown if name in self._joints.joint_names]
            hint = (f" ({passive} are passive link joints of elastic transmissions: command "
                    f"{list(self._joints.motor_joint_names)})" if passive else "")
            raise SimulatorInputError(f"effort command for unknown joint(s) {unknown}{hint}; "
                                      f"actuated joints are {list(self._names)}")
        bad = [(name, value) for name, value in zip(names, values) if not math.isfinite(value)]
        if bad:
            raise SimulatorInputError(f"effort command has non-finite value(s) {bad}; "
                                      "nothing applied")
        if stamp is None:
            stamp = now
        elif not math.isfinite(float(stamp)):
            raise SimulatorInputError(f"effort command stamp must be a finite time, got {stamp!r}")
        for name, value in zip(names, values):
            i = self._names.index(name)
            self._values[i] = value
            self._stamps[i] = float(stamp)
            self._ever[i] = True
        if len(self._indices_by_names) < _KEPT_NAME_TUPLES:
            self._indices_by_names[tuple(names)] = np.array([self._names.index(name)
                                                             for name in names], dtype=int)

    def _set_known_names(self, indices: np.ndarray, efforts: Sequence[float],
                         stamp: Optional[float], now: float) -> bool:
        """The per-step path for names validated before; False: let the full checks name the
        problem."""
        try:
            values = [float(value) for value in efforts]
        except (TypeError, ValueError):
            return False
        if len(values) != len(indices) or not all(map(math.isfinite, values)):
            return False
        if stamp is None:
            stamp = now
        elif not math.isfinite(stamp):
            return False
        self._values[indices] = values
        self._stamps[indices] = stamp
        self._ever[indices] = True
        return True


def forward_command_efforts(data: Sequence[float], joints: Sequence[str]) -> Sequence[float]:
    """The ``data`` of a forward_command_controller's Float64MultiArray, one effort per joint of
    ``joints`` (its ``joints`` parameter, in that order): SimulatorInputError, applying nothing,
    when it holds another number of values (as ros2_control's controller refuses it). Values that
    are not finite are refused by ``EffortCommands.set_by_name``."""
    if len(data) != len(joints):
        raise SimulatorInputError(f"forward command has {len(data)} values for the "
                                  f"{len(joints)} joints {list(joints)} (command.joints); "
                                  "nothing applied")
    return data


FUTURE_STAMP_TOLERANCE = 1e-6  # s: header stamps are rounded to ns


@dataclasses.dataclass(frozen=True)
class CommandTime:
    """When a command counts as sent: ``sent`` in simulation time, None = on arrival; and, for a
    stamp ahead of simulation time, the warning to log (the command is then taken as sent now)."""

    sent: Optional[float]
    future_warning: str = ""


def command_time(header_stamp_seconds: float, *, lockstep: bool, clock_offset: float,
                 simulation_time: float) -> CommandTime:
    """Simulation time an effort command counts as sent at.

    Lockstep: the header stamp, so a command computed from an old state goes stale as it would
    on a real bus; unstamped (0) or future stamps (a controller not on /clock) count as arrival.
    Realtime: always arrival, so the timeout is a watchdog on commands that stop coming."""
    if not lockstep or header_stamp_seconds == 0.0:
        return CommandTime(None)
    stamp = header_stamp_seconds - clock_offset
    if stamp > simulation_time + FUTURE_STAMP_TOLERANCE:
        return CommandTime(None, f"effort command stamped {header_stamp_seconds:.6f} s, ahead of "
                                 f"simulation time {clock_offset + simulation_time:.6f} s (is the "
                                 "controller on /clock, use_sim_time?): taken as sent now")
    return CommandTime(stamp)
