"""What the simulator and the controller send each step, without per-step message objects.

In lockstep both publish every step, up to several kHz, so states and commands are
serialized into buffers laid out once (``ilc_formats.joint_state_cdr``) and published as
bytes; the other side reads the bytes of a raw subscription.
"""

from __future__ import annotations

from typing import Sequence, Tuple

from sensor_msgs.msg import JointState

from ilc_formats.joint_state_cdr import JointStateWriter
from ilc_formats.stamps import split_seconds
from ilc_ros.messages import time_message


class JointStateEncoder:
    """Serialized joint states for the joints in ``names`` order."""

    def __init__(self, names: Sequence[str]):
        self.names = list(names)
        self._writer = JointStateWriter(self.names)

    def encode(self, seconds: float, sample) -> bytes:
        """The state as bytes for ``Publisher.publish``."""
        sec, nanosec = split_seconds(seconds)
        return self._writer.write(sec, nanosec, sample.positions, sample.velocities,
                                  sample.efforts)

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
