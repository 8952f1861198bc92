"""What a learning run starts, and where everything of it goes.

A run directory holds all of one run::

    run.json                 what was run: scenario files, layout, trials, how often resumed
    params/                  the parameter files given (copies); learner.yaml, the learner's
                             parameters (the scenario on the controller's trajectory, see
                             ``learner_parameters``); run.yaml, the controller's run settings
                             (and the scenario's excitation.*, when it excites trials), and the
                             simulator's: the scenario's noise.*, the first trial's index
    trials/                  the controller's trial bags (trial_0001, ...)
    store/                   the learner's memory store
    logs/<process>.log       every process's output
    plots/                   error per trial, error along the trial, memory against feedback,
                             the certificate
    summary.json             the table of every trial (as ``ilc run --json`` prints it)
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import pathlib
import shutil
from typing import List, Sequence, Tuple

import yaml

from ilc_core.learning.admission import identity_of
from ilc_core.scenario import merge_parameters, scenario_from_parameters
from ilc_core.trial import INJECTION_EFFORT, ILCInputError
from ilc_formats.parameter_files import load_parameter_file, nest
from ilc_formats.trial_noise import NoiseSpec

from .processes import ProcessSpec

LAYOUTS = ("composed", "separate")
EXCITATION_PREFIX = "excitation."
NOISE_PREFIX = "noise."
RUN_FILE = "run.json"
WAIT_FOR_LEARNER_SEC = 600.0
# how often a learner that died is started again, by default (ilc run, the launch file)
LEARNER_RESTARTS = 3


@dataclasses.dataclass(frozen=True)
class RobotFiles:
    simulator: pathlib.Path
    controller: pathlib.Path


def robot_files(scenario, search: Sequence[pathlib.Path]) -> RobotFiles:
    """params/sim_<robot>.yaml and params/controller_<robot>.yaml of the scenario's robot."""
    if not scenario.robot:
        raise ILCInputError(
            f"scenario {scenario.name} has no simulated robot (scenario.robot): its plant is the "
            f"engine's "
            f"model ({scenario.plant.loop.__class__.__name__}); run it with `ilc simulate "
            f"{' '.join(scenario.sources)}`")
    for directory in search:
        simulator = directory / f"sim_{scenario.robot}.yaml"
        controller = directory / f"controller_{scenario.robot}.yaml"
        if simulator.is_file() and controller.is_file():
            return RobotFiles(simulator, controller)
    raise ILCInputError(f"scenario {scenario.name}: no sim_{scenario.robot}.yaml and "
                        f"controller_{scenario.robot}.yaml "
                        f"in {[str(d) for d in search]}")


# What the learner takes from the controller's file: the robot plays that trajectory on those
# joints at that period, closed by that feedback law, so the learner learns on exactly that loop
# (its certificate's models and its laws use the controller's gains).
TRAJECTORY_KEYS = ("joints", "sample_period")
LOOP_PREFIXES = ("reference.", "controller.")
# The learner's largest |memory| per joint: the controller's effort limit unless the scenario sets
# it.
SAFETY_LIMIT = "guard.max_abs"


def learner_parameters(scenario_files, overrides, controller_file) -> dict:
    """The learner's flat parameters: the scenario (files, then --set), with the joints, sample
    period and reference of the controller's file, and (unless the scenario sets it) the safety
    envelope's guard.max_abs from the controller's effort limit. ILCInputError when the scenario's
    law cannot learn what the controller plays (other joints, injection) or the two references
    differ."""
    from ilc_controller.settings import build_controller
    controller_values = load_parameter_file(controller_file, "ilc_controller")
    controller = build_controller(controller_values, source=str(controller_file))
    flat = {key: value for key, value in merge_parameters(scenario_files, overrides).items()
            if not key.startswith("reference.")}
    flat.update({key: value for key, value in controller_values.items()
                 if key in TRAJECTORY_KEYS or key.startswith(LOOP_PREFIXES)})
    source = " + ".join(str(path) for path in scenario_files) \
        + f" on {controller_file.name}'s trajectory"
    scenario = scenario_from_parameters(flat, source,
                                        default_name=pathlib.Path(scenario_files[0]).stem)
    identity, settings = identity_of(scenario), controller.settings
    if identity.injection != settings.injection:
        raise ILCInputError(f"{source}: the {scenario.law.name} law learns a "
                            f"{identity.injection} memory, the "
                            f"controller injects at {settings.injection}")
    reference = controller.reference.position
    if reference.shape != scenario.plant.reference.position.shape or \
            float(abs(reference - scenario.plant.reference.position).max()) > 1e-9:
        raise ILCInputError(f"{source}: the scenario builds another reference than "
                            f"{controller_file.name} plays")
    if identity.injection == INJECTION_EFFORT and SAFETY_LIMIT not in flat \
            and settings.effort_limit_or_none:
        # the safety envelope: no effort memory larger than the controller can apply (.inf: that
        # joint unbounded)
        flat[SAFETY_LIMIT] = list(settings.effort_limit)
    return flat


