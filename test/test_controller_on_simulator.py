"""The controller node with the simulator node in one process (one SingleThreadedExecutor), each
test on a ROS domain of its own: trials on every robot, memories from a stand-in learner, the
watchdog, joint order by name. Every lockstep trial is compared with the same TrialLoop played
straight on an ArmSimulator built from the same parameter file: the ROS loop must match it bit for
bit."""

import pathlib
import threading
import time

import numpy as np
import pytest
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from ilc_controller.direct import play_trial
from ilc_controller.feedforward import MemoryChoice, zero_memory
from ilc_controller.settings import build_controller
from ilc_controller.trial_loop import TrialLoop
from ilc_formats import topics
from ilc_formats.stamps import to_nanoseconds
from ilc_ros.qos import ANNOUNCE_QOS, SIGNAL_QOS, STATE_QOS, topic_qos
from ilc_core.memory_message import memory_from_message
from ilc_formats.parameter_files import ParameterError, load_parameter_file
from ilc_core.trial_bag import TrialBagError, read_trial_bag
from sim_bridge.parameters import simulator_from_parameters

import controller_rig as rig

# The 9 s trial of the 1989 arm takes ~20 s in lockstep; the tests play a short quintic on it
# (the full trial is bench/bench_controller.py's).
SHORT_1989 = {"reference.type": "quintic", "reference.unit": "deg",
              "reference.start": [-10.0, -10.0], "reference.final": [10.0, 5.0],
              "reference.move_time": 0.3, "reference.duration": 0.4}


def direct_recording(robot, overrides, memory=None):
    """The same trial without ROS: TrialLoop + ArmSimulator from the same files."""
    built = build_controller(dict(load_parameter_file(rig.PARAMS / f"controller_{robot}.yaml",
                                                      "ilc_controller"),
                                  **overrides))
    settings, reference = built.settings, built.reference
    choice = (zero_memory(settings.joints, settings.sample_period, reference.n_samples,
                          settings.injection, 1, "none", "")
              if memory is None else MemoryChoice(memory, "played", ""))
    loop = TrialLoop(built.law, reference, choice, 1)
    simulator, _ = simulator_from_parameters(load_parameter_file(rig.PARAMS / f"sim_{robot}.yaml",
                                                                 "sim_bridge"))
    try:
        return play_trial(simulator, loop)
    finally:
        simulator.close()


@pytest.fixture
def pair(ros_context, spin, tmp_path):
    """pair(robot, learner=None, **controller parameters) -> (simulator, controller, probe), all
    spun."""
    made = []

    def make(robot, learner=None, sim_overrides=None, **overrides):
        sim, controller = rig.make_pair(ros_context, robot, tmp_path / "trials",
                                        controller_overrides=overrides,
                                        sim_overrides=sim_overrides)
        nodes = [sim, controller] + ([learner.node] if learner is not None else [])
        made.append((spin(*nodes), nodes, sim))
        return sim, controller

    yield make
    for spinner, nodes, sim in made:
        spinner.close()
        sim.close()
        for node in nodes:
            node.destroy_node()


