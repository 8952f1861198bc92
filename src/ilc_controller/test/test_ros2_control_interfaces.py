"""The controller against a ros2_control arm without ROS: the forward_command_controller's
Float64MultiArray in its joints' order, joint_states in any order with extra joints and without
velocities (derived by a backward difference on the stamps), in a trial and between trials, and
the bag's word on where the velocities came from."""

import numpy as np
import pytest
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray

from ilc_controller.between_trials import BetweenTrials, BetweenTrialsMode
from ilc_controller.command_output import (CommandInterface, command_order, commands_topic,
                                           forward_command_data)
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.feedforward import zero_memory
from ilc_controller.joint_state_input import (DERIVATION_KEY, MAX_GAP, VELOCITY_SOURCE_KEY,
                                              BackwardDifference)
from ilc_controller.settings import build_controller
from ilc_controller.trial_loop import TrialLoop
from ilc_core import trajectories
from ilc_formats.parameter_files import ParameterError
from ilc_ros.joint_states import Float64ArrayWriter

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 2.5e-3, 2_500_000
KP, KD = np.array([300.0, 100.0]), np.array([28.0, 6.0])
BASE = {"joints": ["joint2", "joint3"], "sample_period": 0.0004,
        "reference.type": "deluca_1989_fig5",
        "controller.kp": [100.0, 50.0], "controller.kd": [10.0, 5.0]}


# ------------------------------------------------------------------ the commands
def test_the_forward_command_holds_each_effort_at_its_joints_place_in_the_controllers_order():
    actuated = ("joint1", "joint2", "joint3")
    order = command_order(actuated, ("joint3", "joint1", "joint2"))
    row = np.array([1.5, -2.0, 7.25])  # actuated order: joint1, joint2, joint3
    data = forward_command_data(row, order)
    np.testing.assert_array_equal(data, [7.25, 1.5, -2.0])
    message = deserialize_message(Float64ArrayWriter(3).write(data), Float64MultiArray)
    assert list(message.data) == [7.25, 1.5, -2.0]
    assert list(message.layout.dim) == [] and message.layout.data_offset == 0
    with pytest.raises(ValueError, match="expected 3 values, got 2"):
        Float64ArrayWriter(3).write([1.0, 2.0])


@pytest.mark.parametrize("joints, problem", [
    (("joint1", "joint2"), r"missing \['joint3'\]"),
    (("joint1", "joint2", "joint3", "joint4"), r"not actuated \['joint4'\]"),
    (("joint1", "joint1", "joint2", "joint3"), "a joint named twice"),
])
def test_a_forward_controller_that_does_not_claim_each_actuated_joint_once_is_refused(joints,
                                                                                      problem):
    with pytest.raises(ParameterError, match=problem):
        command_order(("joint1", "joint2", "joint3"), joints)


def test_the_command_parameters_default_to_effort_commands_and_the_actuated_joints_in_force():
    built = build_controller(dict(BASE))
    s = built.settings
    assert s.command_interface is CommandInterface.EFFORT_COMMANDS
    assert s.command_joints == ("joint2", "joint3") == s.actuated_joints
    assert built.in_force["command.joints"] == ["joint2", "joint3"]
    forward = build_controller(dict(BASE, **{
        "command.interface": "forward_command_controller", "command.controller": "/arm_effort/",
        "command.joints": ["joint3", "joint2"]})).settings
    assert forward.command_interface is CommandInterface.FORWARD_COMMAND_CONTROLLER
    assert forward.command_joints == ("joint3", "joint2")
    assert commands_topic(forward.command_controller) == "arm_effort/commands"  # relative


@pytest.mark.parametrize("overrides, problem", [
    ({"command.interface": "position_commands"}, "command.interface"),
    ({"command.joints": ["joint2"]}, r"command.joints.*missing \['joint3'\]"),
    ({"command.controller": "effort controller"}, "command.controller"),
])
def test_bad_command_parameters_name_the_parameter(overrides, problem):
    with pytest.raises(ParameterError, match=problem):
        build_controller(dict(BASE, **overrides))


