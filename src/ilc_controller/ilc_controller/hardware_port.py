"""Where the controller's joint states come from and its commands go (``hardware.port``). No
rclpy here.

* ``topics``: joint_states in, effort_commands (or a forward_command_controller's
  Float64MultiArray) out, over DDS: any robot, in its own process or not. In lockstep the robot
  steps when a command arrives, and the next state arrives as a message.
* ``direct``: the robot lives in the same process and is handed to the controller as a
  :class:`HardwarePort` by the executable that composes the two (ilc_bringup's
  sim_and_controller), as a ros2_control controller manager shares one update loop with its
  hardware components: read the state, compute the command, write it, step. No message passes
  between the two (direct_drive.py runs the loop on the executor's thread); the robot still
  publishes joint_states for observers, at its own rate. A controller started alone has no such
  robot: ``direct`` there is refused at start-up.

The lockstep contract keeps its meaning: one command per state, stamped with that state's
stamp, and the robot steps once per command. The trial's bag holds the same joint_states bytes
as over topics: the states the loop read are kept (:class:`StateLog`) and serialized
in bulk when the trial ends (``ilc_formats.joint_state_cdr.serialize_joint_states``), the same
layout the robot publishes.
"""

from __future__ import annotations

import enum
from typing import List, Protocol, Sequence

import numpy as np

from ilc_formats.hardware_reading import JointReading, ResetOutcome
from ilc_formats.joint_state_cdr import serialize_joint_states
from ilc_formats.parameter_files import ParameterError


class HardwarePortKind(enum.StrEnum):
    """``hardware.port``: compares equal to its value."""

    TOPICS = "topics"
    DIRECT = "direct"


HARDWARE_PORTS = tuple(kind.value for kind in HardwarePortKind)


class HardwarePort(Protocol):
    """A robot in the controller's process, driven by the controller's loop (direct_drive.py).
    sim_bridge's DirectPort satisfies it structurally (the node packages never import each other).
    Every call is made on the executor's thread."""

    def read_state(self) -> JointReading:
        """The state after the last step (or reset): a snapshot, whose arrays the port does not
        change afterwards (the trial's StateLog keeps them until its bag is made)."""

    def write_command(self, stamp_ns: int, names: Sequence[str], efforts: np.ndarray) -> None:
        """The efforts of ``names`` from now on, answering the state stamped ``stamp_ns`` (the
        robot measures the command's age from it, as from an effort command's stamp)."""

    def step(self) -> None:
        """Advance one control period with the efforts written (publishing to observers what is
        due)."""

    def can_step(self) -> bool:
        """False while the robot is paused (~/pause): the loop waits, its command kept."""

    def reset(self, names: Sequence[str], positions: Sequence[float]) -> ResetOutcome:
        """Reset ``names`` to ``positions`` exactly, as the robot's ~/reset service does."""


def hardware_port_kind(value: str, composed: bool, source: str) -> HardwarePortKind:
    """The port in force for ``hardware.port`` = ``value`` ('' = the default: direct when the
    executable handed the controller a robot, else topics); ParameterError for direct without
    one."""
    if not value:
        return HardwarePortKind.DIRECT if composed else HardwarePortKind.TOPICS
    if value not in HARDWARE_PORTS:
        raise ParameterError(f"{source}: parameter 'hardware.port' must be one of "
                             f"{list(HARDWARE_PORTS)}, got {value!r}")
    kind = HardwarePortKind(value)
    if kind is HardwarePortKind.DIRECT and not composed:
        raise ParameterError(
            f"{source}: parameter 'hardware.port' is direct, but this controller has no robot in "
            "its process to drive: direct needs the composed executable (ilc_bringup "
            "sim_and_controller, which hands it the simulator, in lockstep with effort "
            "commands); use hardware.port topics")
    return kind


DIRECT_SIGNALS_RATE = 100.0  # Hz: the per-step signals' default over the direct port


def signals_rate(given, kind: HardwarePortKind) -> float:
    """trial.signals_publish_rate in force (Hz, 0: every sample): ``given``, else every sample
    over the topics (as the robot's joint_states) and DIRECT_SIGNALS_RATE over the direct port
    (as the simulator's joint_states.publish_rate)."""
    if given is not None:
        return float(given)
    return DIRECT_SIGNALS_RATE if kind is HardwarePortKind.DIRECT else 0.0


def samples_between(rate: float, sample_period: float) -> int:
    """Samples from one publication to the next at ``rate`` Hz (0: every sample)."""
    return 1 if rate <= 0.0 else max(1, int(round(1.0 / (rate * sample_period))))


class StateLog:
    """The states of a trial's samples, for its bag's joint_states topic: row n is the state of
    sample n, as the robot published it. Each reading's stamp and arrays are appended to lists
    (writing them into rows of arrays cost the loop some 4 % of a no-ROS trial; keeping the
    readings themselves, tuples, would grow what the garbage collector traverses), and stacked
    into arrays once, when the trial's bag is made: a port's readings are snapshots
    (read_state)."""

    def __init__(self, n_samples: int, first: JointReading):
        self.names = list(first.names)
        self._has_velocities = np.asarray(first.velocities).size > 0
        self._stamps_ns: List[int] = []
        self._positions: list = []
        self._velocities: list = []
        self._efforts: list = []

    def append(self, reading: JointReading) -> None:
        self._stamps_ns.append(reading.stamp_ns)
        self._positions.append(reading.positions)
        self._velocities.append(reading.velocities)
        self._efforts.append(reading.efforts)

    @property
    def count(self) -> int:
        return len(self._stamps_ns)

    def serialized(self) -> List[bytes]:
        """The states as serialized sensor_msgs/JointState, byte for byte what the robot
        publishes."""
        velocities = (np.array(self._velocities, dtype=float) if self._has_velocities
                      else None)
        return serialize_joint_states(self.names, np.array(self._stamps_ns, dtype=np.int64),
                                      np.array(self._positions, dtype=float), velocities,
                                      np.array(self._efforts, dtype=float))
