"""Conversions between the core's values and rclpy's ilc_msgs messages.

Kept out of ``ilc_learner.core`` so the engine never needs the ROS message
packages; the packing itself is ``memory_message`` (shared with the bags).
"""

from __future__ import annotations

from typing import Optional, Sequence

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import KeyValue
from ilc_msgs.msg import FeedforwardMemory, MemoryProvenance
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

from ilc_learner.core.trial import Memory
from ilc_learner.memory_message import (INJECTION_CODES, NANOSECONDS, build_memory_message,
                                        memory_from_message, split_seconds)

# rclpy's classes by the type names rosbags' type store uses
MESSAGE_TYPES = {
    "ilc_msgs/msg/FeedforwardMemory": FeedforwardMemory, "ilc_msgs/msg/MemoryProvenance": MemoryProvenance,
    "std_msgs/msg/Header": Header, "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "std_msgs/msg/MultiArrayLayout": MultiArrayLayout, "std_msgs/msg/MultiArrayDimension": MultiArrayDimension,
    "diagnostic_msgs/msg/KeyValue": KeyValue, "builtin_interfaces/msg/Time": Time,
    "builtin_interfaces/msg/Duration": Duration,
}
assert INJECTION_CODES == {"effort": FeedforwardMemory.INJECTION_EFFORT,
                           "position_reference": FeedforwardMemory.INJECTION_POSITION_REFERENCE}


def duration_from_seconds(seconds: float) -> Duration:
    sec, nanosec = split_seconds(seconds)
    return Duration(sec=sec, nanosec=nanosec)


def seconds_from_duration(duration: Duration) -> float:
    return duration.sec + duration.nanosec / NANOSECONDS


def memory_to_msg(memory: Memory, stamp=None) -> FeedforwardMemory:
    """Pack a Memory into a FeedforwardMemory (joint-major Float64MultiArray)."""
    return build_memory_message(memory, MESSAGE_TYPES, (0, 0) if stamp is None else (stamp.sec, stamp.nanosec))


def memory_from_msg(msg: FeedforwardMemory, joint_order: Optional[Sequence[str]] = None) -> Memory:
    """Unpack a FeedforwardMemory, optionally re-ordered to ``joint_order`` by name
    (ILCInputError for a broken layout, a missing joint, a non-finite value)."""
    return memory_from_message(msg, joint_order)