def excitation_overrides(trials: Sequence[int]) -> List[str]:
    """``ilc run --excite K,...``: the scenario's excitation, a multisine, on those trials, as the
    overrides that say so for the learner's scenario and, through it, for the controller."""
    if not trials:
        return []
    return ["excitation.kind=multisine",
            f"excitation.trials={sorted(set(int(k) for k in trials))}"]


def controller_excitation(learner: dict) -> dict:
    """The scenario's ``excitation.*`` for the controller, which plays it (its own keys only), or
    {} when the scenario excites no trial. A scenario's ``trials: []`` (every trial) is the
    controller's [0]: a ROS parameter cannot be an empty integer array."""
    from ilc_controller.excitation_settings import EVERY_TRIAL
    from ilc_controller.node_parameters import PARAMETERS
    if learner.get("excitation.kind", "none") == "none":
        return {}
    flat = {key: value for key, value in learner.items()
            if key.startswith(EXCITATION_PREFIX) and key in PARAMETERS}
    if not flat.get("excitation.trials", [EVERY_TRIAL]):
        flat["excitation.trials"] = [EVERY_TRIAL]
    return flat


def simulator_settings(learner: dict, first_trial: int) -> dict:
    """The simulator's share of the scenario (flat): its noise.*, which the simulated arm draws
    trial by trial as the engine does (sim_bridge/trial_noise_source.py), and the index of the
    trial its first reset starts, so that trial k (also of a resumed run) draws trial k's
    realisation. The learner keeps noise.* among its scenario parameters (it learns on that
    scenario); the controller is not given them."""
    given = {key: value for key, value in learner.items() if key.startswith(NOISE_PREFIX)}
    # as ROS parameters take them (doubles, not a YAML file's integers), every key once given
    settings = NoiseSpec.from_flat(given, NOISE_PREFIX).to_flat(NOISE_PREFIX) if given else {}
    settings["trial.first_index"] = int(first_trial)
    return settings


