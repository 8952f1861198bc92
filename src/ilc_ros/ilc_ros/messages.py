"""rclpy's message classes where the core packs messages, and builtin_interfaces from seconds.

The core (``ilc_core.memory_message``) packs a Memory into ilc_msgs/FeedforwardMemory for
any library's classes, named by type ("ilc_msgs/msg/FeedforwardMemory", ...): rosbags' type
store for the bags, ``MESSAGE_CLASSES`` here for the nodes. So the packing exists once and
the core never imports a generated message package.
"""

from __future__ import annotations

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import KeyValue
from ilc_msgs.msg import FeedforwardMemory, MemoryProvenance
from std_msgs.msg import Float64MultiArray, Header, MultiArrayDimension, MultiArrayLayout

from ilc_formats.stamps import split_seconds

# rclpy's classes by the type names rosbags' type store uses
MESSAGE_CLASSES = {
    "ilc_msgs/msg/FeedforwardMemory": FeedforwardMemory,
    "ilc_msgs/msg/MemoryProvenance": MemoryProvenance,
    "std_msgs/msg/Header": Header, "std_msgs/msg/Float64MultiArray": Float64MultiArray,
    "std_msgs/msg/MultiArrayLayout": MultiArrayLayout,
    "std_msgs/msg/MultiArrayDimension": MultiArrayDimension,
    "diagnostic_msgs/msg/KeyValue": KeyValue, "builtin_interfaces/msg/Time": Time,
    "builtin_interfaces/msg/Duration": Duration,
}


def time_message(seconds: float) -> Time:
    sec, nanosec = split_seconds(seconds)
    return Time(sec=sec, nanosec=nanosec)


def duration_message(seconds: float) -> Duration:
    sec, nanosec = split_seconds(seconds)
    return Duration(sec=sec, nanosec=nanosec)
