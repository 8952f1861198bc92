"""The workspace's topics: name, message type and QoS, written once for both ends and the bags.

``ilc_ros.qos`` turns a ``TopicQoS`` into an rclpy QoSProfile for publishers and subscribers;
the trial bags (``ilc_core.trial_bag``) record the same profile as the one offered, so
``ros2 bag play`` republishes with what the live topic had. Names are relative (they follow
the node's namespace) unless they start with '/'; '~/' is the node's private namespace.
"""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class TopicQoS:
    """Keep-last ``depth``, reliable or best effort, volatile or transient local."""

    depth: int
    reliable: bool = True
    transient_local: bool = False


@dataclasses.dataclass(frozen=True)
class Topic:
    name: str
    type_name: str
    qos: TopicQoS
    description: str


JOINT_STATE = "sensor_msgs/msg/JointState"
FEEDFORWARD_MEMORY = "ilc_msgs/msg/FeedforwardMemory"
TRIAL_FINISHED = "ilc_msgs/msg/TrialFinished"
TRIAL_REPORT = "ilc_msgs/msg/TrialReport"

# Reliable: in lockstep a lost state or command stalls the loop for good. Volatile: a late joiner
# must not get old states replayed into its control loop (the simulator republishes the current
# state instead). A reliable writer also serves best-effort readers (rclcpp's SensorDataQoS).
STREAM = TopicQoS(depth=10)
# The controller's per-step signals: nobody's loop waits for them, a recorder may lag behind.
SIGNAL_STREAM = TopicQoS(depth=100)
# Only the latest matters, and a late joiner gets it ("latched").
LATCHED = TopicQoS(depth=1, transient_local=True)
# A late joiner still gets the last few.
ANNOUNCEMENTS = TopicQoS(depth=10, transient_local=True)
# Only the latest time; reliable so that reliable readers match as well as the best-effort
# ones of rclcpp's and rclpy's time source.
CLOCK_QOS = TopicQoS(depth=1)

JOINT_STATES = Topic("joint_states", JOINT_STATE, STREAM,
                     "the robot's state, header.stamp = its time "
                     "(the simulation time in simulation)")
EFFORT_COMMANDS = Topic("effort_commands", JOINT_STATE, STREAM,
                        "name + effort per actuated joint, stamped with the state it answers")
CLOCK = Topic("/clock", "rosgraph_msgs/msg/Clock", CLOCK_QOS, "the simulation time")
DIAGNOSTICS = Topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", TopicQoS(depth=10),
                    "node health, once a wall second")
FEEDFORWARD = Topic("feedforward_memory", FEEDFORWARD_MEMORY, LATCHED,
                    "the memory for the next trial, for controllers that take it from a topic")
MEMORY_PLAYED = Topic("~/memory_played", FEEDFORWARD_MEMORY, LATCHED,
                      "the memory each trial played")
TRIAL_FINISHED_TOPIC = Topic("trial_finished", TRIAL_FINISHED, ANNOUNCEMENTS,
                             "a trial's bag path and outcome, once the bag is closed")
TRIAL_REPORTS = Topic("~/trial_report", TRIAL_REPORT, ANNOUNCEMENTS,
                      "what the learner did with each trial")
CONTROLLER_SIGNALS = {name: Topic(f"~/{name}", JOINT_STATE, SIGNAL_STREAM, description)
                      for name, description in (
    ("reference", "q_d (position), qdot_d (velocity)"),
    ("feedback_effort", "u', the feedback law's effort"),
    ("applied_feedforward",
     "v_k as applied (effort, or position for a position-reference memory)"),
    ("tracking_error", "q_d - q (position), qdot_d - qdot (velocity)"),
)}
