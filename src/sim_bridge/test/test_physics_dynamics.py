"""Rigid-arm dynamics against closed forms: gravity, pendulum, effort sign, J and D of the 1989
arm."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim_bridge.physics import ArmSimulator
from sim_bridge.urdf_gen import UrdfJoint, UrdfLink, urdf_text

G = 9.81
M1 = M2 = 2.0   # Oh, Bien, Suh 1988, Table I (true values)
L = 0.5


def oh_inertia(theta):
    """D(theta) of eq. (27)."""
    c2 = math.cos(theta[1])
    d11 = M1 * L ** 2 / 3 + 4 * M2 * L ** 2 / 3 + M2 * c2 * L ** 2
    d12 = M2 * L ** 2 / 3 + M2 * c2 * L ** 2 / 2
    return np.array([[d11, d12], [d12, M2 * L ** 2 / 3]])


def oh_gravity(theta):
    """G(theta) of eq. (27), signs as printed: the torque that holds the arm still."""
    c1, c12 = math.cos(theta[0]), math.cos(theta[0] + theta[1])
    return np.array([-0.5 * M1 * G * L * c1 - 0.5 * M2 * G * L * c12 - M2 * G * L * c1,
                     -0.5 * M2 * G * L * c12])


def oh_coriolis(theta, rate, first_square_sign=-1.0):
    """H of eq. (27). The paper prints +1/2 m2 s2 l^2 (theta2')^2 in H1; the Lagrangian gives
    -1/2."""
    s2 = math.sin(theta[1])
    return np.array([first_square_sign * 0.5 * M2 * s2 * L ** 2 * rate[1] ** 2
                     - M2 * s2 * L ** 2 * rate[0] * rate[1],
                     0.5 * M2 * s2 * L ** 2 * rate[0] ** 2])


def run(sim, efforts, steps):
    positions, velocities = ([sim.state(measured=False).positions],
                             [sim.state(measured=False).velocities])
    for _ in range(steps):
        sim.set_efforts(efforts)
        sim.step()
        positions.append(sim.state(measured=False).positions)
        velocities.append(sim.state(measured=False).velocities)
    return np.array(positions), np.array(velocities)


def test_oh_1988_holding_torque_from_eq27_keeps_arm_still_and_zero_torque_lets_it_fall():
    theta0 = np.array([0.4, -0.9])
    hold = oh_gravity(theta0)
    with ArmSimulator("oh_1988") as sim:
        sim.reset(theta0)
        positions, velocities = run(sim, {"joint1": hold[0], "joint2": hold[1]}, 400)  # 1 s
        assert np.max(np.abs(positions - theta0)) < 1e-9
        assert np.max(np.abs(velocities)) < 1e-8
        sim.reset(theta0)
        positions, _ = run(sim, {"joint1": 0.0, "joint2": 0.0}, 40)
        # Positive angles point toward gravity in eq. (27): an unheld arm's angle grows.
        assert positions[-1, 0] - theta0[0] > 0.01


def _single_rod_urdf(path):
    links = [UrdfLink("base_link", 1.0, inertia=(1e-3, 1e-3, 1e-3)),
             UrdfLink("rod", M1, (L / 2, 0.0, 0.0), (1e-4, M1 * L ** 2 / 12, M1 * L ** 2 / 12))]
    joints = [UrdfJoint("pivot", "base_link", "rod", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 50.0, 20.0)]
    path.write_text(urdf_text("rod", links, joints, "uniform rod pendulum for the tests"))
    return path


@pytest.mark.parametrize("period", [1e-3, 5e-4])
def test_free_rod_falls_like_the_exact_pendulum(tmp_path, period):
    """Uniform rod released horizontal: theta'' = (3 g / 2 l) cos(theta), solved by solve_ivp."""
    horizon = 0.3
    steps = int(round(horizon / period))
    with ArmSimulator(str(_single_rod_urdf(tmp_path / "rod.urdf")), control_period=period) as sim:
        positions, velocities = run(sim, {"pivot": 0.0}, steps)
    exact = solve_ivp(lambda t, x: [x[1], 1.5 * G / L * math.cos(x[0])], (0.0, horizon),
                      [0.0, 0.0], t_eval=np.arange(steps + 1) * period, rtol=1e-11, atol=1e-12)
    error = np.max(np.abs(positions[:, 0] - exact.y[0]))
    # PyBullet's semi-implicit Euler (v += h a; q += h v) puts positions ahead by about
    # h/2 * theta': the bound below is twice that; velocities are far closer.
    assert exact.y[0, -1] > 0.5  # a real fall (1.25 rad), not a small wiggle
    assert error < period * np.max(np.abs(exact.y[1]))
    assert np.max(np.abs(velocities[:, 0] - exact.y[1])) < 1e-3 * np.max(np.abs(exact.y[1]))


def test_oh_1988_free_fall_matches_eq27_with_the_lagrangian_coriolis_sign():
    period, steps = 5e-4, 800
    theta0 = np.array([0.0, -5.0 / 6.0])
    with ArmSimulator("oh_1988", control_period=period) as sim:
        sim.reset(theta0)
        positions, _ = run(sim, {"joint1": 0.0, "joint2": 0.0}, steps)

    def rhs(t, x, sign):
        theta, rate = x[:2], x[2:]
        acc = np.linalg.solve(oh_inertia(theta),
                              -oh_coriolis(theta, rate, sign) - oh_gravity(theta))
        return np.concatenate([rate, acc])

    times = np.arange(steps + 1) * period
    errors = {}
    for sign in (-1.0, +1.0):
        exact = solve_ivp(rhs, (0.0, times[-1]), [*theta0, 0.0, 0.0], t_eval=times, args=(sign,),
                          rtol=1e-11, atol=1e-12)
        errors[sign] = np.max(np.abs(positions - exact.y[:2].T))
    assert errors[-1.0] < 5e-3          # first-order integration error at h = 0.5 ms
    assert errors[+1.0] > 5 * errors[-1.0]  # the printed +1/2 sign describes a different arm


def test_positive_torque_without_gravity_accelerates_at_inverse_inertia_times_torque():
    theta = np.array([0.3, 0.6])
    torque = np.array([2.0, -0.5])
    with ArmSimulator("oh_1988", gravity=(0.0, 0.0, 0.0), control_period=1e-3) as sim:
        sim.reset(theta)
        sim.set_efforts({"joint2": torque[1], "joint1": torque[0]})
        state = sim.step()
    expected = np.linalg.solve(oh_inertia(theta), torque)
    np.testing.assert_allclose(state.velocities / 1e-3, expected, rtol=1e-9)
    assert state.velocities[0] > 0


@pytest.mark.parametrize("joint, inertia", [("joint2", 82.5), ("joint3", 26.0)])
def test_deluca_1989_first_step_acceleration_is_torque_over_J(joint, inertia):
    with ArmSimulator("deluca_1989", gravity=(0.0, 0.0, 0.0)) as sim:
        sim.set_efforts({joint: 40.0})
        state = sim.step()
        acceleration = state.value("velocities", joint) / sim.time_step
    assert acceleration == pytest.approx(40.0 / inertia, rel=2e-3)


@pytest.mark.parametrize("joint, inertia, damping, torque, seconds",
                         [("joint2", 82.5, 130.0, 26.0, 1.3), ("joint3", 26.0, 100.0, 20.0, 0.8)])
def test_deluca_1989_step_response_identifies_table1_J_and_D(joint, inertia, damping, torque,
                                                             seconds):
    """Least squares on qdd = u / J - (D / J) qd from a torque step, with gravity and its
    90 % spring compensation on and the other joint unactuated."""
    with ArmSimulator("deluca_1989") as sim:
        steps = int(round(seconds / sim.time_step))
        _, velocities = run(sim, {joint: torque}, steps)
        column = sim.joint_names.index(joint)
        period = sim.time_step
    rate = velocities[:, column]
    acceleration = np.diff(rate) / period
    regressors = np.column_stack([np.ones(steps), rate[:-1]])
    (intercept, slope), *_ = np.linalg.lstsq(regressors, acceleration, rcond=None)
    identified_inertia = torque / intercept
    identified_damping = -slope * identified_inertia
    assert identified_inertia == pytest.approx(inertia, rel=0.03)
    assert identified_damping == pytest.approx(damping, rel=0.03)
