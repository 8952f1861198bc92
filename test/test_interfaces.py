"""The ilc_msgs interfaces: they import, serialise, and cross a real service call."""

import threading

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.serialization import deserialize_message, serialize_message

from ilc_msgs.msg import (ConvergenceCertificate, FeedforwardMemory, FrequencyBand,
                          JointCertificate, TrialFinished, TrialReport)
from ilc_msgs.srv import GetNextMemory, LearnFromBag, ResetJoints
from ilc_core.memory_message import build_memory_message, memory_from_message
from ilc_ros.messages import MESSAGE_CLASSES
from ilc_core.trial import ILCInputError, Memory, MemoryProvenance

JOINTS = ("joint2", "joint3")


def sample_memory(trial_index=4):
    samples = np.arange(6, dtype=float)
    values = np.column_stack([samples * 0.5, -samples])  # distinct per joint and sample
    return Memory(JOINTS, 0.0004, values, trial_index=trial_index,
                  provenance=MemoryProvenance(law="deluca_paesano_ulivi",
                                              source_trial_index=trial_index - 1,
                                              source_bags=("/tmp/trials/trial_0003",),
                                              details={"alpha": "0.25"}))


def sample_certificate():
    joint = JointCertificate(joint_name="joint3", model_name="extended",
                             verdict=JointCertificate.VERDICT_MAY_DIVERGE,
                             max_contraction=1.07, max_contraction_hz=7.0,
                             bands_above_one=[FrequencyBand(low_hz=3.1, high_hz=8.7)],
                             lifted_spectral_radius=0.99, lifted_max_singular_value=1.2)
    return ConvergenceCertificate(verdict=ConvergenceCertificate.VERDICT_MAY_DIVERGE,
                                  summary="may diverge: joint3 above 1 in 3.1-8.7 Hz",
                                  margin_threshold=2 ** -0.5, worst_contraction=1.07,
                                  worst_contraction_hz=7.0, contraction_margin=-0.07,
                                  joints=[joint])


def test_every_message_round_trips_through_cdr():
    report = TrialReport(trial_index=3, bag_path="/tmp/trials/trial_0003",
                         joint_names=list(JOINTS),
                         rms_error=[0.01, 0.02], max_abs_error=[0.03, 0.04],
                         action=TrialReport.ACTION_HELD,
                         action_reason="certificate says may diverge",
                         next_memory_trial_index=3, certificate=sample_certificate())
    finished = TrialFinished(trial_index=3, outcome=TrialFinished.OUTCOME_ABORTED,
                             abort_reason="joint states stopped",
                             bag_path="/tmp/trials/trial_0003",
                             memory_trial_index=3, joint_names=list(JOINTS))
    memory = build_memory_message(sample_memory(), MESSAGE_CLASSES)
    for message in (report, finished, memory, sample_certificate()):
        assert deserialize_message(serialize_message(message), type(message)) == message


def test_memory_message_is_joint_major_and_reorders_by_name():
    memory = sample_memory()
    msg = build_memory_message(memory, MESSAGE_CLASSES)
    assert [dim.label for dim in msg.values.layout.dim] == ["joint", "sample"]
    assert [dim.size for dim in msg.values.layout.dim] == [2, 6]
    # joint-major: all of joint2's samples, then joint3's
    np.testing.assert_array_equal(msg.values.data[:6], memory.values[:, 0])
    assert msg.sample_period.sec == 0 and msg.sample_period.nanosec == 400_000

    back = memory_from_message(msg)
    np.testing.assert_array_equal(back.values, memory.values)
    assert (back.provenance.details["alpha"] == "0.25"
            and back.provenance.law == "deluca_paesano_ulivi")

    swapped = memory_from_message(msg, joint_order=["joint3", "joint2"])
    np.testing.assert_array_equal(swapped.values, memory.values[:, ::-1])
    with pytest.raises(ILCInputError, match="no joint"):
        memory_from_message(msg, joint_order=["joint3", "elbow"])


