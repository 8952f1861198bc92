"""Compliant drives: the torque reaching a joint through w^2/(s^2 + 2 zeta w s + w^2), against
the closed-form step response, and what that torque does to the arm."""

import math

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

from sim_bridge.elastic import (CompliantDrives, TransmissionMode, _matrix_exponential,
                                transmission_modes)
from sim_bridge.errors import SimulatorInputError
from sim_bridge.physics import ArmSimulator

PERIOD = 400e-6
W, ZETA = 2 * math.pi * 30.0, 0.05


def step_response(t):
    """Unit step through one mode, written out (not shared with the code under test)."""
    damped = W * math.sqrt(1 - ZETA ** 2)
    return 1 - np.exp(-ZETA * W * t) * (np.cos(damped * t)
                                        + ZETA / math.sqrt(1 - ZETA ** 2) * np.sin(damped * t))


def run(simulator, commands):
    samples = []
    for command in commands:
        simulator.set_efforts(dict(zip(simulator.actuated_joint_names, command)))
        samples.append(simulator.step())
    return samples


def test_the_published_effort_is_the_step_response_of_the_mode():
    modes = transmission_modes(["joint2", "joint3"], [30.0], [ZETA])
    with ArmSimulator("deluca_1989", transmission_modes=modes, gravity=(0.0, 0.0, 0.0),
                      substeps=2) as simulator:
        samples = run(simulator, [(100.0, -50.0)] * 1500)
    efforts = np.array([sample.efforts for sample in samples])
    expected = step_response(np.arange(1, 1501) * PERIOD)
    np.testing.assert_allclose(efforts[:, 0], 100.0 * expected, atol=1e-9)
    np.testing.assert_allclose(efforts[:, 1], -50.0 * expected, atol=1e-9)
    assert efforts[:, 0].max() > 180.0   # the 30 Hz mode overshoots by 85 %: not a low pass of u


def test_the_joint_receives_the_modes_torque_averaged_over_each_step():
    """The compliant arm moves exactly as the rigid arm commanded with the step-averaged torque of
    the mode (computed here by quadrature of the closed-form response)."""
    modes = transmission_modes(["joint2"], [30.0], [ZETA])
    averages = [100.0 * scipy.integrate.quad(step_response, k * PERIOD, (k + 1) * PERIOD,
                                             epsabs=1e-14)[0] / PERIOD
                for k in range(600)]
    with ArmSimulator("deluca_1989", transmission_modes=modes,
                      gravity=(0.0, 0.0, 0.0)) as compliant, \
            ArmSimulator("deluca_1989", gravity=(0.0, 0.0, 0.0)) as rigid:
        moved = run(compliant, [(100.0, 0.0)] * 600)
        reference = run(rigid, [(average, 0.0) for average in averages])
    np.testing.assert_allclose([sample.positions for sample in moved],
                               [sample.positions for sample in reference], rtol=1e-9, atol=1e-13)
    assert moved[-1].velocities[0] > 0.0


def test_no_modes_changes_nothing_and_a_reset_brings_the_modes_to_rest():
    commands = np.random.default_rng(2).uniform(-200.0, 200.0, (300, 2))
    with ArmSimulator("deluca_1989") as plain, \
            ArmSimulator("deluca_1989", transmission_modes=()) as empty:
        for a, b in zip(run(plain, commands), run(empty, commands)):
            np.testing.assert_array_equal(a.positions, b.positions)
            np.testing.assert_array_equal(a.efforts, b.efforts)
    modes = transmission_modes(["joint2", "joint3"], [30.0, 55.0], [0.05, 0.1])
    with ArmSimulator("deluca_1989", transmission_modes=modes) as simulator:
        first = run(simulator, commands)
        simulator.reset()
        again = run(simulator, commands)
        assert simulator.robot_info()["transmission_modes"][1] == {"joint": "joint2",
                                                                   "frequency_hz": 55.0,
                                                                   "damping": 0.1}
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.positions, b.positions)
        np.testing.assert_array_equal(a.efforts, b.efforts)


def test_the_elastic_arm_takes_modes_on_its_motors_only():
    with ArmSimulator("deluca_ulivi_1992_elastic",
                      transmission_modes=transmission_modes(["motor1"], [40.0], [0.1])):
        pass
    with pytest.raises(SimulatorInputError, match=r"\['joint1'\].*take no effort"):
        ArmSimulator("deluca_ulivi_1992_elastic",
                     transmission_modes=transmission_modes(["joint1"], [40.0], [0.1]))
    with pytest.raises(ValueError, match="damping must be positive"):
        TransmissionMode("joint2", 30.0, 0.0)
    with pytest.raises(ValueError, match="1 frequencies but 2 dampings"):
        transmission_modes(["joint2"], [30.0], [0.05, 0.1])


def test_the_drive_matrices_are_the_exact_zero_order_hold():
    drives = CompliantDrives(transmission_modes(["a"], [30.0, 70.0], [0.05, 0.3]), ["a"], PERIOD)
    phi, gamma = drives._blocks[0][:2]
    w1, w2 = 2 * math.pi * 30.0, 2 * math.pi * 70.0
    a = np.array([[0, 1, 0, 0], [-w1 ** 2, -2 * 0.05 * w1, 0, 0], [0, 0, 0, 1],
                  [w2 ** 2, 0, -w2 ** 2, -2 * 0.3 * w2]])
    augmented = np.zeros((5, 5))
    augmented[:4, :4], augmented[1, 4] = a, w1 ** 2
    exact = scipy.linalg.expm(augmented * PERIOD)
    np.testing.assert_allclose(phi, exact[:4, :4], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(gamma, exact[:4, 4], rtol=1e-12, atol=1e-12)
    matrix = np.random.default_rng(0).standard_normal((6, 6)) * 4.0
    np.testing.assert_allclose(_matrix_exponential(matrix), scipy.linalg.expm(matrix), rtol=1e-11)
