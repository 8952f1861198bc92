"""The joint states the trial runner reads, in one form for both hardware ports
(hardware_port.py): a serialized message from joint_states, or a direct port's reading. No rclpy
here."""

from __future__ import annotations

from typing import NamedTuple, Optional, Sequence, Tuple

from ilc_core.trial_bag import TrialRecording
from ilc_formats.joint_state_cdr import JointStateReader
from ilc_formats.stamps import NANOSECONDS

from .hardware_port import JointReading, StateLog


class StateSample(NamedTuple):
    """A joint state as the runner reads it: from a message on joint_states (``raw`` its bytes,
    recorded as received) or from a direct hardware port (``reading``, recorded as arrays)."""

    stamp_ns: int
    stamp: Tuple[int, int]        # (sec, nanosec)
    names: Sequence[str]
    positions: Sequence[float]
    velocities: Sequence[float]
    raw: Optional[bytes]
    reading: Optional[JointReading]


def sample_of_message(reader: JointStateReader, data: bytes) -> StateSample:
    """The state of a serialized sensor_msgs/JointState."""
    (sec, nanosec), names, (positions, velocities, _) = reader.read(data, fields=(0, 1))
    return StateSample(sec * NANOSECONDS + nanosec, (sec, nanosec), names, positions, velocities,
                       data, None)


def sample_of_reading(reading: JointReading) -> StateSample:
    """The state a direct hardware port read."""
    stamp_ns = reading.stamp_ns
    return StateSample(stamp_ns, divmod(stamp_ns, NANOSECONDS), reading.names, reading.positions,
                       reading.velocities, None, reading)


def with_logged_states(recording: TrialRecording, log: Optional[StateLog]) -> TrialRecording:
    """``recording`` with a direct port's states (``log``) as its joint_states, serialized as the
    robot publishes them, when it has no raw messages of its own."""
    if (log is not None and recording.joint_states_raw is None
            and log.count == recording.n_recorded):
        recording.joint_states_raw = log.serialized()
    return recording
