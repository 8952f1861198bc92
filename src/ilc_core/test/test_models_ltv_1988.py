"""Oh, Bien & Suh 1988 Example 1: the periodic LTV system (19)."""
import numpy as np
from scipy.integrate import solve_ivp

from ilc_core.models import LTV1988, integrate_step


def test_a_matrix_is_eq_19_and_periodic():
    system = LTV1988()
    np.testing.assert_allclose(system.a_matrix(0.25), [[0, 1], [-(2 + 1.25), -(3 + 0.5)]])
    np.testing.assert_allclose(system.a_matrix(1.25), system.a_matrix(0.25))
    np.testing.assert_allclose(system.a_matrix(-0.75), system.a_matrix(0.25))
    # inside the trial: no wrap
    np.testing.assert_allclose(system.a_matrix(1.0), [[0, 1], [-7, -5]])
    np.testing.assert_allclose(system.b_matrix(), [[0], [1]])


def test_derivatives_are_a_x_plus_b_u_and_integrate_like_solve_ivp():
    system = LTV1988()
    x, u, t = np.array([0.3, -1.0]), 2.0, 0.6
    np.testing.assert_allclose(system.derivatives(x, [u], t),
                               system.a_matrix(t) @ x + system.b_matrix()[:, 0] * u)

    def forcing(t):
        return np.array([np.sin(5 * t)])

    exact = solve_ivp(lambda t, x: system.derivatives(x, forcing(t), t), (0, 1), [0.1, 0.0],
                      rtol=1e-12, atol=1e-13).y[:, -1]
    state = np.array([0.1, 0.0])
    for k in range(1000):
        state = integrate_step(system.derivatives, state, forcing, k * 1e-3, 1e-3, "rk4")
    np.testing.assert_allclose(state, exact, atol=1e-10)


def test_exact_input_for_a_state_trajectory():
    system = LTV1988()
    t = np.linspace(0, 1, 11)
    x1, x2, x2dot = t ** 3 * (4 - 3 * t), 12 * t ** 2 * (1 - t), 24 * t - 36 * t ** 2
    u = system.input_for_state_trajectory(t, x1, x2, x2dot)
    for k in range(11):
        np.testing.assert_allclose(system.derivatives(np.array([x1[k], x2[k]]), [u[k]], t[k]),
                                   [x2[k], x2dot[k]], atol=1e-12)
