"""The controller's per-step signals (``ilc_formats.topics.CONTROLLER_SIGNALS``), serialized by
hand for the hot path: q_d/qdot_d, u', v_k as applied, and q_d - q / qdot_d - qdot, each stamped
with the joint state the sample answers."""

from __future__ import annotations

from sensor_msgs.msg import JointState

from ilc_formats import topics
from ilc_formats.joint_state_cdr import JointStateWriter
from ilc_ros.qos import topic_qos

ORDER = ("reference", "feedback_effort", "applied_feedforward", "tracking_error")


class SignalPublishers:
    def __init__(self, node, joints, injection: str):
        n = len(joints)
        self._position_field = injection == "position_reference"
        sizes = {"reference": (n, n, 0), "feedback_effort": (0, 0, n), "tracking_error": (n, n, 0),
                 "applied_feedforward": (n, 0, 0) if self._position_field else (0, 0, n)}
        self._publishers = [(node.create_publisher(JointState,
                                                   topics.CONTROLLER_SIGNALS[name].name,
                                                   topic_qos(topics.CONTROLLER_SIGNALS[name])),
                             JointStateWriter(joints, sizes[name])) for name in ORDER]

    def publish(self, loop, n: int, sec: int, nanosec: int) -> None:
        """Sample ``n`` of the TrialLoop ``loop``, stamped (sec, nanosec), on each topic someone
        listens to: the topics are volatile, so a message no reader is matched to reaches no one,
        and serializing it cost the loop more than asking (four messages per sample over
        hardware.port topics)."""
        (reference, r), (feedback, f), (feedforward, v), (error, e) = self._publishers
        if reference.get_subscription_count():
            reference.publish(r.write(sec, nanosec, loop.reference.position[n],
                                      loop.reference.velocity[n], ()))
        if feedback.get_subscription_count():
            feedback.publish(f.write(sec, nanosec, (), (), loop.feedback[n]))
        if feedforward.get_subscription_count():
            applied = loop.feedforward[n]
            feedforward.publish(v.write(sec, nanosec, applied, (), ()) if self._position_field
                                else v.write(sec, nanosec, (), (), applied))
        if error.get_subscription_count():
            error.publish(e.write(sec, nanosec, loop.error[n],
                                  loop.reference.velocity[n] - loop.velocity[n], ()))