# ------------------------------------------------------------------ the velocities
def test_the_backward_difference_is_exact_on_a_ramp_and_restarts_at_zero_where_it_must():
    derive = BackwardDifference(PERIOD)
    names = ["a", "b"]
    slope = np.array([0.4, -1.5])  # rad/s
    assert not np.any(derive.velocities(5 * PERIOD_NS, names, [1.0, 2.0]))  # first: 0 rad/s
    for k in range(6, 10):
        q = np.array([1.0, 2.0]) + slope * (k - 5) * PERIOD
        np.testing.assert_allclose(derive.velocities(k * PERIOD_NS, names, q), slope, rtol=1e-9)
    # a state one period and a half after: the stamps say how long
    q = q + slope * 1.5 * PERIOD
    np.testing.assert_allclose(derive.velocities(int(10.5 * PERIOD_NS), names, q), slope,
                               rtol=1e-9)
    # the clock restarted (a reset), a long silence, other joints: a new sequence
    assert not np.any(derive.velocities(0, names, [0.0, 0.0]))
    assert not np.any(derive.velocities((MAX_GAP + 1) * PERIOD_NS, names, [0.1, 0.1]))
    assert not np.any(derive.velocities((MAX_GAP + 2) * PERIOD_NS, ["b", "a"], [0.1, 0.1]))
    # the same names in a new list are the same joints
    np.testing.assert_allclose(derive.velocities((MAX_GAP + 3) * PERIOD_NS, ["b", "a"],
                                                 [0.1 + 0.4 * PERIOD, 0.1]), [0.4, 0.0])


def make_loop(n=41):
    reference = trajectories.quintic_point_to_point(JOINTS, [0.0, -0.8], [0.2, -0.6], 0.08,
                                                    (n - 1) * PERIOD, PERIOD)
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=KP, kd=KD)
    choice = zero_memory(JOINTS, PERIOD, reference.n_samples, "effort", 1, "none", "test")
    return TrialLoop(law, reference, choice, 1)


def arm_motion(n):
    """Positions of joint1, joint2 along a smooth motion off the reference, and their
    velocities."""
    t = np.arange(n) * PERIOD
    position = np.stack([0.1 * np.sin(9.0 * t), -0.8 + 0.05 * t ** 2], axis=1)
    velocity = np.stack([0.9 * np.cos(9.0 * t), 0.1 * t], axis=1)
    return position, velocity


def test_a_broadcasters_states_shuffled_with_an_extra_joint_and_no_velocity_drive_the_pd():
    """Names in another order with a gripper the law does not know (NaN: it has no state
    interfaces), no velocity array: the PD gets each joint by name and the backward difference
    of the positions; sample 0 at rest."""
    measured, derived = make_loop(), make_loop()
    position, velocity = arm_motion(measured.n_samples)
    names = ["gripper", "joint2", "joint1"]
    commands = []
    for n in range(measured.n_samples):
        stamp = n * PERIOD_NS
        measured.step(stamp, list(JOINTS), position[n], velocity[n])
        q = [np.nan, position[n, 1], position[n, 0]]
        commands.append(derived.step(stamp, names, q, ()).copy())
    assert derived.finished and measured.velocity_source == "measured"
    np.testing.assert_array_equal(derived.position, measured.position)
    backward = np.vstack([[0.0, 0.0], np.diff(position, axis=0) / PERIOD])
    np.testing.assert_allclose(derived.velocity, backward, rtol=1e-9, atol=1e-12)
    # what the PD computed from them: K_P e + K_D (qdot_d - qdot) with the derived qdot
    expected = (KP * (derived.reference.position - position)
                + KD * (derived.reference.velocity - backward))
    np.testing.assert_allclose(np.array(commands), expected, rtol=1e-9, atol=1e-9)
    # the difference lags half a sample: within the largest acceleration (0.1 x 9^2 rad/s^2 of
    # joint1) x T / 2 of the truth
    assert np.max(np.abs(derived.velocity[1:] - velocity[1:])) < 8.1 * PERIOD / 2 * 1.01
    recording = derived.recording()
    assert recording.extra_custom_data[VELOCITY_SOURCE_KEY] == "derived"
    assert "backward difference" in recording.extra_custom_data[DERIVATION_KEY]
    assert measured.recording().extra_custom_data[VELOCITY_SOURCE_KEY] == "measured"
    assert DERIVATION_KEY not in measured.recording().extra_custom_data


