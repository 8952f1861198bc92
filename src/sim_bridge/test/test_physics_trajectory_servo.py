"""The position servo on the simulated arms, without ROS, with the gains of the shipped
params/sim_*_jtc.yaml: the arm follows a trajectory with a bounded lag and holds still."""

import pathlib

import numpy as np
import pytest

from ilc_formats.parameter_files import load_parameter_file
from sim_bridge.physics import ArmSimulator
from sim_bridge.trajectory_interpolation import checked_trajectory
from sim_bridge.trajectory_servo import servo_from_parameters

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"


def quintic_points(start, final, move_time, period):
    """(time_from_start, positions, velocities, accelerations) of a rest-to-rest quintic."""
    start, rise = np.array(start), np.array(final) - np.array(start)
    points = []
    for k in range(int(round(move_time / period)) + 1):
        s = k * period / move_time
        points.append((k * period, (start + rise * (10 * s**3 - 15 * s**4 + 6 * s**5)).tolist(),
                       (rise * (30 * s**2 - 60 * s**3 + 30 * s**4) / move_time).tolist(),
                       (rise * (60 * s - 180 * s**2 + 120 * s**3) / move_time**2).tolist()))
    return points


def follow(robot_file, overlay_file, start, final, start_time=0.2, move_time=1.0, settle=0.5):
    values = {**load_parameter_file(PARAMS / robot_file, "/sim_bridge"),
              **load_parameter_file(PARAMS / overlay_file, "/sim_bridge")}
    with ArmSimulator(values["robot"], control_period=values["control_period"],
                      substeps=values["substeps"],
                      effort_limits=tuple(values["effort_limits"])) as simulator:
        joints = values["command.joints"]
        simulator.reset(dict(zip(joints, start)))
        servo = servo_from_parameters(simulator, values)
        servo.hold(simulator.state().positions[servo.joints.commanded_index])
        servo.receive(checked_trajectory(joints, start_time,
                                         quintic_points(start, final, move_time, 0.01),
                                         joints, simulator.time))
        times, errors, efforts = [], [], []
        while simulator.time < start_time + move_time + settle:
            state = simulator.state()
            effort = servo.efforts(simulator.time, state.positions, state.velocities)
            simulator.set_efforts_by_name(servo.joints.actuated, effort.tolist())
            sample = simulator.step()
            target = (servo.active.sample(sample.time).positions if servo.active is not None
                      else servo.setpoint.positions)
            times.append(sample.time)
            errors.append(sample.positions[servo.joints.commanded_index] - target)
            efforts.append(effort)
        return np.array(times), np.array(errors), np.array(efforts), values


@pytest.mark.parametrize("robot_file, overlay_file, start, final, bound, final_bound", [
    # gravity sag g(q) / kp and the lag while moving; no model in the servo
    ("sim_oh_1988.yaml", "sim_oh_1988_jtc.yaml", [0.0, -0.8333333333333334], [0.5, -0.3],
     0.02, 0.012),
    # link sag K^-1 e1 + e1 / kp at q = 0 (about 18 mrad) and the motor PD's lag
    ("sim_deluca_ulivi_1992_elastic.yaml", "sim_deluca_ulivi_1992_elastic_jtc.yaml",
     [0.0, 0.0], [1.0, 1.0], 0.06, 0.02),
])
def test_the_servo_follows_with_a_bounded_lag_and_settles(robot_file, overlay_file, start,
                                                          final, bound, final_bound):
    times, errors, efforts, values = follow(robot_file, overlay_file, start, final)
    assert np.all(np.isfinite(errors))
    assert np.abs(errors).max() < bound, np.abs(errors).max(axis=0)
    assert np.abs(errors[-1]).max() < final_bound, errors[-1]
    # settled: no oscillation left over the last 0.1 s
    assert np.ptp(errors[times > times[-1] - 0.1], axis=0).max() < 1e-3
    assert np.all(np.abs(efforts) <= np.array(values["effort_limits"]) + 1e-9)
