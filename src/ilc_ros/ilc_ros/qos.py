"""rclpy QoS profiles of the workspace's topics (``ilc_formats.topics``), the same on both ends."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ilc_formats import topics
from ilc_formats.topics import Topic, TopicQoS


def qos_profile(qos: TopicQoS) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=qos.depth,
                      reliability=ReliabilityPolicy.RELIABLE if qos.reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if qos.transient_local
                      else DurabilityPolicy.VOLATILE)


def topic_qos(topic: Topic) -> QoSProfile:
    return qos_profile(topic.qos)


STATE_QOS = topic_qos(topics.JOINT_STATES)
COMMAND_QOS = topic_qos(topics.EFFORT_COMMANDS)
CLOCK_QOS = topic_qos(topics.CLOCK)
SIGNAL_QOS = qos_profile(topics.SIGNAL_STREAM)
LATCHED_QOS = qos_profile(topics.LATCHED)
ANNOUNCE_QOS = qos_profile(topics.ANNOUNCEMENTS)
