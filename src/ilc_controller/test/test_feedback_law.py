"""The feedback laws and the two injection points, against the equations written out by hand."""

import numpy as np
import pytest

from ilc_controller.feedback_law import FeedbackLaw
from ilc_core.models.elastic_1992 import ElasticArm1992
from ilc_core.trial import ILCInputError

JOINTS = ("joint2", "joint3")


def compute(law, q_d, qd_d, q, qd, v, q_m=None, qd_m=None):
    feedback, command = np.empty(law.n_joints), np.empty(law.n_joints)
    law.compute(np.array(q_d), np.array(qd_d), np.array(q), np.array(qd),
                np.array(q if q_m is None else q_m), np.array(qd if qd_m is None else qd_m),
                np.array(v),
                feedback, command)
    return feedback, command


def test_joint_pd_is_eq14_and_effort_injection_adds_the_memory_after_it():
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[1000.0, 1300.0], kd=[900.0, 340.0])
    feedback, command = compute(law, [0.5, -0.2], [1.0, 0.0], [0.4, -0.25], [0.8, 0.1],
                                [3.0, -7.0])
    expected = np.array([1000 * 0.1 + 900 * 0.2, 1300 * 0.05 + 340 * -0.1])
    np.testing.assert_allclose(feedback, expected, rtol=1e-12)
    np.testing.assert_allclose(command, expected + [3.0, -7.0], rtol=1e-12)


def test_position_injection_shifts_the_reference_the_pd_tracks_and_adds_no_effort():
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[100.0, 50.0], kd=[10.0, 5.0],
                      injection="position_reference")
    feedback, command = compute(law, [0.5, 0.0], [0.0, 0.0], [0.5, 0.0], [0.0, 0.0], [0.01, -0.02])
    np.testing.assert_allclose(feedback, [1.0, -1.0], rtol=1e-12)  # K_P mu
    np.testing.assert_array_equal(command, feedback)


def test_gravity_compensation_and_the_limit_clip_the_total_command():
    gravity = lambda q: np.array([10.0, -20.0])  # noqa: E731
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[100.0, 100.0], kd=[0.0, 0.0],
                      gravity=gravity,
                      effort_limit=[50.0, 25.0])
    feedback, command = compute(law, [0.1, 0.0], [0, 0], [0, 0], [0, 0], [45.0, 0.0])
    np.testing.assert_allclose(feedback, [20.0, -20.0])
    np.testing.assert_allclose(command, [50.0, -20.0])
    assert law.saturated.tolist() == [True, False]


def test_motor_pd_feeds_back_motors_only_and_the_memory_shifts_the_link_reference_before_gravity():
    arm = ElasticArm1992()
    law = FeedbackLaw("motor_pd", ("joint1", "joint2"), ("motor1", "motor2"), ("motor1", "motor2"),
                      kp=[24000.0, 5300.0], kd=[1800.0, 450.0], injection="position_reference",
                      gravity=arm.gravity, stiffness=arm.stiffness)
    q_d, mu = np.array([0.3, 0.4]), np.array([0.01, -0.02])
    theta, theta_dot = np.array([0.31, 0.38]), np.array([0.5, -0.1])
    _, command = compute(law, q_d, [9.0, 9.0], [99.0, 99.0], [99.0, 99.0], mu, theta, theta_dot)
    shifted = q_d + mu  # eq. (2)-(3) with v = q_d + mu; the link state (99) must not enter
    theta_d = shifted + arm.gravity(shifted) / arm.stiffness
    expected = np.array([24000.0, 5300.0]) * (theta_d - theta) \
        - np.array([1800.0, 450.0]) * theta_dot \
        + arm.gravity(shifted)
    np.testing.assert_allclose(command, expected, rtol=1e-12)


def test_mismatched_joint_lists_and_gains_are_refused_by_name():
    with pytest.raises(ILCInputError, match="actuated joints"):
        FeedbackLaw("joint_pd", JOINTS, ("joint2",), JOINTS, kp=1.0, kd=1.0)
    with pytest.raises(ILCInputError, match="2 names for 3 gains"):
        FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[1.0, 2.0, 3.0], kd=1.0)
    with pytest.raises(ILCInputError, match="controller.type"):
        FeedbackLaw("pid", JOINTS, JOINTS, JOINTS, kp=1.0, kd=1.0)


def test_the_laws_are_registered_by_controller_type_and_say_what_they_need_of_the_model():
    from ilc_controller.feedback_law import CONTROLLER_TYPES, LAWS, ControllerType

    assert (
        CONTROLLER_TYPES == ("joint_pd", "motor_pd") and ControllerType("motor_pd") == "motor_pd"
    )
    assert not LAWS["joint_pd"].needs_stiffness and LAWS["motor_pd"].needs_stiffness
    with pytest.raises(
        ILCInputError, match="motor_pd needs the link gravity e1.q. and the joint stiffness"
    ):
        FeedbackLaw("motor_pd", JOINTS, JOINTS, JOINTS, kp=1.0, kd=1.0, gravity=lambda q: q)
    law = FeedbackLaw(
        ControllerType.JOINT_PD, JOINTS, JOINTS, JOINTS, kp=[1.0, 1.0], kd=[1.0, 1.0]
    )
    assert law.controller_type == "joint_pd"
