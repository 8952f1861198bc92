"""The commands between trials without ROS: the hold law against the PD written out by hand, the
pace that leaves a lockstep simulator frozen, the modes, the release after a watchdog abort, and
the hand-over to the next trial (the last command answered first)."""

import numpy as np
import pytest

from ilc_controller.between_trials import PACE, BetweenTrials, BetweenTrialsMode
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.node_parameters import PARAMETERS
from ilc_core.models.elastic_1992 import ElasticArm1992

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 2.5e-3, 2_500_000
KP, KD, LIMIT = np.array([300.0, 100.0]), np.array([28.0, 6.0]), np.array([60.0, 30.0])
TARGET = np.array([0.3, -0.5])


def gravity(q):
    return np.array([15.0 * np.cos(q[0]), 5.0 * np.cos(q[0] + q[1])])


def joint_law(injection="effort"):
    return FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=KP, kd=KD, injection=injection,
                       effort_limit=LIMIT,
                       gravity=gravity)


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def holding(mode=BetweenTrialsMode.HOLD, law=None, target=TARGET, answer_timeout=0.5):
    """(BetweenTrials holding ``target`` after a trial whose last command answered the state
    stamped 1 s, its clock); the next state comes one period later."""
    clock = Clock()
    between = BetweenTrials(mode, PERIOD, answer_timeout, clock)
    between.commanded(1_000_000_000)
    between.hold(law or joint_law(), target)
    clock.now += PERIOD
    return between, clock


def test_nothing_is_commanded_before_the_first_trial_and_the_first_trial_takes_over_at_once():
    between = BetweenTrials(BetweenTrialsMode.HOLD, PERIOD, 0.5, Clock())
    assert between.answer(0, list(JOINTS), [0.0, -0.8], [0.0, 0.0]) is None
    between.stop()
    assert between.handed_over() and between.commands_sent == 0


def test_the_hold_is_the_pd_with_the_modelled_gravity_at_rest_without_feedforward_in_the_limit():
    between, clock = holding()
    q, qd = np.array([0.32, -0.47]), np.array([0.1, -0.2])
    command = between.answer(1_002_500_000, ["joint2", "extra", "joint1"], [q[1], 7.0, q[0]],
                             [qd[1], 0.0, qd[0]])
    np.testing.assert_allclose(command, KP * (TARGET - q) - KD * qd + gravity(q), rtol=1e-12)
    clock.now += PERIOD  # far from the target: the command is clipped to the effort limit
    far = np.array([-0.5, 0.5])
    command = between.answer(1_005_000_000, list(JOINTS), far.tolist(), [0.0, 0.0])
    np.testing.assert_array_equal(command,
                                  np.clip(KP * (TARGET - far) + gravity(far), -LIMIT, LIMIT))
    assert np.all(np.abs(command) == LIMIT) and between.commands_sent == 2


def test_position_reference_injection_holds_the_reference_itself_not_shifted_by_any_memory():
    between, _ = holding(law=joint_law("position_reference"))
    q = np.array([0.31, -0.5])
    command = between.answer(1_002_500_000, list(JOINTS), q.tolist(), [0.0, 0.0])
    np.testing.assert_allclose(command, KP * (TARGET - q) + gravity(q), rtol=1e-12)


def test_the_motor_pd_holds_the_link_position_feeding_back_the_motors():
    arm = ElasticArm1992()
    law = FeedbackLaw("motor_pd", JOINTS, ("motor1", "motor2"), ("motor1", "motor2"),
                      kp=[24000.0, 5300.0],
                      kd=[1800.0, 450.0], gravity=arm.gravity, stiffness=arm.stiffness)
    between, _ = holding(law=law)
    theta, theta_dot = np.array([0.31, -0.49]), np.array([0.2, -0.1])
    command = between.answer(1_002_500_000, ["joint1", "joint2", "motor1", "motor2"],
                             [9.0, 9.0, *theta],
                             [9.0, 9.0, *theta_dot])
    # eq. (2)-(3) at rest; the links (9) do not enter
    theta_d = TARGET + arm.gravity(TARGET) / arm.stiffness
    expected = np.array([24000.0, 5300.0]) * (theta_d - theta) \
        - np.array([1800.0, 450.0]) * theta_dot \
        + arm.gravity(TARGET)
    np.testing.assert_allclose(command, expected, rtol=1e-12)


