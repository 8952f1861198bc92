"""Oh, Bien & Suh 1988 two-link arm: signs of eq. (27), energy, closed forms."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ilc_core.models import (MODELED_PARAMETERS, TRUE_PARAMETERS, TwoLink1988Parameters,
                             TwoLinkArm1988, integrate_step)
from ilc_core.trial import ILCInputError

ARM = TwoLinkArm1988()


def test_inertia_is_eq_27():
    m1 = m2 = 2.0
    length = 0.5
    for theta2 in (0.0, 0.7, -2.0):
        c2 = math.cos(theta2)
        expected = np.array([[m1 * length * length / 3 + 4 * m2 * length * length / 3
                              + m2 * c2 * length * length,
                              m2 * length * length / 3 + m2 * c2 * length * length / 2],
                             [m2 * length * length / 3 + m2 * c2 * length * length / 2,
                              m2 * length * length / 3]])
        np.testing.assert_allclose(ARM.inertia([0.3, theta2]), expected)
        assert np.all(np.linalg.eigvalsh(expected) > 0)


def test_gravity_is_the_gradient_of_the_potential_and_points_to_positive_angles():
    theta, h = np.array([0.3, -0.8]), 1e-6
    gradient = [(ARM.potential_energy(theta + h * e) - ARM.potential_energy(theta - h * e))
                / (2 * h) for e in np.eye(2)]
    np.testing.assert_allclose(ARM.gravity(theta), gradient, rtol=1e-7)
    # horizontal arm at rest: gravity accelerates theta1 positively (positive angles point down)
    assert ARM.forward_dynamics(np.zeros(2), np.zeros(2), np.zeros(2))[0] > 0


def test_derived_coriolis_equals_christoffel_symbols_of_d():
    theta, omega, h = np.array([0.2, 0.9]), np.array([1.3, -0.7]), 1e-6
    dD = [(ARM.inertia(theta + h * e) - ARM.inertia(theta - h * e)) / (2 * h) for e in np.eye(2)]
    christoffel = np.zeros(2)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                christoffel[i] += 0.5 * (dD[k][i, j] + dD[j][i, k]
                                         - dD[i][j, k]) * omega[j] * omega[k]
    np.testing.assert_allclose(ARM.coriolis(theta, omega), christoffel, rtol=1e-7)
    printed = TwoLinkArm1988(coriolis="as_printed").coriolis(theta, omega)
    assert not np.allclose(printed, christoffel, rtol=1e-3)


def conserved_energy_drift(arm, steps=4000, h=2.5e-4):
    state = np.array([0.3, 0.5, 2.0, -3.0])
    energy = arm.energy(state)
    for k in range(steps):
        state = integrate_step(arm.derivatives, state, np.zeros(2), k * h, h, "rk4")
    return abs(arm.energy(state) - energy) / abs(energy)


def test_energy_is_conserved_with_the_derived_sign_only():
    no_gravity = TwoLink1988Parameters(gravity=0.0)
    assert conserved_energy_drift(TwoLinkArm1988(no_gravity)) < 1e-9
    assert conserved_energy_drift(ARM) < 1e-9
    assert conserved_energy_drift(TwoLinkArm1988(no_gravity, coriolis="as_printed")) > 1e-3


def test_small_oscillation_of_a_single_rod_hanging_down():
    """With link 2 massless the arm is a uniform rod: omega = sqrt(3 g / (2 l)) about
    theta1 = +pi/2."""
    rod = TwoLinkArm1988(TwoLink1988Parameters(mass1=2.0, mass2=1e-9, length=0.5))
    omega = math.sqrt(3 * 9.81 / (2 * 0.5))
    amplitude, h = 1e-3, 1e-3
    state = np.array([math.pi / 2 + amplitude, 0.0, 0.0, 0.0])
    t_end = 2 * math.pi / omega
    steps = int(round(t_end / h))
    for k in range(steps):
        state = integrate_step(rod.derivatives, state, np.zeros(2), k * h, h, "rk4")
    expected = math.pi / 2 + amplitude * math.cos(omega * steps * h)
    assert state[0] == pytest.approx(expected, abs=1e-8)


def test_forward_and_inverse_dynamics_are_inverse_and_match_solve_ivp():
    rng = np.random.default_rng(4)
    theta, omega, alpha = rng.normal(size=(3, 50, 2))
    torque = ARM.inverse_dynamics(theta, omega, alpha)
    np.testing.assert_allclose(ARM.forward_dynamics(theta, omega, torque), alpha, rtol=1e-10,
                               atol=1e-10)
    np.testing.assert_allclose(ARM.derivatives(np.r_[theta[0], omega[0]], torque[0])[2:], alpha[0],
                               rtol=1e-10)
    start, tau = np.array([0.0, -0.8, 0.0, 0.0]), np.array([1.0, -0.5])
    exact = solve_ivp(lambda t, x: ARM.derivatives(x, tau, t), (0, 1.0), start, rtol=1e-12,
                      atol=1e-12).y[:, -1]
    x = start
    for k in range(1000):
        x = integrate_step(ARM.derivatives, x, tau, k * 1e-3, 1e-3, "rk4")
    np.testing.assert_allclose(x, exact, atol=1e-8)


def test_modeled_input_matrix_is_the_inverse_modeled_inertia():
    modeled = TwoLinkArm1988(MODELED_PARAMETERS)
    theta = np.array([[0.1, -0.8], [0.5, -1.2]])
    np.testing.assert_allclose(np.einsum("nij,njk->nik", modeled.input_matrix(theta),
                                         modeled.inertia(theta)),
                               np.broadcast_to(np.eye(2), (2, 2, 2)), atol=1e-12)
    assert MODELED_PARAMETERS.mass1 == 1.8 and MODELED_PARAMETERS.length == 0.45
    assert TRUE_PARAMETERS.mass2 == 2.0


def test_bad_parameters_are_refused():
    with pytest.raises(ILCInputError):
        TwoLinkArm1988(TwoLink1988Parameters(mass1=-1.0))
    with pytest.raises(ILCInputError, match="coriolis"):
        TwoLinkArm1988(coriolis="guess")