@dataclasses.dataclass
class RunPlan:
    directory: pathlib.Path
    scenario_files: List[pathlib.Path]
    overrides: List[str]
    robot: RobotFiles
    trials: int
    layout: str
    first_trial: int = 1
    resumed: int = 0
    learner: dict = dataclasses.field(default_factory=dict)   # learner_parameters(...)
    # the identification trials (--excite)
    excite: Tuple[int, ...] = ()
    # more simulator files after the robot's (--sim-params): what the simulated robot really is,
    # e.g. params/sim_deluca_1989_perturbed.yaml; the learner and the controller never read them
    simulator_extra: Tuple[pathlib.Path, ...] = ()

    @property
    def trial_directory(self) -> pathlib.Path:
        return self.directory / "trials"

    @property
    def store_directory(self) -> pathlib.Path:
        return self.directory / "store"

    @property
    def log_directory(self) -> pathlib.Path:
        return self.directory / "logs"

    @property
    def plot_directory(self) -> pathlib.Path:
        return self.directory / "plots"

    @property
    def params_directory(self) -> pathlib.Path:
        return self.directory / "params"

    def write(self) -> None:
        """run.json, and the parameter files copied into params/ with the run's own settings."""
        self.params_directory.mkdir(parents=True, exist_ok=True)
        for path in (*self.scenario_files, self.robot.simulator, *self.simulator_extra,
                     self.robot.controller):
            target = self.params_directory / path.name
            if path.resolve() != target.resolve():
                shutil.copyfile(path, target)
        # A learning run waits for the learner: the controller plays trial k only with the memory
        # learned from trial k-1 (fallback wait), however long learning takes (bounded by ilc run's
        # own per-trial bound, which says what it waited for). The same wait covers a learner that
        # died and that ilc run starts again (--learner-restarts): the controller sends its request
        # again every few seconds while it is unanswered (ilc_controller/service_call.py), and the
        # restarted learner, back on its store, hears the announcement of trial k-1 again
        # (transient local) and answers once it has learned it. Not hold (it would replay trial
        # k-1's memory as trial k's) nor zero (a trial spent on nothing, and learned from): the
        # memory played is the one an uninterrupted run plays. WAIT_FOR_LEARNER_SEC is far longer
        # than a restart.
        run = {"/**/ilc_controller": {"ros__parameters": {
                   "trial": {"count": self.trials - self.first_trial + 1,
                             "first_index": self.first_trial,
                             "directory": str(self.trial_directory), "start_delay": 0.5},
                   "learner": {"fallback": "wait", "timeout": WAIT_FOR_LEARNER_SEC}}}}
        excitation = controller_excitation(self.learner)
        if excitation:  # the identification trials: the controller adds the scenario's excitation
            run["/**/ilc_controller"]["ros__parameters"].update(nest(excitation))
        # after the robot's file and --sim-params: the scenario's noise.* wins
        simulator = nest(simulator_settings(self.learner, self.first_trial))
        if self.layout == "separate":
            # Each lockstep step crosses the processes twice; the EventsExecutor spends a fraction
            # of the SingleThreadedExecutor's CPU per wake-up (the composed process spins it too).
            run["/**/ilc_controller"]["ros__parameters"]["executor"] = "events"
            simulator["executor"] = "events"
        run["/**/sim_bridge"] = {"ros__parameters": simulator}
        learner = dict(self.learner, **{"store.directory": str(self.store_directory),
                                        "trial.directory": str(self.trial_directory),
                                        "service.wait_timeout": WAIT_FOR_LEARNER_SEC})
        (self.params_directory / "learner.yaml").write_text(
            "# written by ilc run: the scenario, on the controller's trajectory, and the run's "
            "directories\n"
            + yaml.safe_dump({"/**/ilc_learner": {"ros__parameters": nest(learner)}}))
        (self.params_directory / "run.yaml").write_text(
            "# written by ilc run: the run's own settings, applied after the files above\n"
            + yaml.safe_dump(run))
        (self.directory / RUN_FILE).write_text(json.dumps({
            "scenario_files": [p.name for p in self.scenario_files], "overrides": self.overrides,
            "simulator_file": self.robot.simulator.name,
            "controller_file": self.robot.controller.name,
            "trials": self.trials, "layout": self.layout, "resumed": self.resumed,
            "excite": list(self.excite),
            "simulator_extra": [p.name for p in self.simulator_extra],
            "started": datetime.datetime.now().isoformat(timespec="seconds")}, indent=1))

    def _files(self, *paths: pathlib.Path) -> List[str]:
        arguments = []
        for path in paths:
            arguments += ["--params-file", str(self.params_directory / path.name)]
        return arguments

    def processes(self) -> List[ProcessSpec]:
        run = self.params_directory / "run.yaml"
        # restartable: all the learner knows is in its crash-safe store (ilc run
        # --learner-restarts)
        learner = ProcessSpec("learner", "ilc_learner", "learner",
                              self._files(self.params_directory / "learner.yaml"),
                              restartable=True)
        if self.layout == "composed":
            return [learner, ProcessSpec("sim_and_controller", "ilc_bringup", "sim_and_controller",
                                         self._files(self.robot.simulator, *self.simulator_extra,
                                                     self.robot.controller, run))]
        return [learner, ProcessSpec("simulator", "sim_bridge", "simulator",
                                     self._files(self.robot.simulator, *self.simulator_extra,
                                                 run)),
                ProcessSpec("controller", "ilc_controller", "controller",
                            self._files(self.robot.controller, run))]

    @classmethod
    def read(cls, directory: pathlib.Path) -> dict:
        try:
            return json.loads((pathlib.Path(directory) / RUN_FILE).read_text())
        except (OSError, ValueError) as error:
            raise ILCInputError(f"--resume {directory}: not a run directory ({RUN_FILE}: "
                                f"{error})") from None


