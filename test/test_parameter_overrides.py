"""A parameter table declared on a node sees its overrides through rclpy's public API only.

The node is created with ``automatically_declare_parameters_from_overrides=True`` (rclpy
declares every override), and ``ilc_ros.parameters`` re-declares the table's entries with
their descriptors: files with ``/**`` and namespaced sections and ``-p`` still apply, an
integer given for a double is taken, read-only entries stay read-only, the overrides no table
names are reported and undeclared, and a program's default gives way to what the user gives.
"""

import pytest
import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter

from ilc_formats.parameter_files import ParameterError
from ilc_formats.parameter_table import (FROM_NODE, REQUIRED, ParameterSpec,
                                         ParameterTable, ParameterType)
from ilc_ros.node_main import executor_parameters
from ilc_ros.parameters import (declare_table, set_program_defaults,
                                show_values_in_force, unknown_overrides)
from ilc_test_support import PARAMS, wait_until

NODE = "tabled"
TABLE = ParameterTable(NODE, [
    ParameterSpec("gain", 1.0, "a double, read-only", minimum=0.0, maximum=10.0),
    ParameterSpec("count", 3, "an integer settable at run time", minimum=0, maximum=9,
                  read_only=False),
    ParameterSpec("label", REQUIRED, "required text", type=ParameterType.STRING),
    ParameterSpec("derived", FROM_NODE, "shown by the node", type=ParameterType.DOUBLE_ARRAY),
    *executor_parameters(),
])
ROS_OWN = {"use_sim_time", "start_type_description_service"}


@pytest.fixture
def started(tmp_path, ros_domain_id):
    """started(*ros_arguments, namespace="") -> a node of TABLE's name on a context of its own."""
    contexts, nodes = [], []

    def start(*ros_arguments, namespace="", declare_overrides=True):
        context = rclpy.context.Context()
        rclpy.init(args=["--ros-args", *ros_arguments], context=context,
                   domain_id=ros_domain_id)
        contexts.append(context)
        node = Node(NODE, namespace=namespace, context=context,
                    automatically_declare_parameters_from_overrides=declare_overrides)
        nodes.append(node)
        return node

    yield start
    for node in nodes:
        node.destroy_node()
    for context in contexts:
        context.try_shutdown()


def write(path, text):
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("namespace", ["", "/arm1"])
def test_files_with_wildcard_and_named_sections_and_p_apply_and_unknown_keys_are_undeclared(
        started, tmp_path, namespace):
    shared = write(tmp_path / "shared.yaml",
                   "/**:\n  ros__parameters:\n    gain: 2\n    typo_key: 1.5\n")
    own = write(tmp_path / "own.yaml", f"/**/{NODE}:\n  ros__parameters:\n    label: ours\n"
                f"    other:\n      nested: [1, 2]\n")
    node = started("--params-file", shared, "--params-file", own, "-p", "count:=5",
                   namespace=namespace)
    values = declare_table(node, TABLE)
    assert values == {"gain": 2.0, "count": 5, "label": "ours", "executor": "single",
                      "busy_wait": False}
    assert unknown_overrides(node, TABLE) == ["other.nested", "typo_key"]
    declared = set(node.get_parameters_by_prefix(""))
    assert declared == {"gain", "count", "label", "derived", "executor", "busy_wait"} | ROS_OWN
    assert node.get_parameter("gain").value == 2  # as given: the table's check made it 2.0


def test_read_only_entries_stay_read_only_and_settable_ones_are_checked(started):
    node = started("-p", "label:=x", "-p", "gain:=4.0",
                   "-p", "start_type_description_service:=false")
    declare_table(node, TABLE)
    unknown_overrides(node, TABLE)
    refused = node.set_parameters([Parameter("gain", value=5.0)])[0]
    assert not refused.successful
    assert not node.set_parameters([Parameter("count", value=12)])[0].successful  # out of range
    assert node.set_parameters([Parameter("count", value=7)])[0].successful
    assert node.describe_parameter("label").read_only
    # rclpy's own read-only parameter stays read-only when given (the override declared it first)
    assert node.describe_parameter("start_type_description_service").read_only
    assert node.get_parameter("start_type_description_service").value is False
    show_values_in_force(node, TABLE, {"derived": [0.5, 1.5]})
    assert list(node.get_parameter("derived").value) == [0.5, 1.5]
    assert node.describe_parameter("derived").read_only


def test_a_missing_required_entry_and_a_wrong_type_are_refused_naming_them(started):
    with pytest.raises(ParameterError, match="'label' is required"):
        declare_table(started(), TABLE)
    with pytest.raises(ParameterError, match="'count'"):
        declare_table(started("-p", "label:=x", "-p", "count:=many"), TABLE)


def test_a_program_default_gives_way_to_the_users_value(started):
    node = started("-p", "label:=x")
    set_program_defaults(node.context, {"executor": "events"})
    assert declare_table(node, TABLE)["executor"] == "events"
    assert node.get_parameter("executor").value == "events"  # what `ros2 param get` shows

    node = started("-p", "label:=x", "-p", "executor:=single")
    set_program_defaults(node.context, {"executor": "events"})
    assert declare_table(node, TABLE)["executor"] == "single"


def test_a_node_created_without_declaring_its_overrides_is_refused_loudly(started):
    node = started("-p", "label:=x", declare_overrides=False)
    with pytest.raises(RuntimeError, match="automatically_declare_parameters_from_overrides"):
        declare_table(node, TABLE)


@pytest.mark.parametrize("given, expected", [((), "events"),
                                             (("-p", "executor:=single"), "single")])
def test_a_programs_default_executor_is_the_parameter_every_node_shows_unless_given(
        ros_processes, ros_context, spin, call_service, given, expected):
    process = ros_processes.start("ilc_bringup", "sim_and_controller",
                                  "--params-file", str(PARAMS / "sim_oh_1988.yaml"),
                                  "--params-file", str(PARAMS / "controller_oh_1988.yaml"), *given)
    probe = Node("executor_probe", context=ros_context)
    spin(probe)
    try:
        for name in ("/sim_bridge", "/ilc_controller"):
            getter = probe.create_client(GetParameters, f"{name}/get_parameters")
            wait_until(getter.service_is_ready, 60, f"{name} on the graph", (process,))
            answer = call_service(getter, GetParameters.Request(names=["executor"]), timeout=30)
            assert [value.string_value for value in answer.values] == [expected], name
    finally:
        code, output = ros_processes.stop(process)
        probe.destroy_node()
    assert code == 0 and "Traceback" not in output, output
