"""The joint_trajectory_controller stand-in without ROS: sampling (linear, cubic, quintic; before
the first point, after the last), what is refused, and the servo's PD and hand-overs."""

import math

import numpy as np
import pytest

from sim_bridge.errors import SimulatorInputError
from sim_bridge.position_servo import PositionServo, servo_joints
from sim_bridge.trajectory_interpolation import (ActiveTrajectory, Setpoint, TrajectoryPoint,
                                                 checked_trajectory, interpolate_segment)


def point(t, positions, velocities=None, accelerations=None):
    arr = (lambda v: None if v is None else np.array(v, dtype=float))
    return TrajectoryPoint(t, arr(positions), arr(velocities), arr(accelerations))


# ------------------------------------------------------------------ segments, by hand
def test_positions_only_is_linear():
    sample = interpolate_segment(1.0, point(0, [0.0, 2.0]), 3.0, point(0, [1.0, 0.0]), 1.5)
    np.testing.assert_allclose(sample.positions, [0.25, 1.5])
    np.testing.assert_allclose(sample.velocities, [0.5, -1.0])
    np.testing.assert_allclose(sample.accelerations, [0.0, 0.0])


def test_velocities_at_both_ends_give_the_cubic_hermite():
    # rest to rest over T = 2: p = 3 s^2 - 2 s^3, s = tau / T
    a, b = point(0, [0.0], [0.0]), point(0, [1.0], [0.0])
    mid = interpolate_segment(0.0, a, 2.0, b, 1.0)
    np.testing.assert_allclose([mid.positions[0], mid.velocities[0], mid.accelerations[0]],
                               [0.5, 0.75, 0.0], atol=1e-15)
    quarter = interpolate_segment(0.0, a, 2.0, b, 0.5)
    np.testing.assert_allclose([quarter.positions[0], quarter.velocities[0],
                                quarter.accelerations[0]], [0.15625, 0.5625, 0.75])
    # leaving with 1 rad/s, back at 0 at rest after 1 s: p = tau - 2 tau^2 + tau^3
    moving = interpolate_segment(0.0, point(0, [0.0], [1.0]), 1.0, point(0, [0.0], [0.0]), 0.5)
    np.testing.assert_allclose([moving.positions[0], moving.velocities[0]], [0.125, -0.25])


def test_accelerations_too_give_the_quintic():
    # rest to rest over T = 1: p = 10 s^3 - 15 s^4 + 6 s^5
    a, b = point(0, [0.0], [0.0], [0.0]), point(0, [1.0], [0.0], [0.0])
    mid = interpolate_segment(0.0, a, 1.0, b, 0.5)
    assert mid.positions[0] == pytest.approx(0.5)
    quarter = interpolate_segment(0.0, a, 1.0, b, 0.25)
    np.testing.assert_allclose([quarter.positions[0], quarter.velocities[0],
                                quarter.accelerations[0]], [0.103515625, 1.0546875, 5.625])


def test_the_quintic_meets_every_boundary_condition():
    a = point(0, [0.3, -1.0], [0.5, 2.0], [-4.0, 1.0])
    b = point(0, [1.1, 0.4], [-0.7, 0.0], [3.0, -2.0])
    start, end = interpolate_segment(2.0, a, 2.8, b, 2.0), interpolate_segment(2.0, a, 2.8, b, 2.8)
    for sample, target in ((start, a), (end, b)):
        np.testing.assert_allclose(sample.positions, target.positions, atol=1e-12)
        np.testing.assert_allclose(sample.velocities, target.velocities, atol=1e-12)
        np.testing.assert_allclose(sample.accelerations, target.accelerations, atol=1e-10)


def test_the_degree_is_what_both_points_give():
    # velocities at one end only: linear (interpolate_between_points needs both)
    sample = interpolate_segment(0.0, point(0, [0.0], [5.0]), 1.0, point(0, [1.0]), 0.25)
    assert sample.positions[0] == pytest.approx(0.25)
    assert sample.velocities[0] == pytest.approx(1.0)


# ------------------------------------------------------------------ a whole trajectory
def three_points(start=1.0):
    return checked_trajectory(["j"], start, [(0.5, [1.2], [], []), (1.0, [2.2], [], []),
                                             (2.0, [0.2], [], [])], ["j"], now=0.0)


