"""Every file in params/ is a ROS 2 parameter file that rcl itself accepts, and our
ROS-free reader sees in it exactly what a node sees."""

import pathlib

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

from ilc_learner.params import load_parameter_file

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


@pytest.mark.parametrize("path", FILES, ids=lambda path: str(path.relative_to(PARAMS)))
def test_reader_agrees_with_rclpy(path):
    ours = load_parameter_file(path)
    theirs = {name: parameter_value_to_python(message.value)
              for name, message in parameter_dict_from_yaml_file(str(path), use_wildcard=True).items()}
    assert set(ours) == set(theirs)
    for name, value in ours.items():
        assert same(theirs[name], value), name


@pytest.mark.parametrize("path", [path for path in FILES if path.parent == PARAMS and not path.name.startswith("sim_")],
                         ids=lambda path: path.name)
def test_a_node_started_with_params_file_sees_the_scenario(path, ros_domain_id):
    context = rclpy.context.Context()
    rclpy.init(args=["--ros-args", "--params-file", str(path)], context=context, domain_id=ros_domain_id)
    try:
        node = Node("ilc_learner", context=context, automatically_declare_parameters_from_overrides=True)
        ours = load_parameter_file(path, node_name="ilc_learner")
        for name, value in ours.items():
            assert same(node.get_parameter(name).value, value), name
        node.destroy_node()
    finally:
        context.try_shutdown()
