"""Where the controller's commands go (``command.interface``), and in which order. No rclpy here.

* ``effort_commands``: sensor_msgs/JointState (name + effort of the actuated joints) on
  ``effort_commands``, stamped with the joint state it answers: a lockstep simulator measures a
  command's age from that stamp.
* ``forward_command_controller``: std_msgs/Float64MultiArray on ``<command.controller>/commands``,
  what ros2_control's forward_command_controller (an effort_controllers/
  JointGroupEffortController) takes: ``data`` holds one effort per joint of ``command.joints``
  (that controller's ``joints`` parameter) in that order, the layout is left empty. The message
  has no stamp, so the lockstep contract degrades: a command counts as sent when it arrives, and
  it answers the latest state the robot published (the controller still answers each state once,
  in order, as it does on effort_commands).
"""

from __future__ import annotations

import enum
from typing import Sequence

import numpy as np

from ilc_formats.parameter_files import ParameterError


class CommandInterface(enum.StrEnum):
    """``command.interface``: compares equal to its value."""

    EFFORT_COMMANDS = "effort_commands"
    FORWARD_COMMAND_CONTROLLER = "forward_command_controller"


COMMAND_INTERFACES = tuple(interface.value for interface in CommandInterface)
DEFAULT_CONTROLLER = "effort_controller"


def commands_topic(controller: str) -> str:
    """``<controller>/commands``, relative: it follows the node's namespace, as the ros2_control
    controller's ``~/commands`` follows its controller manager's."""
    return f"{controller.strip('/')}/commands"


def command_order(actuated: Sequence[str], command_joints: Sequence[str],
                  source: str = "parameters") -> np.ndarray:
    """The index, in the actuated joints' order of a command row, of each joint of
    ``command_joints`` (the forward controller's ``joints``): ``row[order]`` is its ``data``.
    ParameterError unless ``command_joints`` names each actuated joint exactly once (a forward
    controller takes a value for every joint it claims: one that claims a joint the controller
    does not command would hold it at whatever it is sent, one that lacks a joint leaves it
    uncommanded)."""
    actuated, joints = list(actuated), list(command_joints)
    if len(set(joints)) != len(joints) or sorted(joints) != sorted(actuated):
        missing = [name for name in actuated if name not in joints]
        extra = [name for name in joints if name not in actuated]
        raise ParameterError(
            f"{source}: parameter 'command.joints' {joints} must name each actuated joint "
            f"{actuated} once (the forward controller's joints parameter, in its order)"
            + (f"; missing {missing}" if missing else "")
            + (f"; not actuated {extra}" if extra else "")
            + ("; a joint named twice" if len(set(joints)) != len(joints) else ""))
    return np.array([actuated.index(name) for name in joints], dtype=int)


def forward_command_data(command: np.ndarray, order: np.ndarray) -> np.ndarray:
    """A command row (actuated joints' order) as the forward controller's ``data``."""
    return np.asarray(command, dtype=float)[order]
