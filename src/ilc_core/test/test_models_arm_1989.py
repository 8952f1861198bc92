"""The 1989 geared arm: exact discretisation, closed forms, transfer functions."""
import math

import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

from ilc_core.models import POSITION_LSB, VELOCITY_LSB, Arm1989, Arm1989Parameters


def test_torque_gains_and_defaults_from_table_1():
    p = Arm1989Parameters()
    np.testing.assert_allclose(p.kp, [22.7 * 45.7, 47.2 * 27.5])
    np.testing.assert_allclose(p.kd, [20.4 * 45.7, 12.3 * 27.5])
    assert p.sample_period == pytest.approx(400e-6) and p.is_linear
    assert POSITION_LSB == pytest.approx(2 * math.pi / 65536)
    assert VELOCITY_LSB == pytest.approx(1 / 2048)


def test_exact_discretisation_equals_scipy_cont2discrete():
    arm = Arm1989()
    phi, gamma = arm.discretize()
    for j in range(2):
        a = np.array([[0, 1], [0, -arm.damping[j] / arm.inertia[j]]])
        b = np.array([[0], [1 / arm.inertia[j]]])
        ad, bd, *_ = signal.cont2discrete((a, b, np.eye(2), np.zeros((2, 1))), 400e-6,
                                          method="zoh")
        np.testing.assert_allclose(phi[j], ad, rtol=1e-13, atol=1e-16)
        np.testing.assert_allclose(gamma[j], bd[:, 0], rtol=1e-12)


def test_free_response_follows_the_closed_form():
    arm = Arm1989()
    state = np.array([0.2, -0.1, 0.5, -0.3])
    n_steps = 5000
    for _ in range(n_steps):
        state = arm.step(state, np.zeros(2))
    t = n_steps * 400e-6
    tau = arm.inertia / arm.damping
    expected_velocity = np.array([0.5, -0.3]) * np.exp(-t / tau)
    expected_position = np.array([0.2, -0.1]) + np.array([0.5,
                                                          -0.3]) * tau * (1 - np.exp(-t / tau))
    np.testing.assert_allclose(state[2:], expected_velocity, rtol=1e-11)
    np.testing.assert_allclose(state[:2], expected_position, rtol=1e-11)


def test_held_torque_step_matches_a_tight_ode_solution():
    arm = Arm1989()
    state, torque = np.array([0.0, 0.3, 0.1, 0.0]), np.array([50.0, -20.0])
    stepped = state
    for _ in range(100):
        stepped = arm.step(stepped, torque)
    solution = solve_ivp(lambda t, x: arm.derivatives(x, torque, t), (0, 0.04), state, rtol=1e-12,
                         atol=1e-14)
    np.testing.assert_allclose(stepped, solution.y[:, -1], rtol=1e-9, atol=1e-12)


def test_closed_loop_transfer_is_pc_over_one_plus_pc():
    arm = Arm1989()
    for j in range(2):
        p_num, p_den = arm.plant_transfer(j)
        c_num = np.array([arm.parameters.kd[j], arm.parameters.kp[j]])
        num, den = np.polymul(p_num, c_num), np.polyadd(p_den, np.polymul(p_num, c_num))
        w_num, w_den = arm.closed_loop_transfer(j)
        np.testing.assert_allclose(w_num, num)
        np.testing.assert_allclose(w_den, den)
        f_num, f_den = arm.feedforward_transfer(j)
        np.testing.assert_allclose(f_den, den)


def test_residual_gravity_is_the_gradient_of_a_potential_with_upright_maximum():
    arm = Arm1989(Arm1989Parameters(residual_gravity=(30.0, 10.0)))

    def potential(q):
        return 30.0 * np.cos(q[0]) + 10.0 * np.cos(q[0] + q[1])

    q, h = np.array([0.4, -0.9]), 1e-6
    gradient = [(potential(q + h * e) - potential(q - h * e)) / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(arm.gravity(q), gradient, rtol=1e-7)
    # at the upright configuration (q = 0) the residual load vanishes
    np.testing.assert_allclose(arm.gravity(np.zeros(2)), 0.0, atol=1e-15)


def test_static_friction_holds_a_resting_joint_until_breakaway():
    arm = Arm1989(Arm1989Parameters(coulomb_friction=(5.0, 5.0), static_friction=(20.0, 20.0)))
    state = np.zeros(4)
    held = arm.step(state, np.array([15.0, 25.0]))
    assert held[0] == 0.0 and held[2] == 0.0
    assert held[1] > 0.0 and held[3] > 0.0
    # Coulomb friction opposes the motion and stops, never reverses, a coasting joint
    coasting = np.array([0.0, 0.0, 1e-3, -1e-3])
    for _ in range(200):
        coasting = arm.step(coasting, np.zeros(2))
    np.testing.assert_allclose(coasting[2:], 0.0, atol=0.0)


def test_quantised_measurements_sit_on_the_converter_grid():
    arm = Arm1989(Arm1989Parameters(position_resolution=POSITION_LSB,
                                    velocity_resolution=VELOCITY_LSB))
    state = np.array([0.123456, -1.0, 0.87654, 0.00011])
    q, v = arm.measure(state)
    np.testing.assert_allclose(q / POSITION_LSB, np.round(q / POSITION_LSB), atol=1e-9)
    assert np.all(np.abs(q - state[:2]) <= POSITION_LSB / 2)
    assert np.all(np.abs(v - state[2:]) <= VELOCITY_LSB / 2)
    assert v[1] == 0.0
