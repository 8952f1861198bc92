"""The simulator's ``command.interface: joint_trajectory_controller``: trajectories in, the arm's
own position servo (``position_servo``) turning them into efforts each step.

A stand-in for ros2_controllers' joint_trajectory_controller on a position-controlled arm: the
simulator subscribes ``<command.controller>/joint_trajectory`` (trajectory_msgs/
JointTrajectory, joint names in any order, a subset of ``command.joints``), samples the
trajectory in force at simulation time as the controller does (``trajectory_interpolation``)
and runs the servo's PD every step before the physics. A refused trajectory (the reason is
logged, throttled) changes nothing; ``~/reset`` drops every trajectory and holds the reset
position.

The controller runs on its controller manager's clock, not per message, so this mode steps in
realtime (one step per tick); lockstep is refused. Each tick is exactly one step and the
trajectory is sampled at simulation time, so with the trajectory stamped at a future
simulation time (arriving before it) the arm's motion depends on simulation time only, not on
the wall-clock pace (``realtime_factor``) or on when the message arrived.
"""

from __future__ import annotations

from typing import Callable, Mapping, Optional

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from ilc_formats.stamps import stamp_to_seconds
from ilc_ros.parameters import show_values_in_force

from .command_interface import CommandInterface, trajectory_topic
from .errors import SimulatorInputError
from .node_parameters import PARAMETERS
from .position_servo import PositionServo, servo_joints
from .trajectory_interpolation import checked_trajectory

TRAJECTORY_QOS_DEPTH = 10  # reliable, volatile: as the controller's own subscription
WARNING_THROTTLE_SEC = 1.0


def servo_from_parameters(simulator, values: Mapping) -> PositionServo:
    """The servo for a built ``ArmSimulator`` from the node's values (``command.joints``,
    ``servo.*``); SimulatorInputError names what does not fit the robot."""
    spec = simulator.description.spec
    motor_of = {transmission.link_joint: transmission.motor_joint
                for transmission in spec.elastic}
    commanded = list(values.get("command.joints") or simulator.link_joint_names)
    joints = servo_joints(commanded, values.get("servo.fed_back_joints") or None,
                          simulator.joint_names, simulator.actuated_joint_names, motor_of)
    servo = PositionServo(joints, values["servo.kp"], values["servo.kd"],
                          [simulator.effort_limits[name] for name in joints.actuated],
                          simulator.time_step)
    if not np.any(servo.kp > 0.0):
        raise SimulatorInputError("command.interface joint_trajectory_controller needs the "
                                  "servo's stiffness: give servo.kp (N m/rad, > 0)")
    return servo


class TrajectoryServoPort:
    """The subscription, the servo and the per-step efforts of the trajectory mode.

    ``clock_offset``: published time minus simulation time (stamps are published time).
    """

    def __init__(self, node, simulator, values: Mapping, clock_offset: Callable[[], float]):
        self._node = node
        self._simulator = simulator
        self._clock_offset = clock_offset
        self.servo = servo_from_parameters(simulator, values)
        self.rejected_count = 0
        self.topic = trajectory_topic(values["command.controller"])
        self.subscription = node.create_subscription(JointTrajectory, self.topic,
                                                     self._on_trajectory, TRAJECTORY_QOS_DEPTH)
        self.hold_current()
        node.get_logger().info(self.describe())

    def describe(self) -> str:
        joints = self.servo.joints
        return (f"joint trajectories on {self._node.resolve_topic_name(self.topic)} for "
                f"{list(joints.commanded)}, servo PD on {list(joints.fed_back)} "
                f"(kp {self.servo.kp.tolist()} N m/rad, kd {self.servo.kd.tolist()} N m s/rad) "
                f"driving {list(joints.actuated)}")

    def hold_current(self) -> None:
        """Hold where the commanded joints are (start-up, ~/reset)."""
        positions = self._simulator.state().positions
        self.servo.hold(positions[self.servo.joints.commanded_index])

    def before_step(self) -> None:
        """Set the servo's efforts for the step about to run."""
        simulator = self._simulator
        state = simulator.state()
        efforts = self.servo.efforts(simulator.time, state.positions, state.velocities)
        simulator.set_efforts_by_name(self.servo.joints.actuated, efforts.tolist())

    def _on_trajectory(self, message: JointTrajectory) -> None:
        stamp = stamp_to_seconds(message.header.stamp)
        start = 0.0 if stamp == 0.0 else stamp - self._clock_offset()
        points = [(stamp_to_seconds(point.time_from_start), point.positions, point.velocities,
                   point.accelerations) for point in message.points]
        try:
            trajectory = checked_trajectory(message.joint_names, start, points,
                                            self.servo.joints.commanded, self._simulator.time)
        except SimulatorInputError as error:
            self.rejected_count += 1
            self._node.get_logger().warning(f"joint trajectory rejected: {error}",
                                            throttle_duration_sec=WARNING_THROTTLE_SEC)
            return
        self.servo.receive(trajectory)


def trajectory_servo_port(node, simulator, interface, values: Mapping,
                          clock_offset: Callable[[], float]) -> Optional[TrajectoryServoPort]:
    """The trajectory mode of a simulator node, None in the other modes; shows the value in
    force of ``servo.fed_back_joints`` either way. ``interface``: the node's InterfaceOptions
    (``command.joints`` in force), ``values`` the declared table's."""
    trajectory_mode = interface.command_interface == CommandInterface.JOINT_TRAJECTORY_CONTROLLER
    fed_back = list(values.get("servo.fed_back_joints") or interface.command_joints)
    show_values_in_force(node, PARAMETERS, {"servo.fed_back_joints": fed_back})
    if not trajectory_mode:
        return None
    if values["stepping_mode"] != "realtime":
        raise SimulatorInputError(
            f"command.interface {CommandInterface.JOINT_TRAJECTORY_CONTROLLER} needs "
            f"stepping_mode realtime (got {values['stepping_mode']}): the controller samples "
            "its trajectory on the controller manager's clock, not once per message; "
            "realtime_factor > 1 runs faster than wall time")
    return TrajectoryServoPort(node, simulator, {
        "command.joints": list(interface.command_joints),
        "command.controller": interface.command_controller,
        "servo.kp": values["servo.kp"], "servo.kd": values["servo.kd"],
        "servo.fed_back_joints": fed_back}, clock_offset)
