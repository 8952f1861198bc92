"""The launch files run here against stand-ins of launch and launch_ros (not on PyPI) that record
what they ask for, and what launch_ros would make of a recorded Node: the --ros-args of the
process it starts."""

from __future__ import annotations

import dataclasses
import importlib.util
import pathlib
import sys
import types
from typing import Dict, List, Optional

import pytest
import yaml

LAUNCH_DIRECTORY = pathlib.Path(__file__).resolve().parents[1] / "launch"
NOT_GIVEN = object()   # a DeclareLaunchArgument without a default: the user must give it


class Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context.values[self.name]


@dataclasses.dataclass
class LaunchFile:
    """A launch file's description: its declared arguments and its OpaqueFunction."""

    path: pathlib.Path
    entities: list

    @property
    def declared(self) -> Dict[str, object]:
        return {entity.args[0]: entity.kwargs.get("default_value", NOT_GIVEN)
                for entity in self.entities if entity.args}

    @property
    def read(self) -> set:
        import re
        return set(re.findall(r'(?:LaunchConfiguration|_argument)\((?:context, )?"(\w+)"\)',
                              self.path.read_text()))

    def nodes(self, **arguments) -> List[Recorded]:
        """The Node actions for these arguments (the others at their defaults), as ros2 launch
        gets them when it runs the OpaqueFunction."""
        values = {name: default for name, default in self.declared.items()
                  if default is not NOT_GIVEN}
        values.update({name: str(value) for name, value in arguments.items()})
        missing = set(self.declared) - set(values)
        assert not missing, f"{self.path.name} needs {missing}"
        (opaque,) = [entity for entity in self.entities if "function" in entity.kwargs]
        return opaque.kwargs["function"](types.SimpleNamespace(values=values))


@pytest.fixture
def launch_file(monkeypatch):
    """launch_file(name) -> LaunchFile of src/ilc_bringup/launch/<name>, imported with the
    stand-ins."""
    modules = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions")}
    modules["launch"].LaunchDescription = lambda entities: list(entities)
    modules["launch.actions"].DeclareLaunchArgument = Recorded
    modules["launch.actions"].OpaqueFunction = Recorded
    modules["launch.actions"].Shutdown = Recorded
    modules["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    modules["launch_ros.actions"].Node = Recorded
    for name, module in modules.items():
        monkeypatch.setitem(sys.modules, name, module)

    def load(name: str) -> LaunchFile:
        path = LAUNCH_DIRECTORY / name
        spec = importlib.util.spec_from_file_location(name.replace(".", "_"), path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return LaunchFile(path, module.generate_launch_description())
    return load


def launched_arguments(node: Recorded, directory: pathlib.Path) -> List[str]:
    """The --ros-args launch_ros gives the process of ``node``: ``-r __ns:=/<ns>`` for a
    namespace, then ``--params-file`` for each entry of ``parameters``, a dict written (into
    ``directory``) as launch_ros writes one, a file keyed ``/**``."""
    namespace: Optional[str] = node.kwargs.get("namespace") or ""
    arguments = ["-r", f"__ns:=/{namespace.strip('/')}"] if namespace.strip("/") else []
    for index, entry in enumerate(node.kwargs.get("parameters", [])):
        if isinstance(entry, dict):
            path = pathlib.Path(directory) / f"launch_params_{node.kwargs['executable']}_{index}"
            path.write_text(yaml.dump({"/**": {"ros__parameters": entry}},
                                      default_flow_style=False))
            entry = path
        arguments += ["--params-file", str(entry)]
    return arguments


@pytest.fixture
def ros_arguments_of():
    """ros_arguments_of(node, directory): ``launched_arguments``."""
    return launched_arguments
