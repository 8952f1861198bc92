"""The simulator as an arm that runs ros2_control: commands as a forward_command_controller takes
them (std_msgs/Float64MultiArray on <controller>/commands, in its joints' order), joint_states as
a joint_state_broadcaster publishes them (its own order, perhaps without velocities). The bytes
first, then the node in-process with a stand-in controller, on a ROS domain of its own."""

import math
import queue
import struct

import numpy as np
import pytest
from ilc_msgs.srv import ResetJoints
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from ilc_formats.joint_state_cdr import CdrFormatError
from ilc_formats.stamps import stamp_to_seconds
from ilc_ros.joint_states import read_float64_array
from ilc_ros.qos import COMMAND_QOS, STATE_QOS
from ilc_test_support import wait_until
from sim_bridge.command_interface import CommandInterface, commands_topic
from sim_bridge.commands import forward_command_efforts
from sim_bridge.errors import SimulatorInputError
from sim_bridge.simulator_node import SimulatorNode

FORWARD = {"command.interface": "forward_command_controller",
           "command.controller": "arm_effort_controller", "command.joints": ["joint3", "joint2"]}


# ------------------------------------------------------------------ the bytes
@pytest.mark.parametrize("dimensions", [0, 2])
def test_the_data_of_any_float64_multi_array_is_read_its_layout_skipped(dimensions):
    message = Float64MultiArray(data=[1.5, -2.0, 1e300])
    message.layout.dim = [MultiArrayDimension(label="x" * (k + 1), size=3, stride=3)
                          for k in range(dimensions)]
    message.layout.data_offset = 7
    assert read_float64_array(serialize_message(message)) == (1.5, -2.0, 1e300)
    assert read_float64_array(serialize_message(Float64MultiArray())) == ()


def test_big_endian_bytes_are_read_and_bytes_of_no_float64_multi_array_are_refused():
    big = (b"\x00\x00\x00\x00" + struct.pack(">III", 0, 0, 2) + bytes(4)
           + struct.pack(">2d", 3.0, -4.0))
    assert read_float64_array(big) == (3.0, -4.0)
    short = serialize_message(Float64MultiArray(data=[1.0, 2.0]))[:-8]
    with pytest.raises(CdrFormatError, match="end inside a Float64MultiArray of 2 values"):
        read_float64_array(short)
    with pytest.raises(CdrFormatError, match="too short"):
        read_float64_array(b"\x00\x01\x00\x00")
    with pytest.raises(CdrFormatError, match="encapsulation"):
        read_float64_array(b"\x07\x07" + bytes(30))


def test_a_forward_command_of_another_length_is_refused_naming_the_joints():
    assert forward_command_efforts((1.0, 2.0), ("joint3", "joint2")) == (1.0, 2.0)
    with pytest.raises(SimulatorInputError, match=r"3 values for the 2 joints \['joint3', "
                                                  r"'joint2'\] \(command.joints\)"):
        forward_command_efforts((1.0, 2.0, 3.0), ("joint3", "joint2"))


def test_the_interface_choices_are_the_enum_and_the_topic_follows_the_namespace():
    from sim_bridge.node_parameters import PARAMETERS
    spec = next(spec for spec in PARAMETERS if spec.name == "command.interface")
    assert set(CommandInterface) <= set(spec.choices)
    assert commands_topic("/arm/effort_controller/") == "arm/effort_controller/commands"


# ------------------------------------------------------------------ the node
class ForwardController:
    """The other end: joint_states in, Float64MultiArray out, the reset service, /rosout."""

    def __init__(self, context, topic="arm_effort_controller/commands"):
        self.node = Node("test_forward_controller", context=context)
        self.states, self.log = queue.Queue(), []
        self.node.create_subscription(JointState, "joint_states", self.states.put, STATE_QOS)
        self.node.create_subscription(Log, "/rosout", self.log.append, 100)
        self.commands = self.node.create_publisher(Float64MultiArray, topic, COMMAND_QOS)
        self.efforts = self.node.create_publisher(JointState, "effort_commands", COMMAND_QOS)
        self.reset_client = self.node.create_client(ResetJoints, "sim_bridge/reset")
        self._last = -math.inf

    def next_state(self, timeout=10.0) -> JointState:
        while True:
            state = self.states.get(timeout=timeout)
            stamp = stamp_to_seconds(state.header.stamp)
            if stamp > self._last:
                self._last = stamp
                return state

    def send(self, data):
        wait_until(lambda: self.commands.get_subscription_count() > 0,
                   what="the forward command subscriber")
        self.commands.publish(Float64MultiArray(data=[float(value) for value in data]))


