"""The composed process's two hardware ports give the same trials: the simulator and the controller
in one process, exchanging joint_states and effort_commands over DDS (hardware.port topics), or
the controller's loop driving the simulator's physics directly (hardware.port direct, what
sim_and_controller does by default). The bags' arrays agree to the last bit, their joint_states
bytes too (the direct port serializes the states from its arrays at the end of the trial), and a
learning run over each learns the same errors per trial. A controller alone refuses direct."""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor

import controller_rig as rig
from ilc_controller.controller_node import ControllerNode
from ilc_core.trial_bag import read_trial_bag
from ilc_formats.joint_state_cdr import JointStateReader
from ilc_formats.parameter_files import ParameterError
from ilc_test_support import PARAMS, SpinningExecutor, wait_until
from sim_bridge.simulator_node import SimulatorNode

# the 1989 arm's back-and-forth trapezoid over 5 deg instead of 160 deg: 1.5 s, 3,786 samples
SHORT = {"reference.travel": [5.0, 5.0]}
MEMORY = (3.0, -2.0)  # N m on joint2, joint3: a feedforward that shows in every command
N_SAMPLES = 3786


def composed_trials(context, directory, port, trials=2, sim_overrides=None, **overrides):
    """The bags of ``trials`` trials of the 1989 arm, composed in one process with
    hardware.port ``port``, a constant memory served by a stand-in learner."""
    sim = SimulatorNode(context=context, parameter_overrides=rig.parameters(
        PARAMS / "sim_deluca_1989.yaml", "sim_bridge", **(sim_overrides or {})))
    settings = {"trial.directory": str(directory), "trial.start_delay": 0.0,
                "learner.timeout": 5.0, "hardware.port": port, **SHORT, **overrides}
    controller = ControllerNode(context=context, hardware=sim.direct_port,
                                parameter_overrides=rig.parameters(
                                    PARAMS / "controller_deluca_1989.yaml", "ilc_controller",
                                    **settings))
    reference = controller.reference
    learner = rig.MemoryServer(context, lambda k, names: rig.constant_memory(
        names, reference.sample_period, reference.n_samples, MEMORY, trial_index=k))
    spinner = SpinningExecutor(context, sim, controller, learner.node,
                               executor=SingleThreadedExecutor(context=context))
    try:
        finished = [rig.run_one_trial(controller, timeout=240) for _ in range(trials)]
        assert all(f.outcome == f.OUTCOME_COMPLETE for f in finished), [
            f.abort_reason for f in finished]
        assert controller.get_parameter("hardware.port").value == port
        return [pathlib.Path(f.bag_path) for f in finished], sim.step_count
    finally:
        spinner.close()
        sim.close()
        for node in (learner.node, controller, sim):
            node.destroy_node()


ARRAYS = ("stamps_ns", "reference", "reference_velocity", "position", "velocity", "feedforward",
          "feedback_effort", "command")


def test_the_direct_port_and_the_topics_record_the_same_trials_to_the_last_bit(
        ros_context, tmp_path):
    topics_bags, topics_steps = composed_trials(ros_context, tmp_path / "topics", "topics")
    direct_bags, direct_steps = composed_trials(ros_context, tmp_path / "direct", "direct")
    for over_topics, direct in zip(topics_bags, direct_bags):
        a, b = read_trial_bag(over_topics), read_trial_bag(direct)
        assert a.trial.n_samples == b.trial.n_samples == N_SAMPLES
        for name in ARRAYS:
            x, y = getattr(a.trial, name, None), getattr(b.trial, name, None)
            if x is None:
                assert y is None, name
                continue
            np.testing.assert_array_equal(x, y, err_msg=name)  # bit for bit
        np.testing.assert_array_equal(a.memory.values, b.memory.values)
        assert np.all(b.trial.feedforward == np.array(MEMORY))
        assert {k: v for k, v in a.custom_data.items() if k != "ilc.digest"} == {
            k: v for k, v in b.custom_data.items() if k != "ilc.digest"}
    # the joint_states topic of the bag: the same messages, sample 1 on byte for byte (sample 0
    # is the reset's state, which rclpy serialized from the service's answer over topics:
    # Fast-CDR leaves its padding bytes as they were in memory)
    for over_topics, direct in zip(topics_bags, direct_bags):
        a, b = bag_joint_states(over_topics), bag_joint_states(direct)
        assert len(a) == len(b) == N_SAMPLES
        assert a[1:] == b[1:]
        reader = JointStateReader()
        assert reader.read(a[0]) == reader.read(b[0])
    # one step per command: each trial's, and the hold's between trials, whose pace is wall
    # time (half a period between two commands, between_trials.py): fewer over the faster port
    assert direct_steps >= 2 * N_SAMPLES and topics_steps >= 2 * N_SAMPLES


