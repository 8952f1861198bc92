"""sensor_msgs/JointState as serialized CDR, for the lockstep hot path.

rclpy turns every received message into Python objects (a JointState, its Header, its Time: about
11 us) and every published one back (about 4 us); a lockstep loop pays both on each side of every
step. Publishing serialized bytes (``Publisher.publish(bytes)``) and subscribing with ``raw=True``
skips that: the publisher patches the stamp and three float arrays into a buffer laid out once,
and the subscriber reads names and efforts straight out of the bytes.

Layout (XCDR1, as rmw_fastrtps writes it): a 4-byte encapsulation header (0x00 0x01 = little
endian, 0x00 0x00 = big endian), then, aligned relative to the byte after it:
  int32 sec, uint32 nanosec, string frame_id, string[] name, float64[] position, velocity, effort;
a string is a uint32 length counting the terminating NUL, then the bytes; a sequence a uint32
count, then its elements, each aligned to its own size.
"""

from __future__ import annotations

import struct
from typing import List, Sequence, Tuple

import numpy as np

_ENCAPSULATION = 4
_LITTLE_ENDIAN = b"\x00\x01"
_BIG_ENDIAN = b"\x00\x00"


class CdrFormatError(ValueError):
    """Bytes that are not a serialized JointState."""


def _align(offset: int, size: int) -> int:
    return offset + (-(offset - _ENCAPSULATION) % size)


class JointStateLayout:
    """Where the fields of one serialized JointState are (offsets from the start of the bytes)."""

    def __init__(self, data: bytes):
        if len(data) < _ENCAPSULATION + 16:
            raise CdrFormatError(f"{len(data)} bytes is too short for a JointState")
        kind = bytes(data[:2])
        if kind == _LITTLE_ENDIAN:
            self.endian = "<"
        elif kind == _BIG_ENDIAN:
            self.endian = ">"
        else:
            raise CdrFormatError(f"unknown CDR encapsulation {kind.hex()}")
        unpack = struct.Struct(self.endian + "I").unpack_from
        try:
            offset = _ENCAPSULATION + 8  # stamp
            offset += 4 + unpack(data, offset)[0]  # frame_id
            offset = _align(offset, 4)
            self.names_start = offset
            count = unpack(data, offset)[0]
            offset += 4
            self.name_count = count
            for _ in range(count):
                offset = _align(offset, 4)
                offset += 4 + unpack(data, offset)[0]
            self.names_end = offset
            self.arrays: List[Tuple[int, int]] = []  # (offset of the first double, count)
            self.count_offsets: List[int] = []
            for _ in range(3):
                offset = _align(offset, 4)
                self.count_offsets.append(offset)
                count = unpack(data, offset)[0]
                offset += 4
                if count:
                    offset = _align(offset, 8)
                self.arrays.append((offset, count))
                offset += 8 * count
        except struct.error:
            raise CdrFormatError(f"{len(data)} bytes end inside a JointState") from None
        if offset > len(data):
            raise CdrFormatError(f"{len(data)} bytes end inside a JointState (needs {offset})")
        self.end = offset  # one past the last byte of the message proper

    def names(self, data: bytes) -> List[str]:
        unpack = struct.Struct(self.endian + "I").unpack_from
        names, offset = [], self.names_start + 4
        for _ in range(self.name_count):
            offset = _align(offset, 4)
            length = unpack(data, offset)[0]
            try:
                names.append(bytes(data[offset + 4:offset + 3 + length]).decode())
            except UnicodeDecodeError:
                raise CdrFormatError(f"joint name {len(names)} is not UTF-8") from None
            offset += 4 + length
        return names


def read_stamp(data: bytes) -> Tuple[int, int]:
    """(sec, nanosec) of a serialized message whose first field is a std_msgs/Header."""
    return struct.unpack_from("<iI" if bytes(data[:2]) == _LITTLE_ENDIAN else ">iI", data,
                              _ENCAPSULATION)


class JointStateReader:
    """Reads stamp, names and arrays from serialized JointStates.

    A controller sends the same names (and array sizes) every time, so the layout and the decoded
    names are kept for as long as the bytes that determine them are the same.
    """

    def __init__(self):
        self._cached = (None,)
        self._layout = None
        self._names: List[str] = []

    def _key(self, data: bytes, layout: JointStateLayout):
        """The bytes that fix the layout: encapsulation, frame_id length, names, the three
        counts."""
        return (len(data), data[:2], data[_ENCAPSULATION + 8:_ENCAPSULATION + 12],
                data[layout.names_start:layout.names_end],
                *(data[offset:offset + 4] for offset in layout.count_offsets))

    def _layout_of(self, data: bytes) -> JointStateLayout:
        layout = self._layout
        if (layout is not None and len(data) == self._cached[0]
                and self._key(data, layout) == self._cached):
            return layout
        layout = JointStateLayout(data)
        self._layout, self._names, self._cached = (layout, layout.names(data),
                                                   self._key(data, layout))
        return layout

    def read(self, data: bytes, fields: Sequence[int] = (0, 1, 2)):
        """(stamp (sec, nanosec), names, [position, velocity, effort] as tuples; None where not
        in fields)."""
        layout = self._layout_of(data)
        arrays = [struct.unpack_from(f"{layout.endian}{count}d", data, offset)
                  if index in fields else None
                  for index, (offset, count) in enumerate(layout.arrays)]
        return read_stamp(data), self._names, arrays


