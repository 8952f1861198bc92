"""Arms closed by a position servo, learned on their reference (the trajectory route's
scenarios): the 1988 two-link arm's TorqueLoop with position_reference injection (the PD tracks
q_d + mu with velocity qdot_d + mu'), certified on the servo loop per joint
(params/oh_bien_suh_1988_two_link_jtc.yaml); the 1992 elastic arm under controller.servo
position_servo (K_D on the error to the reference's velocity, no gravity terms), certified on
that loop (params/deluca_ulivi_1992_jtc.yaml). The papers' own scenarios are unchanged."""

import numpy as np
import pytest

from ilc_core import trajectories
from ilc_core.control import JointPD
from ilc_core.models.two_link_1988 import TwoLinkArm1988
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze
from ilc_core.scenario.learning_run import run_learning
from ilc_core.simulation import TorqueLoop, simulate_trial
from ilc_core.trial import ILCInputError, Memory
from ilc_test_support import PARAMS

SCENARIO = PARAMS / "oh_bien_suh_1988_two_link_jtc.yaml"
ELASTIC = PARAMS / "deluca_ulivi_1992_jtc.yaml"


def test_a_reference_offset_moves_the_servoed_arm_by_that_offset_at_rest():
    arm = TwoLinkArm1988()
    pd = JointPD([2000.0, 500.0], [80.0, 8.0], joint_names=arm.joint_names)
    loop = TorqueLoop(arm, pd=pd, sample_period=0.0025, injection="position_reference")
    start = np.array([0.0, -0.8])
    reference = trajectories.quintic_point_to_point(arm.joint_names, start, start, 0.1, 2.0,
                                                    0.0025)
    offset = np.array([0.01, -0.02])
    memory = Memory(arm.joint_names, 0.0025, np.tile(offset, (reference.n_samples, 1)),
                    injection="position_reference")
    still = simulate_trial(loop, reference, None)
    moved = simulate_trial(loop, reference, memory)
    # at rest the servo's stiffness sets where gravity leaves the arm; the offset shifts it
    np.testing.assert_allclose(moved.position[-1] - still.position[-1], offset, rtol=0.05)
    np.testing.assert_allclose(moved.command, reference.position + offset)
    with pytest.raises(ILCInputError, match="needs the PD"):
        TorqueLoop(arm, injection="position_reference")


def test_the_jtc_scenario_certifies_the_servo_loop_and_learns():
    scenario = load_scenario([SCENARIO])
    assert scenario.plant.loop.injection == "position_reference"
    assert set(scenario.plant.certificate_models["joint2"]) == {"servo_loop"}
    assert analyze(scenario).verdict == "converges"
    run = run_learning(scenario, trials=6)
    for joint in scenario.plant.joint_names:
        assert run.error_ratio(joint) < 0.05, run.error_ratio(joint)


def test_the_effort_scenario_of_the_same_arm_is_unchanged():
    scenario = load_scenario([PARAMS / "oh_bien_suh_1988_two_link.yaml"])
    assert scenario.plant.loop.injection == "effort"
    assert scenario.plant.certificate_models is None  # certified in the time domain


def test_the_elastic_arms_position_servo_is_certified_on_its_own_loop_and_learns():
    servo, paper = load_scenario([ELASTIC]), load_scenario([ELASTIC], ["controller.servo=paper"])
    assert servo.plant.loop.velocity_feedforward and not paper.plant.loop.velocity_feedforward
    kp, kd = 24000.0, 1800.0
    w_servo = servo.plant.certificate_models["joint1"]["linearised"]
    w_paper = paper.plant.certificate_models["joint1"]["linearised"]
    freqs = np.array([0.5, 5.0, 20.0])
    s = 2j * np.pi * freqs
    np.testing.assert_allclose(w_servo.frequency_response(freqs)
                               / w_paper.frequency_response(freqs), (kd * s + kp) / kp,
                               rtol=1e-9)
    assert analyze(servo).verdict == "converges"
    run = run_learning(servo, trials=4)
    for joint in servo.plant.joint_names:
        assert run.error_ratio(joint) < 0.2, run.error_ratio(joint)
    with pytest.raises(Exception, match="linearised at q = 0 only"):
        load_scenario([ELASTIC], ["plant.linearisation_point=[0.5, 0.0]"])


def test_the_papers_elastic_scenario_keeps_its_loop():
    scenario = load_scenario([PARAMS / "deluca_ulivi_1992.yaml"])
    assert not scenario.plant.loop.velocity_feedforward
    assert analyze(scenario, lifted=False).verdict == "may_diverge"  # as before: narrowed live