@pytest.mark.parametrize("robot", rig.ROBOTS)
def test_a_trial_on_each_robot_records_every_topic_at_the_control_rate_and_matches_the_pd_alone(
        pair, robot):
    overrides = SHORT_1989 if robot == "deluca_1989" else {}
    _, controller = pair(robot, **overrides)
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    assert finished.memory_trial_index == 0 and finished.trial_index == 1
    record = read_trial_bag(finished.bag_path)
    trial, period = record.trial, controller.settings.sample_period
    n = controller.reference.n_samples
    assert trial.n_samples == n and trial.sample_period == pytest.approx(period, abs=1e-15)
    assert record.custom_data["ilc.memory_status"] == "none"
    assert "did not answer" in record.custom_data["ilc.memory_reason"]
    assert record.custom_data["ilc.learner_fallback"] == "zero"
    np.testing.assert_array_equal(trial.feedforward, 0.0)

    import yaml
    metadata = yaml.safe_load((pathlib.Path(finished.bag_path) / "metadata.yaml").read_text())
    information = metadata["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in information["topics_with_message_count"]}
    assert (counts.pop("/ilc_controller/memory_played") == 1 and set(counts.values()) == {n}
            and len(counts) == 6)
    assert information["duration"]["nanoseconds"] == round((n - 1) * period * 1e9)
    assert information["ros_distro"] == "jazzy"
    # each topic's QoS as published live (ilc_formats.topics)
    offered = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]
               for t in information["topics_with_message_count"]}
    assert {name: qos["depth"] for name, qos in offered.items()} == {
        "/joint_states": 10, "/effort_commands": 10, "/ilc_controller/reference": 100,
        "/ilc_controller/feedback_effort": 100, "/ilc_controller/applied_feedforward": 100,
        "/ilc_controller/tracking_error": 100, "/ilc_controller/memory_played": 1}
    assert {name for name, qos in offered.items() if qos["durability"] == "transient_local"} == {
        "/ilc_controller/memory_played"}

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(pathlib.Path(finished.bag_path).glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert [record.metadata["ROS_DISTRO"] for record in reader.iter_metadata()] == ["jazzy"]
        stamps = [message.log_time
                  for _, channel, message, decoded in reader.iter_decoded_messages(
                      topics=["/effort_commands"])]
    # one command per control period
    np.testing.assert_allclose(np.diff(stamps), period * 1e9, atol=1.0)

    expected = direct_recording(robot, overrides)
    # zero feedforward = the PD loop alone
    np.testing.assert_array_equal(trial.position, expected.position[:n])
    np.testing.assert_array_equal(trial.feedback_effort, expected.feedback_effort[:n])
    if trial.injection == "effort":
        np.testing.assert_array_equal(trial.command, expected.command[:n])
    assert np.max(np.abs(trial.error)) < controller.settings.max_position_error.min()


def test_a_constant_feedforward_from_the_learner_shows_in_the_applied_command(pair, ros_context):
    joints, period, n = ("joint1", "joint2"), 2.5e-3, 401
    # the learner's own joint order
    learner = rig.MemoryServer(ros_context, lambda k, names: rig.constant_memory(
        ("joint2", "joint1"), period, n, [-0.5, 1.5], trial_index=k))
    _, controller = pair("oh_1988", learner=learner)
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE and finished.memory_trial_index == 1
    assert learner.requests == [(1, list(joints))]
    rig.wait_until(lambda: learner.finished, 10, "the learner to hear trial_finished")
    assert learner.finished[-1].bag_path == finished.bag_path
    record = read_trial_bag(finished.bag_path)
    np.testing.assert_array_equal(record.trial.feedforward, np.tile([1.5, -0.5], (n, 1)))
    saturated = np.any(np.abs(record.trial.command) >= [60.0, 30.0], axis=1)
    np.testing.assert_allclose((record.trial.command - record.trial.feedback_effort)[~saturated],
                               np.tile([1.5, -0.5], (np.count_nonzero(~saturated), 1)),
                               atol=1e-12)
    assert (record.memory.provenance.law == "constant_test"
            and record.custom_data["ilc.memory_status"] == "played")
    memory = memory_from_message(rig.constant_memory(("joint2", "joint1"), period, n, [-0.5, 1.5]),
                                 list(joints))
    expected = direct_recording("oh_1988", {}, memory)
    np.testing.assert_array_equal(record.trial.position, expected.position)
    zero = direct_recording("oh_1988", {})
    # and it did move the arm
    assert np.max(np.abs(record.trial.position - zero.position)) > 1e-3


def test_a_memory_that_does_not_fit_is_refused_and_the_trial_plays_zeros_saying_why(
        pair, ros_context):
    learner = rig.MemoryServer(ros_context, lambda k, names: rig.constant_memory(
        names, 2.5e-3, 400, [1.0, 1.0], k))
    _, controller = pair("oh_1988", learner=learner)
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE and finished.memory_trial_index == 0
    record = read_trial_bag(finished.bag_path)
    assert record.custom_data["ilc.memory_status"] == "refused"
    assert ("memory has 400 samples, the trial has 401"
            in record.custom_data["ilc.memory_reason"])
    assert record.memory.provenance.details["status"] == "refused"
    np.testing.assert_array_equal(record.trial.feedforward, 0.0)


def test_the_watchdog_aborts_the_trial_when_the_simulator_is_paused(pair, ros_context):
    sim, controller = pair("kuka_iiwa", **{"watchdog.state_timeout": 0.3})
    probe = Node("probe", context=ros_context)
    pause = probe.create_client(SetBool, "sim_bridge/pause")
    commands = []
    probe.create_subscription(JointState, "effort_commands", commands.append, STATE_QOS)

    def on_reference(message):
        if message.header.stamp.sec * 1e9 + message.header.stamp.nanosec >= 0.5e9 and not pauses:
            pauses.append(pause.call_async(SetBool.Request(data=True)))
    pauses = []
    probe.create_subscription(JointState, "ilc_controller/reference", on_reference, SIGNAL_QOS)
    executor = controller.executor
    executor.add_node(probe)
    assert pause.wait_for_service(timeout_sec=10)
    try:
        finished = rig.run_one_trial(controller)
        # the probe hears the zero command only while its node is spun
        rig.wait_until(lambda: commands and not any(commands[-1].effort), 5, "the zero command")
    finally:
        executor.remove_node(probe)
    assert finished.outcome == finished.OUTCOME_ABORTED
    assert finished.abort_reason.startswith("watchdog: no joint_states for") and sim.paused
    assert finished.bag_path.endswith("trial_0001_aborted")
    with pytest.raises(TrialBagError, match="aborted"):
        read_trial_bag(finished.bag_path)
    record = read_trial_bag(finished.bag_path, allow_aborted=True)
    assert record.custom_data["ilc.outcome"] == "aborted" and 50 <= record.trial.n_samples < 301
    probe.destroy_node()


def test_joint_order_differences_between_simulator_and_controller_are_handled_by_name(
        pair, ros_context):
    reversed_order = {"joints": ["joint2", "joint1"], "reference.type": "quintic",
                      "reference.start": [-5.0 / 6.0, 0.0], "reference.final": [-0.5, 0.3],
                      "reference.move_time": 0.4, "reference.duration": 0.5,
                      "controller.kp": [100.0, 300.0], "controller.kd": [6.0, 28.0],
                      "controller.effort_limit": [30.0, 60.0],
                      "watchdog.max_position_error": [0.5, 0.5]}
    natural_order = dict(reversed_order, **{"joints": ["joint1", "joint2"],
                                            "reference.start": [0.0, -5.0 / 6.0],
                                            "reference.final": [0.3, -0.5],
                                            "controller.kp": [300.0, 100.0],
                                            "controller.kd": [28.0, 6.0],
                                            "controller.effort_limit": [60.0, 30.0]})
    learner = rig.MemoryServer(ros_context, lambda k, names: rig.constant_memory(
        ("joint1", "joint2"), 2.5e-3, 201, [2.0, -1.0], k))
    _, controller = pair("oh_1988", learner=learner, **reversed_order)
    record = read_trial_bag(rig.run_one_trial(controller).bag_path)
    assert record.trial.joint_names == ("joint2", "joint1")
    np.testing.assert_array_equal(record.trial.feedforward[0], [-1.0, 2.0])
    memory = memory_from_message(rig.constant_memory(("joint1", "joint2"), 2.5e-3, 201,
                                                     [2.0, -1.0]))
    expected = direct_recording("oh_1988", natural_order, memory)
    np.testing.assert_array_equal(record.trial.position, expected.position[:, ::-1])
    np.testing.assert_array_equal(record.trial.command, expected.command[:, ::-1])


@pytest.mark.parametrize("overrides, problem", [
    ({"controller.type": "pid"}, "controller.type"),
    ({"joints": ["joint1"], "controller.kp": [1.0, 2.0]}, "kp"),
    ({"reference.type": "csv", "reference.path": "/nowhere.csv"}, "/nowhere.csv"),
    ({"actuated_joints": ["motor1"]}, "actuated_joints"),
    ({"trial.storage": "rosbag1"}, "trial.storage"),
])
def test_bad_parameters_fail_at_construction_naming_the_problem(ros_context, tmp_path, overrides,
                                                                problem):
    from ilc_controller.controller_node import ControllerNode
    with pytest.raises(ParameterError) as caught:
        ControllerNode(context=ros_context, parameter_overrides=rig.parameters(
            rig.PARAMS / "controller_oh_1988.yaml", "ilc_controller", **overrides))
    assert problem in str(caught.value)


def test_a_memory_pushed_on_the_topic_is_played_when_the_service_has_none(pair, ros_context):
    # the service answers "nothing learned yet"
    learner = rig.MemoryServer(ros_context, lambda k, names: None)
    _, controller = pair("oh_1988", learner=learner, **{"trial.storage": "sqlite3"})
    learner.topic.publish(rig.constant_memory(("joint1", "joint2"), 2.5e-3, 401, [0.25, 0.75],
                                              trial_index=1))
    rig.wait_until(lambda: controller._topic_memory is not None, 10,
                   "the memory on feedforward_memory")
    finished = rig.run_one_trial(controller)
    assert (finished.memory_trial_index == 1
            and pathlib.Path(finished.bag_path, "trial_0001.db3").is_file())
    record = read_trial_bag(finished.bag_path)
    assert "from the topic" in record.custom_data["ilc.memory_reason"]
    np.testing.assert_array_equal(record.trial.feedforward, np.tile([0.25, 0.75], (401, 1)))


def test_move_mode_repositions_the_arm_with_the_pd_before_the_recorded_trial(pair):
    # No reset service: the arm rests at the simulator's initial (0, -5/6); the trial starts at
    # (0.2, -0.6).
    overrides = {"reset.mode": "move", "reset.move_duration": 0.5, "reset.settle_time": 0.25,
                 "reference.type": "quintic", "reference.start": [0.2, -0.6],
                 "reference.final": [0.3, -0.5], "reference.move_time": 0.3,
                 "reference.duration": 0.4}
    # the steps counted: no hold
    sim, controller = pair("oh_1988", **overrides, **{"between_trials.mode": "none"})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    trial = read_trial_bag(finished.bag_path).trial
    assert np.max(np.abs(trial.position[0] - [0.2, -0.6])) < 0.02  # repositioned before sample 0
    assert np.max(np.abs(trial.error)) < 0.05
    # (0.75 s move + hold) + trial, one step per command
    assert sim.step_count == 301 + trial.n_samples


def test_without_a_reset_the_trial_starts_from_the_state_the_robot_is_in(pair):
    # reset.mode none: the arm rests at the simulator's initial (0, -5/6), which is where (28)
    # starts.
    sim, controller = pair("oh_1988", **{"reset.mode": "none"})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    trial = read_trial_bag(finished.bag_path).trial
    np.testing.assert_array_equal(trial.position, direct_recording("oh_1988", {}).position)


def test_a_simulator_stepping_in_realtime_is_followed_sample_by_sample(pair):
    # 10 ms ticks leave the loop slack on a loaded machine; the states queue (depth 10) if it lags.
    sim, controller = pair("kuka_iiwa", sim_overrides={"stepping_mode": "realtime"})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    trial = read_trial_bag(finished.bag_path).trial
    assert trial.n_samples == 301 and trial.sample_period == pytest.approx(0.01, abs=1e-15)
    lockstep = direct_recording("kuka_iiwa", {})
    # Not bit for bit: a command that comes late leaves the previous one acting for part of a tick,
    # and on a busy machine ticks come late: 0.022 rad from lockstep in a quiet CI run, 0.077 with
    # two CI runs sharing the two cores. The bound is the PD's own tracking error on this trial
    # (0.108 rad): late ticks may cost as much again, not more. Samples are followed one by one
    # regardless (a missed one aborts the trial).
    tracking_error = np.max(np.abs(lockstep.reference_position - lockstep.position))
    assert np.max(np.abs(trial.position - lockstep.position)) < tracking_error


def test_an_unanswered_learner_request_is_sent_again_within_the_timeout(pair, ros_context, spin):
    """The first request gets no answer in time (as when a response is lost right after discovery):
    the controller asks again before learner.timeout, plays the answer to the second request and
    ignores the late one."""
    period, n, first = 2.5e-3, 401, threading.Event()

    def slow_first(k, names):
        if not first.is_set():
            first.set()
            time.sleep(0.4)  # longer than a quarter of the timeout, shorter than all of it
        return rig.constant_memory(names, period, n, [0.5, -0.5], trial_index=k)

    learner = rig.MemoryServer(ros_context, slow_first)
    spin(learner.node)  # its own thread: the slow answer must not stall the control loop
    _, controller = pair("oh_1988", **{"learner.timeout": 1.0})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE and finished.memory_trial_index == 1
    assert [request[0] for request in learner.requests] == [1, 1]
    record = read_trial_bag(finished.bag_path)
    assert record.custom_data["ilc.memory_status"] == "played"
    np.testing.assert_array_equal(record.trial.feedforward, np.tile([0.5, -0.5], (n, 1)))


def bag_messages(bag_path, *topic_names):
    """{topic: [decoded message]} of an MCAP trial bag, read with the independent mcap reader."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    found = {name: [] for name in topic_names}
    with open(next(pathlib.Path(bag_path).glob("*.mcap")), "rb") as stream:
        for _, channel, _, decoded in make_reader(
                stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                    topics=list(topic_names)):
            found[channel.topic].append(decoded)
    return found


def stamp_ns(message):
    return to_nanoseconds(message.header.stamp.sec, message.header.stamp.nanosec)


@pytest.mark.parametrize("use_sim_time", [False, True], ids=["wall_clock", "use_sim_time"])
def test_per_sample_messages_carry_the_joint_state_stamp_and_the_others_the_node_clock(
        pair, ros_context, spin, use_sim_time):
    """The rule of the controller's docstring: commands and per-step signals are stamped with the
    joint state they answer (the robot's time); trial_finished and memory_played (live and in the
    bag) with the node's ROS clock (simulation time under use_sim_time)."""
    probe = Node("stamp_probe", context=ros_context)
    memories, announced, commands, live_states = [], [], [], []
    probe.create_subscription(FeedforwardMemory, "ilc_controller/memory_played", memories.append,
                              topic_qos(topics.MEMORY_PLAYED))
    probe.create_subscription(TrialFinished, "trial_finished", announced.append, ANNOUNCE_QOS)
    # none lost to the probe
    everything = QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)
    probe.create_subscription(JointState, "effort_commands", commands.append, everything)
    probe.create_subscription(JointState, "joint_states", live_states.append, everything)
    spin(probe)
    sim, controller = pair("oh_1988", use_sim_time=use_sim_time)
    before = time.time_ns()
    finished = rig.run_one_trial(controller)
    after = time.time_ns()
    rig.wait_until(lambda: memories and announced, 10,
                   "memory_played and trial_finished at the probe")
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    bag = bag_messages(finished.bag_path, "/joint_states", "/effort_commands",
                       "/ilc_controller/reference", "/ilc_controller/tracking_error",
                       "/ilc_controller/memory_played")
    states = [stamp_ns(m) for m in bag["/joint_states"]]
    for name in ("/effort_commands", "/ilc_controller/reference",
                 "/ilc_controller/tracking_error"):
        assert [stamp_ns(m) for m in bag[name]] == states, name
    # live, as received: the trial's, and the hold's after it (between_trials.py), each the stamp
    # of a state
    sent = {stamp_ns(m) for m in list(commands)}
    assert sent and {stamp for stamp in sent if stamp <= states[-1]} <= set(states)
    rig.wait_until(lambda: sent <= {stamp_ns(m) for m in list(live_states)}, 10,
                   "the states the commands answer")
    memory_live, memory_bag = (stamp_ns(memories[-1]),
                               stamp_ns(bag["/ilc_controller/memory_played"][0]))
    announced_stamp = stamp_ns(announced[-1])
    assert memory_bag == memory_live and announced_stamp == stamp_ns(finished)
    if use_sim_time:  # the simulation clock: the trial's 1 s, not the wall clock
        assert 0 <= memory_live <= announced_stamp and 0 < announced_stamp < 10 * 10**9
    else:
        assert before <= memory_live <= announced_stamp <= after
    assert states[0] == 0  # the robot's time restarts at the reset, whatever the node's clock says


