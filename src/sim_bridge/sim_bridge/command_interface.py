"""Which interface the simulator takes its commands on (``command.interface``), and the names a
ros2_control controller's interface uses. No rclpy here.

* ``effort_commands``: sensor_msgs/JointState with name + effort on ``effort_commands`` (any order,
  any subset of the actuated joints), stamped with the state it answers (the lockstep contract).
* ``forward_command_controller``: std_msgs/Float64MultiArray on ``<command.controller>/commands``,
  as ros2_control's forward_command_controller (e.g. an effort_controllers/
  JointGroupEffortController) takes it: one value per joint of ``command.joints`` (the
  controller's ``joints`` parameter), in that order, layout ignored. The message has no stamp:
  every command counts as sent on arrival, so a lockstep command answers the latest state.
* ``joint_trajectory_controller``: trajectory_msgs/JointTrajectory on
  ``<command.controller>/joint_trajectory``, sampled each step as joint_trajectory_controller
  does and followed by the arm's own position servo (``servo.*``); realtime stepping only
  (trajectory_servo.py).
"""

from __future__ import annotations

import enum


class CommandInterface(enum.StrEnum):
    """``command.interface``: compares equal to its value."""

    EFFORT_COMMANDS = "effort_commands"
    FORWARD_COMMAND_CONTROLLER = "forward_command_controller"
    # trajectory_msgs/JointTrajectory on <command.controller>/joint_trajectory, followed by a
    # stand-in for joint_trajectory_controller and the arm's own position servo
    # (trajectory_servo.py, position_servo.py)
    JOINT_TRAJECTORY_CONTROLLER = "joint_trajectory_controller"


COMMAND_INTERFACES = tuple(interface.value for interface in CommandInterface)
DEFAULT_CONTROLLER = "effort_controller"  # command.controller: the ros2_control controller's name


def commands_topic(controller: str) -> str:
    """The topic a ros2_control controller named ``controller`` takes its commands on (relative:
    it follows the node's namespace, as the controller's own ``~/commands`` does under its
    controller manager's)."""
    return f"{controller.strip('/')}/commands"


def trajectory_topic(controller: str) -> str:
    """The topic a joint_trajectory_controller named ``controller`` takes trajectories on
    (relative, as ``commands_topic``)."""
    return f"{controller.strip('/')}/joint_trajectory"
