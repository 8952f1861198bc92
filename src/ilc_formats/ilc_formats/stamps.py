"""Time stamps: seconds <-> builtin_interfaces/Time (sec, nanosec), and a serialized Clock.

One rounding rule for the whole workspace: a float's own representation error never shows
as 1 ns, so a stamp written from ``n * sample_period`` reads back as that sample.
"""

from __future__ import annotations

import struct
from typing import Tuple

NANOSECONDS = 1_000_000_000

# encapsulation, then rosgraph_msgs/Clock = builtin_interfaces/Time
_CLOCK = struct.Struct("<4siI")
_LITTLE_ENDIAN_CDR = b"\x00\x01\x00\x00"


def split_seconds(seconds: float) -> Tuple[int, int]:
    """(sec, nanosec), the nanoseconds rounded."""
    sec, nanosec = divmod(round(float(seconds) * NANOSECONDS), NANOSECONDS)
    return int(sec), int(nanosec)


def split_nanoseconds(nanoseconds: int) -> Tuple[int, int]:
    """(sec, nanosec) of an integer count of nanoseconds."""
    sec, nanosec = divmod(int(nanoseconds), NANOSECONDS)
    return int(sec), int(nanosec)


def to_nanoseconds(sec: int, nanosec: int) -> int:
    return int(sec) * NANOSECONDS + int(nanosec)


def stamp_to_seconds(stamp) -> float:
    """Seconds of a builtin_interfaces/Time or Duration (any library's), or of a (sec, nanosec)
    pair."""
    if isinstance(stamp, tuple):
        return stamp[0] + stamp[1] * 1e-9
    return stamp.sec + stamp.nanosec * 1e-9


def serialized_clock(seconds: float) -> bytes:
    """A serialized rosgraph_msgs/Clock, for ``Publisher.publish(bytes)``."""
    return _CLOCK.pack(_LITTLE_ENDIAN_CDR, *split_seconds(seconds))
