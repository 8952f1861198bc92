"""The controller's command publisher over the topics (hardware.port topics, command_output.py):
the publisher of command.interface, and how a command row becomes its bytes."""

from __future__ import annotations

from typing import Callable, Tuple

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from ilc_formats import topics
from ilc_ros.joint_states import EffortCommandEncoder, Float64ArrayWriter
from ilc_ros.qos import COMMAND_QOS

from .command_output import CommandInterface, command_order, commands_topic, forward_command_data


def command_publisher(node, s, source: str) -> Tuple[object, Callable, str]:
    """(publisher, encode(stamp, command) -> bytes, what it sends) of the settings ``s`` on
    ``node``."""
    if s.command_interface is CommandInterface.FORWARD_COMMAND_CONTROLLER:
        order, writer = (command_order(s.actuated_joints, s.command_joints, source),
                         Float64ArrayWriter(len(s.command_joints)))
        publisher = node.create_publisher(Float64MultiArray, commands_topic(s.command_controller),
                                          COMMAND_QOS)
        return (publisher, lambda stamp, command: writer.write(forward_command_data(command,
                                                                                    order)),
                f"std_msgs/Float64MultiArray of {list(s.command_joints)}, unstamped")
    encoder = EffortCommandEncoder(s.actuated_joints)
    publisher = node.create_publisher(JointState, topics.EFFORT_COMMANDS.name, COMMAND_QOS)
    return publisher, encoder.encode, "sensor_msgs/JointState, stamped"