def bag_joint_states(bag):
    """The serialized messages of the bag's joint_states topic, in order."""
    from mcap.reader import make_reader
    [path] = pathlib.Path(bag).glob("*.mcap")
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        return [message.data for _, channel, message in reader.iter_messages()
                if channel.topic == "/joint_states"]


def test_direct_publishes_joint_states_and_the_signals_for_observers_at_their_rates(
        ros_context, tmp_path):
    from rclpy.node import Node
    from sensor_msgs.msg import JointState
    from ilc_formats import topics
    from ilc_ros.qos import STATE_QOS, topic_qos
    probe = Node("probe", context=ros_context)
    received = {"joint_states": [], "reference": []}

    def stamp_of(name):
        return lambda m: received[name].append(m.header.stamp.sec * 10 ** 9
                                               + m.header.stamp.nanosec)

    probe.create_subscription(JointState, "joint_states", stamp_of("joint_states"), STATE_QOS)
    signal = topics.CONTROLLER_SIGNALS["reference"]
    probe.create_subscription(JointState, signal.name.replace("~", "ilc_controller"),
                              stamp_of("reference"), topic_qos(signal))
    watcher = SpinningExecutor(ros_context, probe)
    try:
        composed_trials(ros_context, tmp_path / "direct", "direct", trials=1,
                        sim_overrides={"joint_states.publish_rate": 50.0})
        wait_until(lambda: len(received["reference"]) > N_SAMPLES // 25, 10, "the signals")
    finally:
        watcher.close()
        probe.destroy_node()
    # joint_states every 50 steps (50 Hz at 400 us) and at each reset; the signals at their
    # default over the direct port, 100 Hz: every 25th sample, from sample 0
    steps = np.diff(sorted(set(received["joint_states"]))) // 400_000
    assert np.bincount(steps).argmax() == 50 and len(steps) < N_SAMPLES / 40
    reference = np.array(received["reference"])
    assert len(reference) == (N_SAMPLES + 24) // 25 and reference[0] == 0
    assert set(np.diff(reference)) == {25 * 400_000}


def test_a_controller_alone_refuses_the_direct_port(ros_context, tmp_path):
    with pytest.raises(ParameterError, match="hardware.port.*direct.*sim_and_controller"):
        ControllerNode(context=ros_context, parameter_overrides=rig.parameters(
            PARAMS / "controller_deluca_1989.yaml", "ilc_controller",
            **{"hardware.port": "direct", "trial.directory": str(tmp_path)}))


@pytest.mark.slow
def test_every_layout_learns_the_same_errors_and_agrees_with_the_engine(ros_env, tmp_path):
    """ilc run composed over the direct port (the default), composed over topics, and separate
    (three processes over topics, lockstep) play the same trials to the last bit: the lockstep
    loop makes the controller's step k see the simulator's state k whichever way it travels, and
    the arithmetic is the same code. ``ilc simulate``'s numpy model of the arm agrees with them
    within the 1 % the README states (the PyBullet arm integrates its own dynamics)."""
    import subprocess
    layouts = {"direct": [], "topics": ["--sim-params", "topics.yaml"],
               "separate": ["--processes", "separate"]}
    # the composed process reads --sim-params files whole: a section for its controller too
    (tmp_path / "topics.yaml").write_text("/**/ilc_controller:\n  ros__parameters:\n"
                                          "    hardware:\n      port: topics\n")
    runs = {}
    for layout, extra in layouts.items():
        result = subprocess.run(
            ["ilc", "run", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--trials", "3",
             "--out", str(tmp_path / layout), *extra, "--json"],
            env=ros_env, capture_output=True, text=True, timeout=1200, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
        runs[layout] = json.loads(result.stdout)["trials"]
        if layout != "separate":
            log = (tmp_path / layout / "logs" / "sim_and_controller.log").read_text()
            assert ("through the direct hardware port" in log) == (layout == "direct")
    assert len(runs["direct"]) == 3
    for layout in ("topics", "separate"):
        for key in ("rms", "max_abs"):
            assert [t[key] for t in runs["direct"]] == [t[key] for t in runs[layout]], \
                (layout, key)
        assert [t["action"] for t in runs["direct"]] == [t["action"] for t in runs[layout]]
    engine = json.loads(subprocess.run(
        ["ilc", "simulate", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--trials", "3",
         "--json"], env=ros_env, capture_output=True, text=True, check=True).stdout)["trials"]
    for ros_trial, engine_trial in zip(runs["direct"], engine):
        for joint, rms in engine_trial["rms"].items():
            assert ros_trial["rms"][joint] == pytest.approx(rms, rel=0.01), (joint, ros_trial)
