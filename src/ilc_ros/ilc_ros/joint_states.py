"""What the simulator and the controller send each step, without per-step message objects.

In lockstep both publish every step, up to several kHz, so states and commands are
serialized into buffers laid out once (``ilc_formats.joint_state_cdr``) and published as
bytes; the other side reads the bytes of a raw subscription. The same holds for the
std_msgs/Float64MultiArray of a ros2_control forward_command_controller (``Float64ArrayWriter``,
``read_float64_array``): XCDR1, a 4-byte encapsulation header, then the layout (uint32 count of
dimensions, each a string label, uint32 size and stride; uint32 data_offset), then the data
(uint32 count, aligned to 8, the doubles).
"""

from __future__ import annotations

import struct
from typing import Optional, Sequence, Tuple

import numpy as np
from sensor_msgs.msg import JointState

from ilc_formats.joint_state_cdr import CdrFormatError, JointStateLayout, JointStateWriter
from ilc_formats.stamps import split_seconds
from ilc_ros.messages import time_message

_ENCAPSULATION = 4
_STAMP = struct.Struct("<iI")  # builtin_interfaces/Time after the encapsulation


class JointStateEncoder:
    """Serialized joint states of the joints ``names`` (the order of the samples' arrays),
    published in ``order`` (default ``names``; any permutation of them), with or without the
    velocities (``publish_velocity``: a joint_state_broadcaster of joints without a velocity
    interface leaves the array empty)."""

    def __init__(self, names: Sequence[str], order: Optional[Sequence[str]] = None,
                 publish_velocity: bool = True):
        given = list(names)
        self.names = list(order) if order is not None else given
        if sorted(self.names) != sorted(given) or len(set(self.names)) != len(self.names):
            raise ValueError(f"joint_states order {self.names} is not a permutation of the "
                             f"joints {given}")
        self.publish_velocity = bool(publish_velocity)
        # None: the samples' own order, no indexing on the hot path
        self._index = (None if self.names == given
                       else np.array([given.index(name) for name in self.names]))
        n = len(self.names)
        self._writer = JointStateWriter(self.names, (n, n if publish_velocity else 0, n))

    def _arrays(self, sample):
        index = self._index
        arrays = ((sample.positions, sample.velocities, sample.efforts) if index is None else
                  (sample.positions[index], sample.velocities[index], sample.efforts[index]))
        return arrays if self.publish_velocity else (arrays[0], (), arrays[2])

    def encode(self, seconds: float, sample) -> bytes:
        """The state as bytes for ``Publisher.publish``."""
        sec, nanosec = split_seconds(seconds)
        return self._writer.write(sec, nanosec, *self._arrays(sample))

    def message(self, seconds: float, sample) -> JointState:
        """The state as a message object (for a service response), as published."""
        positions, velocities, efforts = self._arrays(sample)
        message = JointState(name=list(self.names), position=np.asarray(positions).tolist(),
                             velocity=np.asarray(velocities, dtype=float).tolist(),
                             effort=np.asarray(efforts).tolist())
        message.header.stamp = time_message(seconds)
        return message


class EffortCommandEncoder:
    """Serialized effort commands (a JointState with name + effort) for a controller's side."""

    def __init__(self, names: Sequence[str]):
        self._writer = JointStateWriter(list(names), (0, 0, len(names)))
        # The per-step path writes the stamp and the efforts in place (a third of
        # JointStateWriter.write's time, which handles any of the three arrays): same bytes.
        self._buffer = bytearray(self._writer.write(0, 0, (), (), np.zeros(len(names))))
        start = JointStateLayout(self._buffer).arrays[2][0]
        self._efforts = slice(start, start + 8 * len(names))
        self._size = 8 * len(names)

    def encode(self, stamp: Tuple[int, int], efforts: Sequence[float]) -> bytes:
        packed = np.asarray(efforts, dtype="<f8").tobytes()
        if len(packed) != self._size:  # a slice assignment would silently resize the message
            raise ValueError(f"expected {self._size // 8} efforts, got {len(packed) // 8}")
        buffer = self._buffer
        _STAMP.pack_into(buffer, _ENCAPSULATION, stamp[0], stamp[1])
        buffer[self._efforts] = packed
        return bytes(buffer)


class Float64ArrayWriter:
    """Serialized std_msgs/Float64MultiArray of ``size`` values and an empty layout (what
    ros2_control's forward_command_controller takes: it reads ``data`` alone)."""

    def __init__(self, size: int):
        self.size = int(size)
        # header, no dimensions, data_offset 0, the count, padding to 8, the doubles
        self._buffer = bytearray(b"\x00\x01\x00\x00" + struct.pack("<III", 0, 0, self.size)
                                 + bytes(4 + 8 * self.size))
        self._data = slice(_ENCAPSULATION + 16, _ENCAPSULATION + 16 + 8 * self.size)

    def write(self, values: Sequence[float]) -> bytes:
        packed = np.asarray(values, dtype="<f8").tobytes()
        if len(packed) != 8 * self.size:  # a slice assignment would silently resize the message
            raise ValueError(f"expected {self.size} values, got {len(packed) // 8}")
        self._buffer[self._data] = packed
        return bytes(self._buffer)


def read_float64_array(data: bytes) -> Tuple[float, ...]:
    """The ``data`` of a serialized std_msgs/Float64MultiArray (its layout skipped, as
    ros2_control's forward_command_controller ignores it); CdrFormatError for other bytes."""
    if len(data) < _ENCAPSULATION + 12:
        raise CdrFormatError(f"{len(data)} bytes is too short for a Float64MultiArray")
    kind = bytes(data[:2])
    if kind == b"\x00\x01":
        endian = "<"
    elif kind == b"\x00\x00":
        endian = ">"
    else:
        raise CdrFormatError(f"unknown CDR encapsulation {kind.hex()}")
    unsigned = struct.Struct(endian + "I").unpack_from

    def aligned(offset: int, size: int) -> int:
        return offset + (-(offset - _ENCAPSULATION) % size)

    try:
        offset = _ENCAPSULATION
        dimensions = unsigned(data, offset)[0]
        offset += 4
        for _ in range(dimensions):
            offset = aligned(offset, 4)
            offset += 4 + unsigned(data, offset)[0]  # label
            offset = aligned(offset, 4) + 8          # size, stride
        offset = aligned(offset, 4) + 4              # data_offset
        offset = aligned(offset, 4)
        count = unsigned(data, offset)[0]
        offset += 4
        if count:
            offset = aligned(offset, 8)
        if offset + 8 * count > len(data):
            raise CdrFormatError(f"{len(data)} bytes end inside a Float64MultiArray of {count} "
                                 "values")
        return struct.unpack_from(f"{endian}{count}d", data, offset)
    except struct.error:
        raise CdrFormatError(f"{len(data)} bytes end inside a Float64MultiArray") from None
