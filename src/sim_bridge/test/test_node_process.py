"""The installed `simulator` executable as a separate process, configured the ROS way
(--ros-args --params-file FILE -p key:=value), driven over the graph, stopped with Ctrl-C."""

import math
import pathlib
import queue
import subprocess
import time

import numpy as np
import pytest
from ilc_msgs.srv import ResetJoints
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ilc_formats.stamps import stamp_to_seconds
from ilc_ros.qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
G, MASS, LENGTH = 9.81, 2.0, 0.5


def oh_holding_torque(theta):
    c1, c12 = math.cos(theta[0]), math.cos(theta[0] + theta[1])
    return [-1.5 * MASS * G * LENGTH * c1 - 0.5 * MASS * G * LENGTH * c12,
            -0.5 * MASS * G * LENGTH * c12]


@pytest.mark.parametrize("executor, busy_wait",
                         [("events", False), ("single", False), ("events", True)])
def test_installed_node_from_the_params_file_holds_the_arm_in_lockstep_and_stops_on_ctrl_c(
        ros_processes, ros_context, spin, call_service, executor, busy_wait):
    process = ros_processes.start("sim_bridge", "simulator",
                                  "--params-file", str(PARAMS / "sim_oh_1988.yaml"),
                                  "-p", f"executor:={executor}",
                                  "-p", f"busy_wait:={str(busy_wait).lower()}")
    probe = Node("test_probe", context=ros_context)
    states, clock = queue.Queue(), []
    probe.create_subscription(JointState, "joint_states", states.put, STATE_QOS)
    probe.create_subscription(Clock, "/clock", lambda m: clock.append(stamp_to_seconds(m.clock)),
                              CLOCK_QOS)
    commands = probe.create_publisher(JointState, "effort_commands", COMMAND_QOS)
    reset = probe.create_client(ResetJoints, "/sim_bridge/reset")
    spinner = spin(probe)
    try:
        theta0 = (0.0, -5.0 / 6.0)  # the params file's initial_positions
        hold = oh_holding_torque(theta0)
        state, seen = states.get(timeout=30), 0.0
        assert (list(state.name) == ["joint1", "joint2"]
                and stamp_to_seconds(state.header.stamp) == 0.0)
        deadline = time.monotonic() + 30
        while commands.get_subscription_count() == 0:
            assert time.monotonic() < deadline and process.poll() is None
            time.sleep(0.01)
        rows = []
        for _ in range(100):
            commands.publish(JointState(header=state.header, name=["joint2", "joint1"],
                                        effort=hold[::-1]))
            # the waiting state may come twice
            while stamp_to_seconds(state.header.stamp) <= seen:
                state = states.get(timeout=10)
            seen = stamp_to_seconds(state.header.stamp)
            rows.append([seen, *state.position, *state.effort])
        rows = np.array(rows)
        np.testing.assert_allclose(rows[:, 0], np.arange(1, 101) * 2.5e-3, atol=1e-9)
        assert np.max(np.abs(rows[:, 1:3] - theta0)) < 1e-8
        np.testing.assert_array_equal(rows[:, 3:5], np.tile(hold, (100, 1)))
        result = call_service(reset, ResetJoints.Request(joint_names=["joint1"], positions=[0.5]))
        assert result.success and list(result.state.position) == [0.5, -5.0 / 6.0]
        deadline = time.monotonic() + 10
        while not (clock and clock[-1] == 0.0):
            assert time.monotonic() < deadline, clock[-5:]
            time.sleep(0.01)
    finally:
        spinner.close()
        probe.destroy_node()
        code, output = ros_processes.stop(process)
    assert code == 0, output
    assert "Traceback" not in output and "FATAL" not in output and "oh_1988 (lockstep" in output


@pytest.mark.parametrize("executor", ["single", "events"])
def test_installed_node_in_realtime_publishes_clock_and_stops_on_ctrl_c(ros_processes, ros_context,
                                                                        spin, executor):
    process = ros_processes.start("sim_bridge", "simulator",
                                  "--params-file", str(PARAMS / "sim_deluca_1989.yaml"),
                                  "-p", f"executor:={executor}", "-p", "stepping_mode:=realtime",
                                  "-p", "clock_publish_period:=0.01")
    probe = Node("test_probe", context=ros_context)
    clock = []
    probe.create_subscription(Clock, "/clock", lambda m: clock.append(stamp_to_seconds(m.clock)),
                              CLOCK_QOS)
    spinner = spin(probe)
    try:
        deadline = time.monotonic() + 30
        while len(clock) < 30:
            assert time.monotonic() < deadline and process.poll() is None, "no /clock"
            time.sleep(0.01)
        values = np.array(clock)
        assert np.all(np.diff(values) > 0)
        # Every 10 ms of simulation time, on a step (400 us) boundary.
        assert np.median(np.diff(values)) == pytest.approx(0.01, abs=4e-4 + 1e-9)
    finally:
        spinner.close()
        probe.destroy_node()
        code, output = ros_processes.stop(process)
    assert code == 0, output
    assert "Traceback" not in output and "FATAL" not in output


@pytest.mark.parametrize("arguments, problem", [
    (["-p", "robot:=/nowhere/arm.urdf"], "URDF file '/nowhere/arm.urdf' not found"),
    (["--params-file", str(PARAMS / "sim_oh_1988.yaml"), "-p", "robot:=deluca_1989"],
     "joint_names = ['joint1', 'joint2'] does not match the robot's ['joint2', 'joint3']"),
    (["-p", "command_timeout:=fast"], "'command_timeout' must be a double"),
])
def test_bad_start_up_logs_the_problem_and_exits_non_zero(ros_env, ros_processes, arguments,
                                                          problem):
    result = subprocess.run([str(ros_processes.executable("sim_bridge", "simulator")),
                             "--ros-args", *arguments],
                            env=ros_env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 1
    output = result.stdout + result.stderr
    assert "cannot start" in output and problem in output and "Traceback" not in output