def _pad(buffer: bytearray, size: int) -> None:
    buffer += bytes(-(len(buffer) - _ENCAPSULATION) % size)


def serialized_template(names: Sequence[str], sizes: Tuple[int, int, int],
                        frame_id: str = "") -> bytes:
    """A little-endian serialized JointState with zero stamp and zero arrays, padding zeroed
    (FastCDR leaves padding as it was in memory, so its bytes vary; these do not)."""
    buffer = bytearray(_LITTLE_ENDIAN + b"\x00\x00")
    buffer += struct.pack("<iI", 0, 0)
    encoded = frame_id.encode() + b"\x00"
    buffer += struct.pack("<I", len(encoded)) + encoded
    _pad(buffer, 4)
    buffer += struct.pack("<I", len(names))
    for name in names:
        _pad(buffer, 4)
        encoded = name.encode() + b"\x00"
        buffer += struct.pack("<I", len(encoded)) + encoded
    for count in sizes:
        _pad(buffer, 4)
        buffer += struct.pack("<I", count)
        if count:
            _pad(buffer, 8)
        buffer += bytes(8 * count)
    return bytes(buffer)


class JointStateWriter:
    """Serialized JointStates with fixed names: set the stamp and the arrays, get bytes to
    publish."""

    def __init__(self, names: Sequence[str], sizes: Tuple[int, int, int] = None):
        self.sizes = tuple(sizes or (len(names),) * 3)
        self._buffer = bytearray(serialized_template(names, self.sizes))
        self._slices = [(slice(offset, offset + 8 * count), 8 * count)
                        for offset, count in JointStateLayout(self._buffer).arrays]
        self._stamp = struct.Struct("<iI")

    def write(self, sec: int, nanosec: int, *arrays: np.ndarray) -> bytes:
        """Bytes of the JointState with this stamp and (position, velocity, effort), in that
        order."""
        buffer = self._buffer
        self._stamp.pack_into(buffer, _ENCAPSULATION, sec, nanosec)
        for (where, size), values in zip(self._slices, arrays):
            packed = np.asarray(values, dtype="<f8").tobytes()
            if len(packed) != size:  # a slice assignment would silently resize the message
                raise ValueError(f"expected {size // 8} values, got {len(packed) // 8}")
            buffer[where] = packed
        return bytes(buffer)


def joint_state_table(names: Sequence[str], stamps_ns, position=None, velocity=None,
                      effort=None) -> np.ndarray:
    """Many serialized JointStates with the same names, one per stamp (a whole trial for a bag),
    as one (n, size) uint8 table: row i is message i.

    Every message has the same layout, so the stamps and values of all samples are written into
    one byte table built from ``serialized_template``: about a hundred times faster than
    serializing message objects one by one (and the bulk bag writer takes the table as it is).
    ``position``/``velocity``/``effort``: arrays of shape (n, joints), or None for an empty field.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)
    n = stamps.size
    arrays = [np.zeros((n, 0)) if values is None
              else np.asarray(values, dtype="<f8").reshape(n, -1)
              for values in (position, velocity, effort)]
    template = serialized_template(names, tuple(values.shape[1] for values in arrays))
    table = np.tile(np.frombuffer(template, dtype=np.uint8), (n, 1))
    sec, nanosec = np.divmod(stamps, 1_000_000_000)
    table[:, _ENCAPSULATION:_ENCAPSULATION + 4] = sec.astype("<i4").view(np.uint8).reshape(n, 4)
    table[:, _ENCAPSULATION + 4:_ENCAPSULATION + 8] = (
        nanosec.astype("<u4").view(np.uint8).reshape(n, 4))
    for (offset, count), values in zip(JointStateLayout(template).arrays, arrays):
        table[:, offset:offset + 8 * count] = (
            np.ascontiguousarray(values).view(np.uint8).reshape(n, -1))
    return table


def serialize_joint_states(names: Sequence[str], stamps_ns, position=None, velocity=None,
                           effort=None) -> List[bytes]:
    """The rows of :func:`joint_state_table`, one bytes object a message."""
    return [row.tobytes() for row in joint_state_table(names, stamps_ns, position, velocity,
                                                       effort)]
