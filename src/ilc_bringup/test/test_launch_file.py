"""The launch file a full ROS install runs (`ros2 launch ilc_bringup learning_run.launch.py`).
launch is not on PyPI, so it is run here against stand-ins of launch and launch_ros that record
what it asks for: every argument it reads is declared, and every executable and parameter file it
names exists, in both layouts."""

import importlib.util
import pathlib
import sys
import types

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[3]
LAUNCH_FILE = pathlib.Path(__file__).resolve().parents[1] / "launch" / "learning_run.launch.py"


class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.values[self.name]


@pytest.fixture
def launch_module(monkeypatch):
    """The launch file imported with stand-in launch / launch_ros modules."""
    modules = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions")}
    modules["launch"].LaunchDescription = lambda entities: list(entities)
    modules["launch.actions"].DeclareLaunchArgument = Recorded
    modules["launch.actions"].OpaqueFunction = Recorded
    modules["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    modules["launch_ros.actions"].Node = Recorded
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.chdir(ROOT)  # params_dir defaults to ./params, as for a user in the workspace
    spec = importlib.util.spec_from_file_location("learning_run_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def executable(package, name):
    from ament_index_python.packages import get_package_prefix
    return pathlib.Path(get_package_prefix(package)) / "lib" / package / name


def test_the_launch_file_is_installed():
    from ament_index_python.packages import get_package_share_directory
    assert (pathlib.Path(get_package_share_directory("ilc_bringup")) / "launch"
            / LAUNCH_FILE.name).is_file()


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_every_argument_executable_and_parameter_file_it_names_exists(launch_module, layout):
    entities = launch_module.generate_launch_description()
    declared = {entity.args[0]: entity.kwargs["default_value"] for entity in entities
                if "default_value" in entity.kwargs}
    opaque = [entity for entity in entities if "function" in entity.kwargs]
    assert len(opaque) == 1
    source = LAUNCH_FILE.read_text()
    read = set(__import__("re").findall(r'LaunchConfiguration\("(\w+)"\)', source))
    assert read <= set(declared), f"arguments read but not declared: {read - set(declared)}"
    context = types.SimpleNamespace(values=dict(declared, layout=layout))
    nodes = opaque[0].kwargs["function"](context)
    expected = {"composed": {("ilc_learner", "learner"), ("ilc_bringup", "sim_and_controller")},
                "separate": {("ilc_learner", "learner"), ("sim_bridge", "simulator"),
                             ("ilc_controller", "controller")}}[layout]
    assert {(node.kwargs["package"], node.kwargs["executable"]) for node in nodes} == expected
    for node in nodes:
        assert executable(node.kwargs["package"], node.kwargs["executable"]).is_file()
        for parameters in node.kwargs["parameters"]:
            if isinstance(parameters, str):
                assert pathlib.Path(parameters).is_file(), parameters


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_the_learner_is_respawned_and_the_controller_waits_for_it(launch_module, layout):
    """A learner that dies is started again (a bounded number of times, after a delay), as ilc run
    does; meanwhile the controller waits for its answer (learner.fallback wait) for longer than
    that."""
    from ilc_bringup.run_plan import LEARNER_RESTARTS, WAIT_FOR_LEARNER_SEC
    entities = launch_module.generate_launch_description()
    declared = {entity.args[0]: entity.kwargs["default_value"]
                for entity in entities if "default_value" in entity.kwargs}
    opaque = next(entity for entity in entities if "function" in entity.kwargs)
    nodes = {node.kwargs["executable"]: node
             for node in opaque.kwargs["function"](
                 types.SimpleNamespace(values=dict(declared, layout=layout)))}
    learner = nodes.pop("learner").kwargs
    assert learner["respawn"] is True and learner["respawn_delay"] == 2.0
    assert learner["respawn_max_retries"] == LEARNER_RESTARTS
    # their death ends the run
    assert not any(node.kwargs.get("respawn") for node in nodes.values())
    controller = nodes["sim_and_controller" if layout == "composed"
                       else "controller"].kwargs["parameters"]
    run = next(parameters for parameters in controller
               if isinstance(parameters, dict) and "trial.count" in parameters)
    assert run["learner.fallback"] == "wait" \
        and run["learner.timeout"] == WAIT_FOR_LEARNER_SEC > 60.0