@pytest.fixture
def arm(ros_context, spin):
    made = []

    def make(**parameters):
        simulator = SimulatorNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        controller = ForwardController(ros_context)
        made.append((spin(simulator, controller.node), simulator, controller))
        return simulator, controller

    yield make
    for spinner, simulator, controller in made:
        spinner.close()
        simulator.destroy_node()
        controller.node.destroy_node()


def by_name(state: JointState, field: str):
    return dict(zip(state.name, getattr(state, field)))


def test_forward_commands_step_the_lockstep_arm_once_each_in_the_controllers_joint_order(arm):
    simulator, controller = arm(**FORWARD, **{"joint_states.order": ["joint3", "joint2"],
                                              "joint_states.publish_velocity": False})
    assert simulator.get_parameter("command.joints").value == ["joint3", "joint2"]
    assert simulator.get_parameter("joint_states.order").value == ["joint3", "joint2"]
    state = controller.next_state()
    assert list(state.name) == ["joint3", "joint2"] and list(state.velocity) == []
    for k in range(1, 4):
        controller.send([10.0 * k, -20.0 * k])  # joint3, joint2
        state = controller.next_state()
        assert stamp_to_seconds(state.header.stamp) == pytest.approx(k * 4e-4)
        assert by_name(state, "effort") == {"joint3": 10.0 * k, "joint2": -20.0 * k}
    assert simulator.step_count == 3
    # nobody listens on effort_commands: the interface is the forward controller's alone
    assert controller.efforts.get_subscription_count() == 0
    # the reset's state is the published form too
    assert controller.reset_client.wait_for_service(timeout_sec=10)
    future = controller.reset_client.call_async(ResetJoints.Request(
        joint_names=["joint2", "joint3"], positions=[0.1, -0.2]))
    wait_until(future.done, 10, "the reset")
    reset = future.result().state
    assert list(reset.name) == ["joint3", "joint2"] and list(reset.velocity) == []
    assert by_name(reset, "position") == {"joint3": -0.2, "joint2": 0.1}


def test_a_bad_forward_command_is_rejected_whole_with_a_warning_and_still_steps(arm):
    simulator, controller = arm(**FORWARD)
    controller.next_state()
    controller.send([5.0, 6.0])
    held = controller.next_state()
    assert by_name(held, "effort") == {"joint3": 5.0, "joint2": 6.0}
    assert len(held.velocity) == 2  # published as before unless told otherwise
    for bad in ([1.0, 2.0, 3.0], [float("nan"), 1.0], []):
        controller.send(bad)
        state = controller.next_state()
        assert by_name(state, "effort") == {"joint3": 5.0, "joint2": 6.0}  # the held command
    assert simulator.rejected_command_count == 3 and simulator.step_count == 4
    wait_until(lambda: any("forward command rejected" in entry.msg for entry in controller.log),
               what="the warning")
    warned = " ".join(entry.msg for entry in controller.log)
    assert "3 values for the 2 joints" in warned


@pytest.mark.parametrize("parameters, problem", [
    ({**FORWARD, "command.joints": ["joint2", "joint9"]}, r"\['joint9'\] take no effort"),
    ({**FORWARD, "command.joints": ["joint2", "joint2"]}, "names a joint twice"),
    ({"joint_states.order": ["joint3"]}, "must name every joint of the robot once"),
    ({"command.interface": "position"}, "command.interface"),
])
def test_bad_interface_parameters_fail_at_construction_naming_the_problem(ros_context,
                                                                          parameters, problem):
    with pytest.raises(Exception, match=problem):
        SimulatorNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])


def test_the_default_interfaces_are_those_of_before(arm):
    simulator, controller = arm()
    assert simulator.get_parameter("command.interface").value == "effort_commands"
    assert simulator.get_parameter("command.joints").value == ["joint2", "joint3"]
    state = controller.next_state()
    assert list(state.name) == ["joint2", "joint3"] and len(state.velocity) == 2
    wait_until(lambda: controller.efforts.get_subscription_count() == 1,
               what="the effort_commands subscriber")
    assert controller.commands.get_subscription_count() == 0
    np.testing.assert_array_equal(state.effort, [0.0, 0.0])