def set_parameters(call_service, client, **values):
    request = SetParameters.Request(parameters=[
        Parameter(name.replace("__", "."), value=value).to_parameter_msg()
        for name, value in values.items()])
    return call_service(client, request).results


def test_gains_set_at_run_time_are_checked_and_applied_at_the_next_trial_start(
        pair, ros_context, spin, call_service):
    _, controller = pair("oh_1988")
    probe = Node("parameter_probe", context=ros_context)
    spin(probe)
    client = probe.create_client(SetParameters, "/ilc_controller/set_parameters")
    for values, problem in (({"controller__kp": [1.0, 2.0, 3.0]}, "one per joint (2)"),
                            ({"controller__kp": "stiff"}, "must be a double or double[]"),
                            ({"controller__kd": -1.0}, "must be >= 0"),
                            ({"controller__effort_limit": 0.0}, "must be positive"),
                            ({"joints": ["a", "b"]}, "read-only"),
                            ({"sample_period": 0.001}, "read-only")):
        (result,) = set_parameters(call_service, client, **values)
        assert not result.successful and problem in result.reason, (values, result.reason)
    assert list(controller.get_parameter("controller.kp").value) == [300.0, 100.0]
    assert all(result.successful
               for result in set_parameters(call_service, client,
                                            controller__kp=[200.0, 80.0], controller__kd=5.0))
    tuned = {"controller.kp": [200.0, 80.0], "controller.kd": 5.0}
    first = read_trial_bag(rig.run_one_trial(controller).bag_path).trial
    assert controller.settings.kp == (200.0, 80.0) and controller.settings.kd == (5.0, 5.0)
    np.testing.assert_array_equal(first.position, direct_recording("oh_1988", tuned).position)
    original = direct_recording("oh_1988", {})
    # the gains did change the loop
    assert np.max(np.abs(first.position - original.position)) > 1e-4

    # a change made while a trial is under way waits for the next trial
    def start_then_set():
        controller.start_trial()
        results = controller.set_parameters([Parameter("controller.kp", value=[300.0, 100.0]),
                                             Parameter("controller.kd", value=[28.0, 6.0])])
        assert all(result.successful for result in results)
    task = controller.executor.create_task(start_then_set)
    rig.wait_until(lambda: controller.finished_count == 2, 60, "the second trial")
    assert task.done() and task.exception() is None
    second = read_trial_bag(controller.finished[-1].bag_path).trial
    np.testing.assert_array_equal(second.position, first.position)
    third = read_trial_bag(rig.run_one_trial(controller).bag_path).trial
    np.testing.assert_array_equal(third.position, original.position)


