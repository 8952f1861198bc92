"""What the launch files start, decided here without launch (which is not on PyPI), so that ``ilc
run`` and the tests use the same code.

* learning_run.launch.py: the run ``ilc run`` plans (``run_plan.plan_new_run``: the learner's
  file merged with the controller's trajectory, the run's settings, the run directory), written
  into the run directory, and its ``processes()``;
* learner.launch.py: the learner alone, on a scenario file of the user's;
* controller.launch.py: the controller alone, on the user's robot file.

Each in a namespace when one is given (one robot of several): the shipped files are keyed
``/**/<node>`` and every name the nodes use is relative, so they all resolve inside it.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import Dict, List, Tuple, Union

from ilc_formats.errors import ILCInputError
from ilc_formats.parameter_files import load_parameter_file

from .processes import ProcessSpec
from .run_plan import LAYOUTS, RunPlan, plan_new_run

OVERRIDE_SEPARATOR = ";"   # overrides:="a=1;b=[1.0, 2.0]": a list's commas stay in its value
ParameterValue = Union[str, int, float, bool, List[float]]


def namespace_of(text: str) -> str:
    """A launch argument's namespace, relative ("arm1", "cell/arm2"; "" for none)."""
    return text.strip().strip("/")


def scenario_path(scenario: str, params_directory: pathlib.Path) -> pathlib.Path:
    """``scenario:=NAME`` is params_directory/NAME.yaml; a path (it ends in .yaml or names a
    directory) is taken as it is."""
    text = scenario.strip()
    if not text:
        raise ILCInputError("scenario: empty; give a scenario name or a .yaml file")
    if text.endswith(".yaml") or os.sep in text:
        return pathlib.Path(text).absolute()
    return pathlib.Path(params_directory) / f"{text}.yaml"


def override_list(text: str) -> List[str]:
    """``overrides:="NAME=VALUE;..."`` as ``ilc run --set`` takes them."""
    overrides = [item.strip() for item in text.split(OVERRIDE_SEPARATOR) if item.strip()]
    for item in overrides:
        if "=" not in item:
            raise ILCInputError(f"overrides: {item!r} is not NAME=VALUE (separate several with "
                                f"{OVERRIDE_SEPARATOR!r})")
    return overrides


def trial_count_of(text: str) -> int:
    """``trials:=K`` (K >= 1), or 0 for "" (the scenario's scenario.trials)."""
    if not text.strip():
        return 0
    try:
        count = int(text)
    except ValueError:
        count = 0
    if count < 1:
        raise ILCInputError(f"trials:={text}: must be a whole number of trials, 1 or more")
    return count


@dataclasses.dataclass(frozen=True)
class LearningRunRequest:
    """What learning_run.launch.py's arguments ask for."""

    scenario: str
    params_directory: pathlib.Path
    layout: str = "composed"
    trials: int = 0                 # 0: the scenario's scenario.trials, as ilc run
    run_directory: str = ""         # "": runs/<scenario>-<time>/ under the working directory
    robot: str = ""                 # "": the scenario's own (scenario.robot)
    overrides: Tuple[str, ...] = ()
    namespace: str = ""


def learning_run(request: LearningRunRequest) -> Tuple[RunPlan, List[ProcessSpec]]:
    """The run ``ilc run`` would plan for the same scenario, overrides, trials and layout,
    written into its directory, and its processes (in the namespace, if any)."""
    if request.layout not in LAYOUTS:
        raise ILCInputError(f"layout:={request.layout}: must be one of {', '.join(LAYOUTS)}")
    overrides = list(request.overrides)
    if request.robot.strip():
        overrides.append(f"scenario.robot={request.robot.strip()}")
    files = [scenario_path(request.scenario, request.params_directory)]
    plan, _ = plan_new_run(files, overrides, request.trials or None, request.layout,
                           directory=request.run_directory or None)
    plan.write()
    namespace = namespace_of(request.namespace)
    return plan, [spec.in_namespace(namespace) if namespace else spec
                  for spec in plan.processes()]


@dataclasses.dataclass(frozen=True)
class NodeLaunch:
    """One node a launch file starts alone: its parameter files, then ``settings`` (the launch
    arguments' own values, applied after the files), in ``namespace``."""

    package: str
    executable: str
    parameter_files: Tuple[str, ...]
    settings: Dict[str, ParameterValue]
    namespace: str = ""


def _existing_file(argument: str, text: str) -> pathlib.Path:
    if not text.strip():
        raise ILCInputError(f"{argument}: give a parameter file ({argument}:=/path/to/file.yaml)")
    path = pathlib.Path(text.strip()).absolute()
    if not path.is_file():
        raise ILCInputError(f"{argument}:={text}: no such file")
    return path


def _directories(**given: str) -> Dict[str, ParameterValue]:
    """{parameter: absolute directory} of the directories given ("" leaves the node's
    default)."""
    return {name: str(pathlib.Path(value.strip()).absolute())
            for name, value in given.items() if value.strip()}


def learner_alone(scenario_file: str, store_directory: str = "", trial_directory: str = "",
                  namespace: str = "") -> NodeLaunch:
    """The learner on the user's scenario file (checked now: a scenario that does not build is
    refused with its reason, not in the child)."""
    from ilc_core.scenario import load_scenario
    path = _existing_file("scenario_file", scenario_file)
    load_scenario([path], [])
    return NodeLaunch("ilc_learner", "learner", (str(path),),
                      _directories(**{"store.directory": store_directory,
                                      "trial.directory": trial_directory}),
                      namespace_of(namespace))


def controller_alone(controller_file: str, trial_directory: str = "",
                     namespace: str = "") -> NodeLaunch:
    """The controller on the user's robot file (checked now, as the node would read it)."""
    from ilc_controller.settings import build_controller
    path = _existing_file("controller_file", controller_file)
    build_controller(load_parameter_file(path, "ilc_controller"), source=str(path))
    return NodeLaunch("ilc_controller", "controller", (str(path),),
                      _directories(**{"trial.directory": trial_directory}),
                      namespace_of(namespace))