def test_before_the_first_point_the_setpoint_runs_from_the_state_before():
    active = ActiveTrajectory(three_points(), 1.0, 0.4, Setpoint.at_rest([0.2]))
    # from (0.4 s, 0.2 rad) to the first point (1.5 s, 1.2 rad), linear: positions only
    assert active.sample(0.95).positions[0] == pytest.approx(0.7)
    assert active.sample(0.4).positions[0] == pytest.approx(0.2)
    assert active.sample(1.5).positions[0] == pytest.approx(1.2)
    assert active.sample(1.75).positions[0] == pytest.approx(1.7)
    assert active.sample(2.5).positions[0] == pytest.approx(1.2)  # 2.0 -> 3.0: 2.2 -> 0.2


def test_after_the_last_point_the_last_point_holds_at_rest():
    active = ActiveTrajectory(three_points(), 1.0, 0.4, Setpoint.at_rest([0.2]))
    for t in (3.0, 3.5, 100.0):
        sample = active.sample(t)
        assert sample.positions[0] == 0.2 and sample.velocities[0] == 0.0


def test_the_state_before_takes_the_first_points_degree():
    trajectory = checked_trajectory(["j"], 0.0, [(1.0, [1.0], [0.0], [])], ["j"], now=0.0)
    before = Setpoint(np.array([0.0]), np.array([0.0]), np.array([7.0]))  # acceleration unused
    active = ActiveTrajectory(trajectory, 0.0, 0.0, before)
    assert active.sample(0.5).positions[0] == pytest.approx(0.5)  # cubic rest to rest
    assert active.sample(0.25).positions[0] == pytest.approx(0.15625)


# ------------------------------------------------------------------ refused, whole
@pytest.mark.parametrize("names, start, points, now, problem", [
    (["j", "x"], 1.0, [(0.0, [0.0, 0.0], [], [])], 0.0, "unknown joint"),
    (["j", "j"], 1.0, [(0.0, [0.0, 0.0], [], [])], 0.0, "twice"),
    ([], 1.0, [(0.0, [], [], [])], 0.0, "no joint_names"),
    (["j"], 1.0, [], 0.0, "no points"),
    (["j"], 1.0, [(0.0, [math.nan], [], [])], 0.0, "non-finite positions"),
    (["j"], 1.0, [(0.0, [0.0], [math.inf], [])], 0.0, "non-finite velocities"),
    (["j"], 1.0, [(0.5, [0.0], [], []), (0.5, [1.0], [], [])], 0.0, "not strictly increasing"),
    (["j"], 1.0, [(0.5, [0.0], [], []), (0.4, [1.0], [], [])], 0.0, "not strictly increasing"),
    (["j"], 1.0, [(0.0, [], [], [])], 0.0, "no positions"),
    (["j"], 1.0, [(0.0, [0.0, 1.0], [], [])], 0.0, "2 positions for 1 joints"),
    (["j"], 1.0, [(0.0, [0.0], [0.0], [0.0]), (1.0, [1.0], [0.0, 0.0], [])], 0.0,
     "2 velocities"),
    (["j"], 1.0, [(0.0, [0.0], [], [0.0])], 0.0, "accelerations but no velocities"),
    (["j"], 1.0, [(0.0, [0.0], [0.0], []), (1.0, [1.0], [0.5], [])], 0.0, "non-zero velocity"),
    (["j"], 1.0, [(0.0, [0.0], [], []), (1.0, [1.0], [], [])], 2.5, "before the simulation"),
    (["j"], 1.0, [(-0.1, [0.0], [], [])], 0.0, "time_from_start"),
])
def test_a_bad_trajectory_is_refused_naming_the_problem(names, start, points, now, problem):
    with pytest.raises(SimulatorInputError, match=problem):
        checked_trajectory(names, start, points, ["j", "k"], now)


def test_a_start_now_trajectory_is_never_in_the_past():
    checked_trajectory(["j"], 0.0, [(0.1, [0.0], [], [])], ["j"], now=50.0)


# ------------------------------------------------------------------ the servo
PERIOD = 0.01
NAMES = ("a", "b")


def make_servo(kp=100.0, kd=10.0, limits=(50.0, 50.0)):
    joints = servo_joints(NAMES, None, NAMES, NAMES, {})
    servo = PositionServo(joints, kp, kd, limits, PERIOD)
    servo.hold([0.0, 0.0])
    return servo


