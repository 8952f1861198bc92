"""The simulator as a stand-in for joint_trajectory_controller on a position-controlled arm, over
ROS: a trajectory_msgs/JointTrajectory published to the running node is followed with a bounded
lag, the motion is the same to the bit at two realtime factors (it depends on simulation time
only when the trajectory is stamped at a future simulation time), a bad trajectory is refused
with a warning naming the problem, and lockstep is refused at start.

No wall-clock pace is asserted: a tick the machine cannot serve is lost, not simulated.
"""

import pathlib
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from ilc_msgs.srv import ResetJoints
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ilc_formats.parameter_files import load_parameter_file
from ilc_formats.stamps import split_seconds, stamp_to_seconds
from ilc_ros.messages import time_message
from ilc_ros.qos import STATE_QOS
from sim_bridge.errors import SimulatorInputError
from sim_bridge.simulator_node import SimulatorNode

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
TOPIC = "joint_trajectory_controller/joint_trajectory"
JOINTS = ["joint1", "joint2"]
START, FINAL = [0.0, -0.8333333333333334], [0.5, -0.3]
TRAJECTORY_START, MOVE_TIME, POINT_PERIOD = 0.5, 1.0, 0.01  # s of simulation time
RECORD_UNTIL = TRAJECTORY_START + MOVE_TIME + 0.3


def oh_1988_jtc(**overrides):
    """params/sim_oh_1988.yaml then params/sim_oh_1988_jtc.yaml, as two --params-file."""
    values = {**load_parameter_file(PARAMS / "sim_oh_1988.yaml", "/sim_bridge"),
              **load_parameter_file(PARAMS / "sim_oh_1988_jtc.yaml", "/sim_bridge"), **overrides}
    return [Parameter(name, value=value) for name, value in values.items()]


def quintic(t):
    """The rest-to-rest quintic from START to FINAL over MOVE_TIME: positions, velocities,
    accelerations at ``t`` s after its start (clamped)."""
    s = np.clip(t / MOVE_TIME, 0.0, 1.0)
    rise = np.subtract(FINAL, START)
    return (np.add(START, rise * (10 * s**3 - 15 * s**4 + 6 * s**5)),
            rise * (30 * s**2 - 60 * s**3 + 30 * s**4) / MOVE_TIME,
            rise * (60 * s - 180 * s**2 + 120 * s**3) / MOVE_TIME**2)


