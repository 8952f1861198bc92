"""Trial bag schema: topics, message types, QoS, the type store with our messages."""

from __future__ import annotations

import pathlib

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ilc_core.trial import ILCInputError
from ilc_formats import topics as live_topics
from ilc_formats.topics import TopicQoS


SCHEMA = "ilc_trial_bag/1"
JOINT_STATE = "sensor_msgs/msg/JointState"
FEEDFORWARD_MEMORY = "ilc_msgs/msg/FeedforwardMemory"
TRIAL_FINISHED = "ilc_msgs/msg/TrialFinished"
JOINT_TRAJECTORY = "trajectory_msgs/msg/JointTrajectory"

# role -> (default topic in a controller bag, type); the reader matches a user's topics by
# role name.
TOPICS = {
    "joint_states": ("/joint_states", JOINT_STATE),
    "effort_commands": ("/effort_commands", JOINT_STATE),
    "reference": ("/ilc_controller/reference", JOINT_STATE),
    "feedback_effort": ("/ilc_controller/feedback_effort", JOINT_STATE),
    "applied_feedforward": ("/ilc_controller/applied_feedforward", JOINT_STATE),
    "tracking_error": ("/ilc_controller/tracking_error", JOINT_STATE),
    "memory_played": ("/ilc_controller/memory_played", FEEDFORWARD_MEMORY),
    # live only: announced after the bag is closed
    "trial_finished": ("/trial_finished", TRIAL_FINISHED),
}
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
OUTCOME_COMPLETE, OUTCOME_ABORTED = "complete", "aborted"


def bag_name(trial_index: int, outcome: str = OUTCOME_COMPLETE) -> str:
    """The directory name of trial k's bag: ``trial_<k>``, ``trial_<k>_aborted`` for an aborted
    trial (the controller writes it, ``ilc simulate --record`` too, and the run's plots read
    it)."""
    return f"trial_{int(trial_index):04d}" + ("_aborted" if outcome == OUTCOME_ABORTED else "")


# What rosbag2 of the distribution whose type store the bags use writes as ros_distro.
ROS_DISTRO = "jazzy"

_INFINITE = QosTime(sec=0, nsec=0)  # rmw's "default" duration, i.e. no deadline / lifespan


def bag_qos(qos: TopicQoS) -> Qos:
    """The rosbags QoS record of a live topic's profile (ilc_formats.topics), as offered."""
    return Qos(QosHistory.KEEP_LAST, qos.depth,
               QosReliability.RELIABLE if qos.reliable else QosReliability.BEST_EFFORT,
               QosDurability.TRANSIENT_LOCAL if qos.transient_local else QosDurability.VOLATILE,
               _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)


# The profile each topic is published with live, recorded as offered so that `ros2 bag play`
# republishes with it: joint_states and effort_commands keep last 10, the controller's per-step
# signals 100, memory_played latched.
TOPIC_QOS = {
    "joint_states": bag_qos(live_topics.JOINT_STATES.qos),
    "effort_commands": bag_qos(live_topics.EFFORT_COMMANDS.qos),
    **{role: bag_qos(topic.qos) for role, topic in live_topics.CONTROLLER_SIGNALS.items()},
    "memory_played": bag_qos(live_topics.MEMORY_PLAYED.qos),
    "trial_finished": bag_qos(live_topics.TRIAL_FINISHED_TOPIC.qos),
}
STREAM_QOS = bag_qos(live_topics.STREAM)            # joint_states, effort_commands
SIGNAL_QOS = bag_qos(live_topics.SIGNAL_STREAM)     # the controller's per-step signals
LATCHED_QOS = bag_qos(live_topics.LATCHED)          # memory_played


class TrialBagError(ILCInputError):
    """A bag that is not a usable trial: unreadable, a topic missing, samples missing, aborted."""


def _ilc_msgs_directory() -> pathlib.Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        return pathlib.Path(get_package_share_directory("ilc_msgs")) / "msg"
    except Exception:  # not installed (e.g. the core used from the source tree)
        return pathlib.Path(__file__).resolve().parents[3] / "ilc_msgs" / "msg"


def typestore():
    """Jazzy's standard types plus every ilc_msgs message, from the installed .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(_ilc_msgs_directory().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"ilc_msgs/msg/{path.stem}"))
    if FEEDFORWARD_MEMORY not in types:
        raise TrialBagError(f"ilc_msgs message definitions not found in {_ilc_msgs_directory()}")
    store.register(types)
    return store