def test_the_servo_is_a_pd_on_the_setpoint_clipped_at_the_limits():
    servo = make_servo(kp=[100.0, 200.0], kd=[10.0, 20.0], limits=(50.0, 5.0))
    servo.hold([0.1, 0.2])
    efforts = servo.efforts(0.0, np.array([0.0, 0.0]), np.array([1.0, 0.0]))
    np.testing.assert_allclose(efforts, [100 * 0.1 - 10 * 1.0, 5.0])  # 40 N m; 40 clipped to 5


def test_a_future_trajectory_takes_over_at_its_start_from_the_held_setpoint():
    servo = make_servo()
    trajectory = checked_trajectory(["a", "b"], 1.0, [(0.0, [0.0, 0.0], [], []),
                                                      (1.0, [1.0, -1.0], [], [])], NAMES, 0.0)
    servo.receive(trajectory)
    x = np.zeros(2)
    for k in range(99):  # setpoint times 0.01 ... 0.99: still holding
        servo.efforts(k * PERIOD, x, x)
        assert servo.active is None
    servo.efforts(0.99, x, x)       # the step whose setpoint is for 1.0 s
    assert servo.active is not None and servo.setpoint.positions[0] == pytest.approx(0.0)
    servo.efforts(1.49, x, x)
    np.testing.assert_allclose(servo.setpoint.positions, [0.5, -0.5])
    np.testing.assert_allclose(servo.setpoint.velocities, [1.0, -1.0])


def test_left_out_joints_hold_and_a_new_trajectory_replaces_the_old():
    servo = make_servo()
    servo.hold([0.3, 0.7])
    servo.receive(checked_trajectory(["b"], 0.0, [(1.0, [1.7], [], [])], NAMES, 0.0))
    x = np.zeros(2)
    servo.efforts(0.0, x, x)  # start now: from (0 s, held) to (1 s, 1.7 rad)
    np.testing.assert_allclose(servo.setpoint.positions, [0.3, 0.71])
    servo.efforts(0.49, x, x)
    np.testing.assert_allclose(servo.setpoint.positions, [0.3, 1.2])
    # a new trajectory starting at 0.6 s takes over from the setpoint in force then
    servo.receive(checked_trajectory(["a", "b"], 0.6, [(0.5, [1.3, 0.2], [], [])], NAMES, 0.5))
    servo.efforts(0.5, x, x)
    assert servo.setpoint.positions[1] == pytest.approx(1.21)  # the old one still
    # the step whose setpoint is for 0.6 s: from the setpoint in force (1.21, set for 0.51 s,
    # no step in between) at 0.59 s to (1.1 s, [1.3, 0.2])
    servo.efforts(0.59, x, x)
    np.testing.assert_allclose(servo.setpoint.positions, [0.3 + 1.0 * 0.01 / 0.51,
                                                          1.21 - 1.01 * 0.01 / 0.51])
    servo.efforts(5.0, x, x)
    np.testing.assert_allclose(servo.setpoint.positions, [1.3, 0.2])
    assert servo.trajectories_started == 2


def test_hold_drops_every_trajectory():
    servo = make_servo()
    servo.receive(checked_trajectory(["a"], 3.0, [(0.0, [1.0], [], [])], NAMES, 0.0))
    servo.hold([0.5, 0.5])
    servo.efforts(10.0, np.zeros(2), np.zeros(2))
    assert servo.pending is None and servo.active is None
    np.testing.assert_allclose(servo.setpoint.positions, [0.5, 0.5])


@pytest.mark.parametrize("commanded, fed_back, problem", [
    (["a", "x"], None, "not the robot's"),
    (["a", "b"], ["a"], "pair one-to-one"),
    (["a", "a"], None, "twice"),
    (["l"], None, "nothing drives l"),
])
def test_servo_joints_must_fit_the_robot(commanded, fed_back, problem):
    with pytest.raises(SimulatorInputError, match=problem):
        servo_joints(commanded, fed_back, ("a", "b", "l"), ("a", "b"), {})


def test_an_elastic_link_is_driven_by_its_motor():
    joints = servo_joints(["q1"], ["m1"], ("q1", "m1"), ("m1",), {"q1": "m1"})
    assert joints.actuated == ("m1",) and joints.fed_back_index.tolist() == [1]
