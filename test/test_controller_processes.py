"""The installed controller and simulator executables as two processes, configured by their
parameter files, with a generic raw-subscription recorder (what `ros2 bag record` does) taping
the live topics: the taped bag reads back into the same TrialData as the controller's own bags."""

import pathlib
import time

import numpy as np
import pytest
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_core.trial_bag import LATCHED_QOS, STREAM_QOS, read_trial_bag, read_trial_bags, typestore
from ilc_test_support import wait_until

ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = ROOT / "params"
TOPICS = {"/joint_states": JointState, "/effort_commands": JointState,
          "/ilc_controller/reference": JointState,
          "/ilc_controller/feedback_effort": JointState,
          "/ilc_controller/applied_feedforward": JointState,
          "/ilc_controller/tracking_error": JointState,
          "/ilc_controller/memory_played": FeedforwardMemory,
          "/trial_finished": TrialFinished}
TYPE_NAMES = {JointState: "sensor_msgs/msg/JointState",
              FeedforwardMemory: "ilc_msgs/msg/FeedforwardMemory",
              TrialFinished: "ilc_msgs/msg/TrialFinished"}
LATCHED = ("/ilc_controller/memory_played", "/trial_finished")


class RawRecorder:
    """Subscribes raw to every topic and keeps (topic, receive time, bytes), as rosbag2's recorder
    does."""

    def __init__(self, context):
        self.node = Node("raw_recorder", context=context)
        self.messages = []
        for topic, kind in TOPICS.items():
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if topic in LATCHED
                             else DurabilityPolicy.VOLATILE)
            self.node.create_subscription(
                kind, topic, lambda data, topic=topic: self.messages.append(
                    (topic, time.time_ns(), data)), qos, raw=True)

    def finished(self):
        return [data for topic, _, data in self.messages if topic == "/trial_finished"]

    def write(self, path):
        from rosbags.rosbag2 import StoragePlugin, Writer
        store = typestore()
        with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = {
                topic: writer.add_connection(
                    topic, TYPE_NAMES[kind], typestore=store,
                    offered_qos_profiles=[LATCHED_QOS if topic in LATCHED else STREAM_QOS])
                for topic, kind in TOPICS.items()}
            for topic, log_ns, data in list(self.messages):
                writer.write(connections[topic], log_ns, data)
        return path


def request_trial(client, trial, processes):
    """~/run_trial, asked again if unanswered: right after discovery a server can get the request
    before it has matched our response reader, and the answer is lost."""
    for _ in range(3):
        future = client.call_async(Trigger.Request())
        deadline = time.monotonic() + 5
        while not future.done() and time.monotonic() < deadline:
            for process in processes:
                assert process.poll() is None, f"a process died: {process.communicate()[0]}"
            time.sleep(0.01)
        if not future.done():
            continue
        result = future.result()
        # an earlier, unanswered request may have started the trial already
        assert result.success or result.message.startswith(f"trial {trial} is"), result.message
        return
    raise AssertionError("~/run_trial never answered")


def test_two_processes_run_trials_and_a_raw_recording_of_the_live_topics_reads_as_the_same_trials(
        ros_processes, ros_context, spin, tmp_path):
    simulator = ros_processes.start("sim_bridge", "simulator", "--params-file",
                                    str(PARAMS / "sim_oh_1988.yaml"))
    controller = ros_processes.start("ilc_controller", "controller", "--params-file",
                                     str(PARAMS / "controller_oh_1988.yaml"),
                                     "-p", f"trial.directory:={tmp_path / 'trials'}",
                                     "-p", "learner.timeout:=0.2", "-p", "learner.fallback:=zero")
    recorder = RawRecorder(ros_context)
    client = recorder.node.create_client(Trigger, "/ilc_controller/run_trial")
    spinner = spin(recorder.node)
    processes = (simulator, controller)
    try:
        node = recorder.node
        wait_until(lambda: all(node.count_publishers(topic) for topic in TOPICS
                               if topic != "/trial_finished")
                   and client.service_is_ready(), 30, "the publishers and ~/run_trial", processes)
        for trial in (1, 2):
            request_trial(client, trial, processes)
            wait_until(lambda: len(recorder.finished()) >= trial, 60, f"trial {trial} to finish",
                       processes)
        time.sleep(0.3)  # the last messages in flight
    finally:
        spinner.close()
        results = [ros_processes.stop(process) for process in processes]
    for code, output in results:
        assert code == 0 and "Traceback" not in output, output
    assert "zero feedforward" in results[1][1]  # no learner: said in the log

    taped = read_trial_bags(recorder.write(tmp_path / "taped"))
    assert [record.trial.trial_index for record in taped] == [1, 2]
    own = [read_trial_bag(path) for path in sorted((tmp_path / "trials").iterdir())]
    assert [record.trial.trial_index for record in own] == [1, 2]
    for mine, theirs in zip(own, taped):
        assert (theirs.outcome == "complete"
                and theirs.trial.injection == mine.trial.injection == "effort")
        assert theirs.trial.sample_period == pytest.approx(mine.trial.sample_period, abs=1e-15)
        for field in ("reference", "position", "velocity", "feedforward", "feedback_effort",
                      "command", "reference_velocity"):
            np.testing.assert_array_equal(getattr(theirs.trial, field), getattr(mine.trial, field),
                                          err_msg=field)
        assert theirs.memory.provenance.details["status"] == "none"
    # lockstep and an exact reset: the second trial repeats the first bit for bit
    np.testing.assert_array_equal(own[0].trial.position, own[1].trial.position)