def plan_run(directory, scenario_files, overrides, trials, layout, search, resumed: int = 0,
             excite=(),
             simulator_extra=()):
    """(RunPlan, the scenario the learner learns: on the controller's trajectory) for a new run.
    ``excite``: trials that carry the excitation, checked on the controller's loop (whose effort
    limit gives its default amplitude; the scenario file may have none)."""
    from ilc_core.scenario import load_scenario
    files = [pathlib.Path(path).absolute() for path in scenario_files]
    given = load_scenario(files, list(overrides))
    plan = RunPlan(pathlib.Path(directory).absolute(), files, list(overrides),
                   robot_files(given, [files[0].parent, *search]), trials or given.trials,
                   layout, resumed=resumed,
                   excite=tuple(sorted(set(int(k) for k in excite))),
                   simulator_extra=_simulator_files(simulator_extra))
    plan.learner = learner_parameters(plan.scenario_files,
                                      [*plan.overrides, *excitation_overrides(plan.excite)],
                                      plan.robot.controller)
    return plan, scenario_from_parameters(plan.learner, " + ".join(map(str, files)),
                                          default_name=files[0].stem)


def default_run_directory(scenario_name: str) -> pathlib.Path:
    """A new run's directory unless one is given: runs/<scenario>-<time>/ under the working
    directory (``ilc run``, learning_run.launch.py)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return (pathlib.Path("runs") / f"{scenario_name}-{stamp}").absolute()


def plan_new_run(scenario_files, overrides, trials, layout, directory=None, search=None,
                 excite=(), simulator_extra=()):
    """(RunPlan, scenario) of a new run, as ``ilc run`` and learning_run.launch.py both plan it:
    ``directory`` (default: ``default_run_directory``) must hold no run yet; the robot's files
    are looked for beside the scenario, then in ``search`` (default: ``params_search_path()``,
    the working directory's params/, the checkout's, the installed share's)."""
    from ilc_core.scenario import load_scenario

    from .config_files import params_search_path
    paths = [pathlib.Path(path) for path in scenario_files]
    for path in paths:
        if not path.is_file():
            raise ILCInputError(f"scenario file {path}: no such file")
    if directory in (None, ""):
        directory = default_run_directory(load_scenario(paths, list(overrides)).name)
    directory = pathlib.Path(directory).absolute()
    if (directory / "store").exists():
        raise ILCInputError(f"run directory {directory} already holds a run: give another "
                            f"directory, or resume it (ilc run --resume)")
    return plan_run(directory, paths, overrides, trials, layout,
                    params_search_path() if search is None else search,
                    excite=excite, simulator_extra=simulator_extra)


def _simulator_files(paths) -> tuple:
    files = tuple(pathlib.Path(path).absolute() for path in paths)
    for path in files:
        if not path.is_file():
            raise ILCInputError(f"--sim-params {path}: no such file")
        load_parameter_file(path, "sim_bridge")   # refused now, with its reason, not in the child
    names = [path.name for path in files]
    if len(set(names)) != len(names):
        raise ILCInputError(f"--sim-params: two files named alike ({names}); the run copies them "
                            f"by name")
    return files


def learned_scenario(run_directory):
    """The scenario the learner of a run learned (its params/learner.yaml), e.g. to open its
    store."""
    path = pathlib.Path(run_directory) / "params" / "learner.yaml"
    flat = load_parameter_file(path, "ilc_learner")
    return scenario_from_parameters(flat, str(path), default_name=pathlib.Path(run_directory).name)
