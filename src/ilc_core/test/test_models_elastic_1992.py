"""De Luca & Ulivi 1992 elastic-joint arm: dynamics, inverse, linearisation."""
import numpy as np
import pytest
from scipy import signal
from scipy.integrate import solve_ivp

from ilc_core.models import ElasticArm1992, ElasticArm1992Parameters, integrate_step
from ilc_core.trajectories import deluca_ulivi_1992_reference

ARM = ElasticArm1992()


def block_model_accelerations(arm, state, u):
    """Independent: assemble eq. (1) with the blocks of eq. (13) and solve it."""
    a1, a2, a3, a4, a5, a6, a7, a8 = arm.parameters.a
    q, theta, qdot = state[:2], state[2:4], state[4:6]
    c2, s2 = np.cos(q[1]), np.sin(q[1])
    m1 = np.array([[a1 + 2 * a2 * c2, a3 + a2 * c2], [a3 + a2 * c2, a3]])
    m2 = np.array([[0, a6], [0, 0]])
    mass = np.block([[m1, m2], [m2.T, np.diag([a4, a5])]])
    ke = np.diag(arm.parameters.stiffness)
    coriolis = np.array([-a2 * s2 * (qdot[1] ** 2 + 2 * qdot[0] * qdot[1]),
                         a2 * s2 * qdot[0] ** 2])
    gravity = np.array([a7 * np.cos(q[0]) + a8 * np.cos(q[0] + q[1]), a8 * np.cos(q[0] + q[1])])
    rhs = np.concatenate([-coriolis - ke @ (q - theta) - gravity, u - ke @ (theta - q)])
    return np.linalg.solve(mass, rhs)


def test_block_solve_equals_the_full_4x4_system():
    rng = np.random.default_rng(5)
    for _ in range(10):
        state, u = rng.normal(size=8), rng.normal(size=2) * 300
        np.testing.assert_allclose(ARM.accelerations(state, u),
                                   block_model_accelerations(ARM, state, u), rtol=1e-10, atol=1e-9)


@pytest.mark.parametrize("gravity_scale", [0.0, 1.0])
def test_energy_is_conserved_without_input(gravity_scale):
    arm = ElasticArm1992(ElasticArm1992Parameters(gravity_scale=gravity_scale))
    state = np.array([0.3, -0.5, 0.31, -0.49, 1.0, -2.0, 0.5, 0.0])
    energy = arm.energy(state)
    for k in range(2000):
        state = integrate_step(arm.derivatives, state, np.zeros(2), k * 5e-4, 5e-4, "rk4", 2)
    assert abs(arm.energy(state) - energy) < 1e-7 * abs(energy)


def test_rk4_and_rk2_against_a_tight_ode_solution():
    pd = ARM.motor_pd()
    reference = np.array([0.3, 0.2])

    def closed_loop(t, x):
        return ARM.derivatives(x, pd.feedback(reference, x[2:4], x[6:8]), t)

    start = ARM.rest_state([0.0, 0.0], deformation=False)
    exact = solve_ivp(closed_loop, (0, 0.25), start, rtol=1e-11, atol=1e-12,
                      method="DOP853").y[:, -1]

    def stage(x, _, t):
        return closed_loop(t, x)

    # with the torque held over each step the discrete loop differs from the ODE; compare
    # the integrators on the same continuous closed loop instead (torque evaluated at stages)
    results = {}
    for method, steps in (("rk4", 1000), ("rk2", 100)):
        x, h = start.copy(), 0.25 / steps
        for k in range(steps):
            x = integrate_step(stage, x, None, k * h, h, method)
        results[method] = np.abs(x - exact)
    assert results["rk4"][:4].max() < 1e-9 and results["rk4"][4:].max() < 1e-6
    # the paper's 2nd-order method at 2.5 ms: positions to ~1e-3 rad, but the 139 rad/s
    # elastic mode (omega h = 0.35) is poorly resolved in the velocities
    assert results["rk2"][:4].max() < 1e-3
    assert results["rk2"][4:].max() < 0.5