def test_a_state_sooner_than_half_a_period_after_the_last_command_is_left_unanswered():
    """A lockstep simulator answers a command at once: it is not raced on between trials."""
    between, clock = holding()
    clock.now -= PERIOD  # the state answering the trial's last command, at once (lockstep)
    assert between.answer(1_002_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    clock.now += PERIOD  # a robot on its clock: one state a period, each answered
    assert between.answer(1_005_000_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is not None
    clock.now += 0.9 * PACE * PERIOD
    assert between.answer(1_007_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    assert between.commands_sent == 1


def test_zero_mode_sends_zeros_and_none_mode_sends_nothing():
    zero, _ = holding(BetweenTrialsMode.ZERO)
    np.testing.assert_array_equal(zero.answer(1_002_500_000, list(JOINTS), [0.0, 0.0], [1.0, 1.0]),
                                  [0.0, 0.0])
    nothing, _ = holding(BetweenTrialsMode.NONE)
    assert nothing.answer(1_002_500_000, list(JOINTS), [0.0, 0.0], [1.0, 1.0]) is None
    assert nothing.commands_sent == 0


def test_after_a_release_nothing_is_commanded_until_the_next_trial_has_ended():
    between, clock = holding()
    between.release()
    assert between.answer(1_002_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    # the next trial begins ... and ends before taking the robot (the learner was silent)
    between.stop()
    between.resume()
    clock.now += PERIOD
    assert between.answer(1_005_000_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    between.hold(joint_law(), TARGET)  # a trial that ran to its end
    assert between.answer(1_007_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is not None


def test_with_no_position_given_the_arm_is_held_where_the_next_state_finds_it():
    between, clock = holding(target=None)
    here, qd = np.array([0.1, -0.7]), np.array([0.3, 0.0])
    command = between.answer(1_002_500_000, list(JOINTS), here.tolist(), qd.tolist())
    # no P term: held where it is
    np.testing.assert_allclose(command, -KD * qd + gravity(here), rtol=1e-12)
    clock.now += PERIOD
    moved = here + 0.01
    command = between.answer(1_005_000_000, list(JOINTS), moved.tolist(), [0.0, 0.0])
    np.testing.assert_allclose(command, KP * (here - moved) + gravity(moved), rtol=1e-12)
    np.testing.assert_array_equal(between.target, here)


def test_a_state_it_cannot_use_is_left_unanswered():
    between, clock = holding()
    assert between.answer(1_002_500_000, ["joint1"], [0.0], [0.0]) is None  # joint2 missing
    assert between.answer(1_002_500_000, list(JOINTS), [np.nan, 0.0], [0.0, 0.0]) is None
    assert between.answer(1_002_500_000, list(JOINTS), [0.0], [0.0, 0.0]) is None
    assert between.answer(1_002_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is not None


def test_the_next_trial_takes_over_once_the_last_command_is_answered_by_a_later_state():
    between, clock = holding()
    assert between.answer(1_002_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is not None
    between.stop()
    assert not between.handed_over()
    clock.now += PERIOD
    # the state it answered, published again (a lockstep simulator on a new subscriber): not the
    # answer
    assert between.answer(1_002_500_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    assert not between.handed_over()
    # stopped
    assert between.answer(1_005_000_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0]) is None
    assert between.handed_over() and between.commands_sent == 1


def test_states_older_than_the_last_command_do_not_answer_it_and_a_silent_robot_is_waited_for():
    between, clock = holding(answer_timeout=0.5)
    # stamped later, but before ...
    between.answer(5_000_000_000, list(JOINTS), TARGET.tolist(), [0.0, 0.0])
    between.commanded(2_500_000)  # ... the trial's last command (the clock restarted at a reset)
    between.stop()
    assert not between.handed_over()
    clock.now += 0.49
    assert not between.handed_over()
    clock.now += 0.02
    assert between.handed_over()


def test_the_parameter_defaults_to_hold_and_offers_the_three_modes():
    spec = PARAMETERS["between_trials.mode"]
    assert spec.default == "hold" and tuple(spec.choices) == ("hold", "zero", "none")
    with pytest.raises(ValueError):
        BetweenTrialsMode("brake")
