"""The elastic-joint arm against an independent integration of eq. (13) of De Luca & Ulivi 1992."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim_bridge.bullet import import_pybullet
from sim_bridge.physics import ArmSimulator
from sim_bridge.robots import resolve_urdf

p = import_pybullet()

# Parameters (16)-(17), g = 9.81, written out again here so the test does not
# share a single number with the code under test.
A1, A2, A3, A4, A5, A6, A7, A8 = 11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456, 189.17, 52.928
K = np.array([29800.0, 14210.0])
PERIOD = 2.5e-3


def eq13_rhs(t, x, u):
    """State (q1, q2, theta1, theta2, q1', q2', theta1', theta2'); no damping (F_l = F_m = 0)."""
    q, theta, q_rate, theta_rate = x[0:2], x[2:4], x[4:6], x[6:8]
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    inertia = np.array([[A1 + 2 * A2 * c2, A3 + A2 * c2, 0.0, A6],
                        [A3 + A2 * c2, A3, 0.0, 0.0],
                        [0.0, 0.0, A4, 0.0],
                        [A6, 0.0, 0.0, A5]])
    coriolis = np.array([-A2 * s2 * (q_rate[1] ** 2 + 2 * q_rate[0] * q_rate[1]),
                         A2 * s2 * q_rate[0] ** 2])
    gravity = np.array([A7 * math.cos(q[0]) + A8 * math.cos(q[0] + q[1]),
                        A8 * math.cos(q[0] + q[1])])
    force = np.concatenate([-coriolis - K * (q - theta) - gravity, u - K * (theta - q)])
    return np.concatenate([q_rate, theta_rate, np.linalg.solve(inertia, force)])


def motor_torque(step):
    """Gravity hold at q = 0 plus a 0.3 s open-loop excitation, held over each control period."""
    t = step * PERIOD
    return np.array([A7 + A8, A8]) + np.array([600.0 * math.sin(2 * math.pi * 2 * t),
                                               400.0 * math.sin(2 * math.pi * 3 * t)])


STEPS = int(round(0.3 / PERIOD))


@pytest.fixture(scope="module")
def reference():
    """Eq. (13) from rest at the equilibrium q = 0, theta = K^-1 e1(0), zero-order-hold input."""
    state = np.array([0.0, 0.0, (A7 + A8) / K[0], A8 / K[1], 0, 0, 0, 0])
    trajectory = [state]
    for step in range(STEPS):
        solution = solve_ivp(eq13_rhs, (step * PERIOD, (step + 1) * PERIOD), state,
                             method="DOP853", rtol=1e-11, atol=1e-12, args=(motor_torque(step),))
        state = solution.y[:, -1]
        trajectory.append(state)
    return np.array(trajectory)


def simulate(substeps):
    with ArmSimulator("deluca_ulivi_1992_elastic", substeps=substeps) as sim:
        assert sim.time_step == PERIOD
        start = sim.reset({"joint1": 0.0, "joint2": 0.0})  # motors at the static equilibrium
        rows = [np.concatenate([start.positions, start.velocities])]
        for step in range(STEPS):
            torque = motor_torque(step)
            sim.set_efforts({"motor2": torque[1], "motor1": torque[0]})
            state = sim.step()
            assert state.names == ("joint1", "joint2", "motor1", "motor2")
            rows.append(np.concatenate([state.positions, state.velocities]))
        return np.array(rows)


def test_reset_puts_motors_at_the_static_equilibrium_of_eq3():
    with ArmSimulator("deluca_ulivi_1992_elastic") as sim:
        state = sim.reset({"joint1": 0.2, "joint2": -0.4})
    q1, q2 = 0.2, -0.4
    expected_theta = np.array([q1 + (A7 * math.cos(q1) + A8 * math.cos(q1 + q2)) / K[0],
                               q2 + A8 * math.cos(q1 + q2) / K[1]])
    np.testing.assert_allclose(state.positions[2:], expected_theta, rtol=1e-12, atol=1e-14)
    # The published link-side efforts are the spring torques, here equal to gravity e1(q).
    np.testing.assert_allclose(state.efforts[:2], K * (expected_theta - [q1, q2]), rtol=1e-9)


def test_urdf_reproduces_M1_M2_M3_and_e1_of_eq13():
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(resolve_urdf("deluca_ulivi_1992_elastic.urdf")), useFixedBase=True,
                          flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client)
        p.setGravity(0, 0, -9.81, physicsClientId=client)
        names = [p.getJointInfo(body, j, physicsClientId=client)[1].decode()
                 for j in range(p.getNumJoints(body, physicsClientId=client))]
        order = [names.index(n) for n in ("joint1", "joint2", "motor1", "motor2")]
        n = 160.0  # rotor joints are in rotor angle phi = n theta
        scale = np.array([1.0, 1.0, n, n])
        for q1, q2 in [(0.0, 0.0), (0.7, -1.2), (-0.3, 2.5)]:
            bullet_q = np.zeros(4)
            bullet_q[order] = [q1, q2, 0.1 * n, -0.2 * n]
            mass = np.array(p.calculateMassMatrix(body, bullet_q.tolist(), physicsClientId=client))
            mass = mass[np.ix_(order, order)] * np.outer(scale, scale)
            c2 = math.cos(q2)
            expected = np.array([[A1 + 2 * A2 * c2, A3 + A2 * c2, 0, A6], [A3 + A2 * c2, A3, 0, 0],
                                 [0, 0, A4, 0], [A6, 0, 0, A5]])
            np.testing.assert_allclose(mass, expected, rtol=1e-12, atol=1e-12)
            gravity = np.array(p.calculateInverseDynamics(
                body, bullet_q.tolist(), [0.0] * 4, [0.0] * 4,
                physicsClientId=client))[order] * scale
            np.testing.assert_allclose(gravity, [A7 * math.cos(q1) + A8 * math.cos(q1 + q2),
                                                 A8 * math.cos(q1 + q2), 0, 0],
                                       rtol=1e-12, atol=1e-10)
    finally:
        p.disconnect(client)


def test_elastic_arm_matches_independent_integration_of_eq13(reference):
    """q and theta against solve_ivp. PyBullet's semi-implicit Euler is first order, so
    the gap must shrink in proportion to the physics step: that separates integration
    error (expected) from a modelling error (which would not shrink)."""
    coarse = simulate(substeps=5)
    fine = simulate(substeps=10)  # the robot's default: 250 us physics step
    motion = np.ptp(reference[:, :4], axis=0)
    assert np.all(motion[:2] > 0.1)  # the links really move (rad)
    error_fine = np.max(np.abs(fine[:, :4] - reference[:, :4]), axis=0)
    error_coarse = np.max(np.abs(coarse[:, :4] - reference[:, :4]), axis=0)
    # Tolerance: 0.2 % of each coordinate's excursion at the default 250 us physics step.
    assert np.all(error_fine < 2e-3 * motion), (error_fine, motion)
    ratio = error_coarse / error_fine
    assert np.all((ratio > 1.7) & (ratio < 2.3)), ratio
    velocity_error = np.max(np.abs(fine[:, 4:] - reference[:, 4:]), axis=0)
    assert np.all(velocity_error < 5e-3 * np.ptp(reference[:, 4:], axis=0)), velocity_error