def test_gains_19_follow_from_the_stated_design_rules():
    """K_P: 10 % residual gravity at q0 = 0 within 0.001 rad; K_V: zeta = 0.6 on M_eff (18)."""
    residual = 0.1 * ARM.gravity(np.zeros(2))
    np.testing.assert_allclose(ARM.parameters.kp, residual / 0.001, rtol=0.01)
    lin = ARM.linearise()
    a = ARM.parameters.a
    np.testing.assert_allclose(lin.effective_inertia,
                               [[a[0] + 2 * a[1] + a[3], a[1] + a[2] + a[5]],
                                [a[1] + a[2] + a[5], a[2] + a[4]]])
    zeta = np.array(ARM.parameters.kd) / (2 * np.sqrt(np.array(ARM.parameters.kp)
                                                      * np.diag(lin.effective_inertia)))
    np.testing.assert_allclose(zeta, 0.6, rtol=0.05)


def test_linearisation_matches_a_numerical_jacobian_and_has_unit_static_gain():
    pd = ARM.motor_pd()
    q0 = np.array([0.4, -0.3])
    lin = ARM.linearise(q0)
    rest = ARM.rest_state(q0, deformation=True)

    def closed_loop(x, v):
        return ARM.derivatives(x, pd.feedback(v, x[2:4], x[6:8]))

    h = 1e-6
    jac_x = np.column_stack([(closed_loop(rest + h * e, q0) - closed_loop(rest - h * e, q0))
                             / (2 * h) for e in np.eye(8)])
    jac_v = np.column_stack([(closed_loop(rest, q0 + h * e) - closed_loop(rest, q0 - h * e))
                             / (2 * h) for e in np.eye(2)])
    np.testing.assert_allclose(lin.a, jac_x, rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(lin.b, jac_v, rtol=1e-5, atol=1e-3)
    static_gain = -lin.c @ np.linalg.solve(lin.a, lin.b)
    np.testing.assert_allclose(static_gain, np.eye(2), atol=1e-9)
    assert np.all(np.linalg.eigvals(lin.a).real < 0)


def test_transfer_polynomials_evaluate_to_the_state_space_response():
    lin = ARM.linearise()
    omega = np.array([1.0, 14.0, 43.0, 140.0])
    for i in range(2):
        num, den = lin.transfer(i, i)
        h = signal.freqs(num, den, worN=omega)[1]
        direct = [(lin.c @ np.linalg.solve(1j * w * np.eye(8) - lin.a, lin.b))[i, i]
                  for w in omega]
        np.testing.assert_allclose(h, direct, rtol=1e-7)
    (n11, d11), (n22, d22) = lin.diagonal_transfers()
    assert len(d11) == 9 and abs(np.polyval(n11, 0) / np.polyval(d11, 0) - 1) < 1e-9


def test_closed_loop_modes_at_q0_zero():
    """Two rigid-like modes near sqrt(K_P/M_eff) with zeta near 0.6, two light elastic modes."""
    lin = ARM.linearise()
    modes = lin.modes()
    assert len(modes) == 4
    slow = sorted(modes[:2])
    np.testing.assert_allclose(sorted(w for w, _ in slow),
                               sorted(lin.decoupled_natural_frequencies()), rtol=0.2)
    assert all(0.5 < z < 0.7 for _, z in slow)
    assert all(z < 0.1 for _, z in modes[2:])


def test_nominal_motion_satisfies_the_model_equations():
    ref = deluca_ulivi_1992_reference(sample_period=0.0005)
    nominal = ARM.nominal_motion(ref)
    moving = (ref.time > 0.01) & (ref.time < 0.99)
    for k in np.flatnonzero(moving)[::50]:
        state = np.concatenate([ref.position[k], nominal.motor_position[k], ref.velocity[k],
                                nominal.motor_velocity[k]])
        accelerations = ARM.accelerations(state, nominal.effort[k])
        np.testing.assert_allclose(accelerations[:2], ref.acceleration[k], atol=1e-7)
        np.testing.assert_allclose(accelerations[2:], nominal.motor_acceleration[k], atol=1e-7)
    # the Taylor-propagated derivatives agree with differences of theta_d itself
    h = ref.sample_period
    difference = (nominal.motor_position[2:] - nominal.motor_position[:-2]) / (2 * h)
    np.testing.assert_allclose(difference[moving[1:-1]],
                               nominal.motor_velocity[1:-1][moving[1:-1]], atol=1e-5)
    # at rest the motors sit at the static deflection (3)
    np.testing.assert_allclose(nominal.motor_position[-1],
                               ARM.static_motor_position(ref.position[-1]), atol=1e-12)