def trajectory_message(start_time, joint_names=JOINTS):
    message = JointTrajectory(joint_names=joint_names)
    message.header.stamp = time_message(start_time)
    for k in range(int(round(MOVE_TIME / POINT_PERIOD)) + 1):
        positions, velocities, accelerations = quintic(k * POINT_PERIOD)
        sec, nanosec = split_seconds(k * POINT_PERIOD)
        message.points.append(JointTrajectoryPoint(
            positions=positions.tolist(), velocities=velocities.tolist(),
            accelerations=accelerations.tolist(),
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return message


class Client:
    """The trajectory publisher, the reset client and a joint_states / rosout recorder."""

    def __init__(self, context):
        self.node = Node("test_trajectory_client", context=context)
        self.states, self.log = {}, []
        self.node.create_subscription(JointState, "joint_states", self._on_state, STATE_QOS)
        self.node.create_subscription(Log, "/rosout", self.log.append, 100)
        self.trajectories = self.node.create_publisher(JointTrajectory, TOPIC, 10)
        self.reset = self.node.create_client(ResetJoints, "/sim_bridge/reset")

    def _on_state(self, message):
        self.states[round(stamp_to_seconds(message.header.stamp), 9)] = np.array(
            message.position)

    def wait_for(self, predicate, what, timeout=60.0):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.01)


class Rig:
    """A simulator in this mode with its client, spun; ``close`` takes both off the graph (two
    simulators must not answer one reset)."""

    def __init__(self, context, spin, overrides):
        self.simulator = SimulatorNode(context=context,
                                       parameter_overrides=oh_1988_jtc(**overrides))
        self.client = Client(context)
        self._spinner = spin(self.simulator, self.client.node)
        self.client.wait_for(lambda: self.client.trajectories.get_subscription_count() > 0
                             and len(self.client.states) > 5, "the simulator")

    def close(self):
        if self._spinner is not None:
            self._spinner.close()
            self._spinner = None
            self.simulator.destroy_node()
            self.client.node.destroy_node()


@pytest.fixture
def simulator_with_client(ros_context, spin):
    made = []

    def make(**overrides):
        made.append(Rig(ros_context, spin, overrides))
        return made[-1]

    yield make
    for rig in made:
        rig.close()


def run_trajectory(make, call_service, realtime_factor):
    """Reset to START, send the quintic stamped TRAJECTORY_START s of simulation time, record
    joint_states until RECORD_UNTIL; {stamp: positions} after the reset."""
    rig = make(realtime_factor=realtime_factor)
    simulator, client = rig.simulator, rig.client
    response = call_service(client.reset, ResetJoints.Request(joint_names=JOINTS,
                                                              positions=START))
    assert response.success, response.message
    client.states.clear()  # from here on: simulation time restarted at 0
    client.trajectories.publish(trajectory_message(TRAJECTORY_START))
    client.wait_for(lambda: max(client.states, default=0.0) > RECORD_UNTIL, "the motion")
    servo = simulator.trajectory_servo.servo
    # it arrived in time: taken over at its start, from the position held since the reset
    assert servo.trajectories_started == 1
    assert servo.active.before_time == pytest.approx(TRAJECTORY_START - 2.5e-3, abs=1e-9)
    rig.close()  # the spin thread joined: the states no longer change while they are read
    return {stamp: q for stamp, q in client.states.items() if stamp <= RECORD_UNTIL}


def test_the_arm_follows_the_trajectory_the_same_at_two_realtime_factors(
        simulator_with_client, call_service):
    runs = [run_trajectory(simulator_with_client, call_service, factor) for factor in (2.0, 4.0)]
    for states in runs:
        stamps = np.array(sorted(states))
        positions = np.array([states[stamp] for stamp in stamps])
        reference = np.array([quintic(stamp - TRAJECTORY_START)[0] for stamp in stamps])
        error = positions - reference
        # bounded lag: the servo's sag under gravity (g / kp, no model in it) and its lag
        assert np.abs(error).max() < 0.02, np.abs(error).max(axis=0)
        moved = stamps > TRAJECTORY_START + MOVE_TIME + 0.2
        assert np.abs(error[moved]).max() < 0.012
        # held before the start: still near START after the reset
        assert np.abs(positions[stamps < TRAJECTORY_START] - START).max() < 0.012
    # a reader may miss a state on the wire; most steps are there in both runs
    common = sorted(set(runs[0]) & set(runs[1]))
    assert len(common) > 0.8 * RECORD_UNTIL / 2.5e-3
    for stamp in common:
        assert np.array_equal(runs[0][stamp], runs[1][stamp]), stamp


def test_a_bad_trajectory_is_refused_with_a_warning_and_the_arm_keeps_holding(
        simulator_with_client):
    rig = simulator_with_client(realtime_factor=2.0)
    simulator, client = rig.simulator, rig.client
    client.trajectories.publish(trajectory_message(0.0, joint_names=["joint1", "elbow"]))
    client.wait_for(lambda: any("joint trajectory rejected" in entry.msg
                                and "['elbow']" in entry.msg for entry in client.log),
                    "the warning")
    message = trajectory_message(0.0)
    message.points[3].positions[1] = float("nan")
    client.trajectories.publish(message)
    client.wait_for(lambda: simulator.trajectory_servo.rejected_count == 2, "the second")
    assert simulator.trajectory_servo.servo.active is None


def test_lockstep_is_refused_naming_the_parameters(ros_context):
    with pytest.raises(SimulatorInputError, match="command.interface joint_trajectory_"
                       "controller needs stepping_mode realtime"):
        SimulatorNode(context=ros_context, parameter_overrides=oh_1988_jtc(
            stepping_mode="lockstep"))
