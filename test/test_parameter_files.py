"""Every file in params/ is a ROS 2 parameter file that rcl itself accepts, and our
ROS-free reader (ilc_formats.parameter_files) sees in it exactly what a node sees."""

import pathlib

import pytest
import rclpy
from rclpy.node import Node

from ilc_formats.parameter_files import load_parameter_file

PARAMS = pathlib.Path(__file__).resolve().parents[1] / "params"
FILES = sorted(PARAMS.rglob("*.yaml"))


def same(seen, value) -> bool:
    """Equal as parameters: numbers to rounding, arrays element by element."""
    if isinstance(value, list):
        return len(list(seen)) == len(value) and all(same(a, b) for a, b in zip(list(seen), value))
    if isinstance(value, float):
        return seen == pytest.approx(value)
    return seen == value and type(seen) is type(value)


def test_there_are_scenario_and_robot_files():
    names = {path.name for path in FILES}
    for expected in ("deluca_paesano_ulivi_1989.yaml", "kavli_1992.yaml", "deluca_ulivi_1992.yaml",
                     "oh_bien_suh_1988_ltv.yaml", "oh_bien_suh_1988_two_link.yaml"):
        assert expected in names


def node_name_for(path) -> str:
    """The node a file configures: its one named section, or any name for a /** file."""
    import yaml
    sections = [name for name in yaml.safe_load(path.read_text()) if name != "/**"]
    return sections[0].split("/")[-1] if sections else "ilc_scenario"


# rcl's own parser, the one `--ros-args --params-file` uses, is the reference. (rclpy's
# parameter_dict_from_yaml_file is not: it re-reads each value from its Python repr, so a
# list [0.0, 1e-05] comes back as a string and "a: b" text as a mapping.)
@pytest.mark.parametrize("namespace", ["", "/arm1", "/cell/arm2"])
@pytest.mark.parametrize("path", FILES, ids=lambda path: str(path.relative_to(PARAMS)))
def test_a_node_started_with_params_file_sees_every_value_in_any_namespace(path, namespace,
                                                                           ros_domain_id):
    node_name = node_name_for(path)
    context = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context,
               domain_id=ros_domain_id)
    try:
        node = Node(node_name, namespace=namespace, context=context,
                    automatically_declare_parameters_from_overrides=True)
        ours = load_parameter_file(path, node_name=node.get_fully_qualified_name())
        assert ours, f"{path.name} has no parameters for node {node_name!r}"
        for name, value in ours.items():
            assert same(node.get_parameter(name).value, value), name
        node.destroy_node()
    finally:
        context.try_shutdown()