def test_a_silent_learner_aborts_the_trial_with_the_reason_when_the_fallback_is_wait(pair):
    sim, controller = pair("oh_1988", **{"learner.fallback": "wait", "learner.timeout": 0.5})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_ABORTED
    assert "did not answer within 0.5 s (learner.fallback wait)" in finished.abort_reason
    # nothing was played
    assert finished.bag_path.endswith("trial_0001_aborted") and sim.step_count == 0
    import yaml
    # a bag with no sample: its record says why
    custom = yaml.safe_load((pathlib.Path(finished.bag_path) / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]["custom_data"]
    assert custom["ilc.learner_fallback"] == "wait" and custom["ilc.n_recorded"] == "0"
    assert (custom["ilc.outcome"] == "aborted"
            and "learner.fallback wait" in custom["ilc.abort_reason"])
    with pytest.raises(TrialBagError, match="no messages"):
        read_trial_bag(finished.bag_path, allow_aborted=True)


def test_a_silent_learner_is_replaced_by_the_last_memory_played_when_the_fallback_is_hold(
        pair, ros_context):
    period, n = 2.5e-3, 401
    learner = rig.MemoryServer(ros_context, lambda k, names: rig.constant_memory(
        names, period, n, [0.5, -0.5], trial_index=k))
    _, controller = pair("oh_1988", learner=learner,
                         **{"learner.fallback": "hold", "learner.timeout": 0.5})
    first = rig.run_one_trial(controller)
    assert first.memory_trial_index == 1
    gone = controller.executor.create_task(lambda: learner.node.destroy_service(learner.service))
    rig.wait_until(gone.done, 10, "the learner's service to go")
    second = rig.run_one_trial(controller)
    assert second.outcome == second.OUTCOME_COMPLETE and second.memory_trial_index == 1
    record = read_trial_bag(second.bag_path)
    assert (record.custom_data["ilc.learner_fallback"] == "hold"
            and record.custom_data["ilc.memory_status"] == "played")
    assert "holding the memory of trial 1 played last" in record.custom_data["ilc.memory_reason"]
    np.testing.assert_array_equal(record.trial.feedforward, np.tile([0.5, -0.5], (n, 1)))
    np.testing.assert_array_equal(record.trial.position,
                                  read_trial_bag(first.bag_path).trial.position)