def test_a_trial_whose_states_change_form_says_its_velocities_are_mixed():
    loop = make_loop()
    position, velocity = arm_motion(loop.n_samples)
    for n in range(loop.n_samples):
        loop.step(n * PERIOD_NS, list(JOINTS), position[n], velocity[n] if n % 2 else ())
    assert loop.recording().extra_custom_data[VELOCITY_SOURCE_KEY] == "mixed"


def test_between_trials_the_hold_runs_on_a_broadcasters_states_too():
    """No velocities and an extra joint that is not finite: the hold still commands the PD, its
    velocity derived from the states since the hold began (the first one at rest)."""
    clock = [100.0]
    between = BetweenTrials(BetweenTrialsMode.HOLD, PERIOD, 0.5, lambda: clock[0])
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=KP, kd=KD)
    target = np.array([0.3, -0.5])
    between.commanded(0)
    between.hold(law, target)
    names = ["joint2", "gripper", "joint1"]
    q0, q1 = np.array([0.31, -0.52]), np.array([0.312, -0.521])
    clock[0] += PERIOD
    first = between.answer(PERIOD_NS, names, [q0[1], np.nan, q0[0]], ())
    np.testing.assert_allclose(first, KP * (target - q0))  # at rest: no damping yet
    clock[0] += PERIOD
    second = between.answer(2 * PERIOD_NS, names, [q1[1], np.nan, q1[0]], ())
    np.testing.assert_allclose(second, KP * (target - q1) - KD * (q1 - q0) / PERIOD, rtol=1e-9)
    # a new hold starts a new sequence: its first state is at rest again
    between.hold(law, target)
    clock[0] += PERIOD
    again = between.answer(3 * PERIOD_NS, names, [q1[1], np.nan, q1[0]], ())
    np.testing.assert_allclose(again, KP * (target - q1))


# ------------------------------------------------------------------ the bag
def test_a_trial_on_a_broadcasters_states_is_written_and_read_back_and_says_so(tmp_path):
    """The states kept as received (reversed, a gripper, no velocities), the first one
    serialized by rclpy (the reset's answer: rclpy pads it with 8 bytes that rosbags refuses):
    the bag is read back by name, without velocities, and says they were derived."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from ilc_controller.bags import exact_states, write_bag
    from ilc_core.trial_bag import read_trial_bag
    from ilc_formats.joint_state_cdr import JointStateWriter

    loop = make_loop()
    position, _ = arm_motion(loop.n_samples)
    names = ["joint2", "gripper", "joint1"]
    writer = JointStateWriter(names, (3, 0, 3))
    for n in range(loop.n_samples):
        q = [position[n, 1], 0.5, position[n, 0]]
        if n == 0:
            message = JointState(name=names, position=q, velocity=[], effort=[0.0] * 3)
            raw = serialize_message(message)
        else:
            raw = writer.write(0, n * PERIOD_NS, q, (), [0.0] * 3)
        loop.step(n * PERIOD_NS, names, q, (), raw)
    recording = loop.hand_over()
    trimmed = exact_states(recording.joint_states_raw)
    assert len(recording.joint_states_raw[0]) == len(trimmed[0]) + 8  # rclpy's padding, cut
    assert all(a is b for a, b in zip(recording.joint_states_raw[1:], trimmed[1:]))
    record = read_trial_bag(write_bag(tmp_path, recording, "mcap"))
    assert record.trial.joint_names == JOINTS and record.trial.velocity is None
    np.testing.assert_array_equal(record.trial.position, position)
    assert record.custom_data[VELOCITY_SOURCE_KEY] == "derived"
    np.testing.assert_array_equal(record.trial.feedback_effort, recording.feedback_effort)
