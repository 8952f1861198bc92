"""What the simulator and the controller send and read each step, without per-step message objects.

In lockstep both publish every step, up to several kHz, so states, commands and /clock are
serialized into buffers laid out once (see joint_state_cdr) and published as bytes; the other
side reads the bytes of a raw subscription.
"""

from __future__ import annotations

import struct
from typing import Sequence, Tuple

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from ilc_learner.joint_state_cdr import JointStateWriter
from ilc_learner.memory_message import split_seconds

_CLOCK = struct.Struct("<4siI")  # encapsulation, then rosgraph_msgs/Clock = builtin_interfaces/Time
_LITTLE_ENDIAN_CDR = b"\x00\x01\x00\x00"


def time_message(seconds: float) -> Time:
    sec, nanosec = split_seconds(seconds)
    return Time(sec=sec, nanosec=nanosec)


def stamp_to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces/Time or of a (sec, nanosec) pair."""
    if isinstance(stamp, tuple):
        return stamp[0] + stamp[1] * 1e-9
    return stamp.sec + stamp.nanosec * 1e-9


def serialized_clock(seconds: float) -> bytes:
    """A serialized rosgraph_msgs/Clock."""
    return _CLOCK.pack(_LITTLE_ENDIAN_CDR, *split_seconds(seconds))


class JointStateEncoder:
    """Serialized joint states for the joints in ``names`` order."""

    def __init__(self, names: Sequence[str]):
        self.names = list(names)
        self._writer = JointStateWriter(self.names)

    def encode(self, seconds: float, sample) -> bytes:
        """The state as bytes for ``Publisher.publish``."""
        sec, nanosec = split_seconds(seconds)
        return self._writer.write(sec, nanosec, sample.positions, sample.velocities, sample.efforts)

    def message(self, seconds: float, sample) -> JointState:
        """The state as a message object (for a service response)."""
        message = JointState(name=list(self.names), position=sample.positions.tolist(),
                             velocity=sample.velocities.tolist(), effort=sample.efforts.tolist())
        message.header.stamp = time_message(seconds)
        return message


class EffortCommandEncoder:
    """Serialized effort commands (a JointState with name + effort) for a controller's side."""

    def __init__(self, names: Sequence[str]):
        self._writer = JointStateWriter(list(names), (0, 0, len(names)))

    def encode(self, stamp: Tuple[int, int], efforts: Sequence[float]) -> bytes:
        return self._writer.write(stamp[0], stamp[1], (), (), efforts)