def test_memory_message_with_broken_layout_is_refused():
    msg = build_memory_message(sample_memory(), MESSAGE_CLASSES)
    msg.values.data = msg.values.data[:-1]
    with pytest.raises(ILCInputError, match="11 values"):
        memory_from_message(msg)


class MemoryServer(Node):
    """Serves a memory per request, in the caller's joint order: what a learner does."""

    def __init__(self, context):
        super().__init__("memory_server", context=context)
        self.requests = []
        self.create_service(GetNextMemory, "get_next_memory", self.serve)

    def serve(self, request, response):
        self.requests.append((request.trial_index, list(request.joint_names)))
        memory = sample_memory(trial_index=request.trial_index)
        response.memory = build_memory_message(memory, MESSAGE_CLASSES)
        if request.joint_names:
            reordered = memory_from_message(response.memory, joint_order=request.joint_names)
            response.memory = build_memory_message(reordered, MESSAGE_CLASSES)
        response.certificate = sample_certificate()
        response.success = True
        response.message = f"memory for trial {request.trial_index}"
        return response


def test_service_call_between_two_nodes(ros_context, spin, call_service):
    server = MemoryServer(ros_context)
    client_node = Node("memory_client", context=ros_context)
    spin(server)
    spin(client_node)
    client = client_node.create_client(GetNextMemory, "get_next_memory")

    response = call_service(client, GetNextMemory.Request(trial_index=5,
                                                          joint_names=["joint3", "joint2"]))

    assert response.success and response.message == "memory for trial 5"
    received = memory_from_message(response.memory)
    assert received.joint_names == ("joint3", "joint2")
    assert received.trial_index == 5
    np.testing.assert_array_equal(received.values, sample_memory().values[:, ::-1])
    assert response.certificate.joints[0].bands_above_one[0].high_hz == pytest.approx(8.7)
    # (asked again only if an answer was lost: every request is the same)
    assert server.requests and all(request == (5, ["joint3", "joint2"])
                                   for request in server.requests)


def test_trial_finished_crosses_a_topic(ros_context, spin):
    talker = Node("trial_runner", context=ros_context)
    listener = Node("learner", context=ros_context)
    received = []
    arrived = threading.Event()

    def on_finished(msg):
        received.append(msg)
        arrived.set()

    listener.create_subscription(TrialFinished, "trial_finished", on_finished, 10)
    publisher = talker.create_publisher(TrialFinished, "trial_finished", 10)
    spin(talker, listener)
    message = TrialFinished(trial_index=7, outcome=TrialFinished.OUTCOME_COMPLETE,
                            bag_path="/tmp/trials/trial_0007", joint_names=list(JOINTS))
    for _ in range(50):  # discovery takes a moment; publish until heard
        publisher.publish(message)
        if arrived.wait(0.1):
            break
    assert received and received[0] == message


def test_other_services_have_the_documented_fields():
    learn = LearnFromBag.Request(bag_path="/tmp/trials/trial_0001", trial_index=1, dry_run=True)
    assert deserialize_message(serialize_message(learn), LearnFromBag.Request) == learn
    reset = ResetJoints.Request(joint_names=["joint2"], positions=[0.5], velocities=[])
    assert list(deserialize_message(serialize_message(reset),
                                    ResetJoints.Request).positions) == [0.5]
    assert ResetJoints.Response().state.name == []
    assert FeedforwardMemory.INJECTION_POSITION_REFERENCE == 1


def test_the_bags_and_the_nodes_pack_a_memory_into_the_same_bytes_of_meaning():
    """One packing (ilc_core.memory_message) for rclpy's classes and rosbags' type store:
    a memory written to a bag deserialises in rclpy as the message a node would send."""
    from ilc_core.trial_bag import FEEDFORWARD_MEMORY, memory_message, typestore
    store = typestore()
    memory = sample_memory()
    raw = bytes(store.serialize_cdr(memory_message(store, memory), FEEDFORWARD_MEMORY))
    assert deserialize_message(raw, FeedforwardMemory) == build_memory_message(memory,
                                                                               MESSAGE_CLASSES)
