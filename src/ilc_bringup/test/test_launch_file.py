"""The launch files a full ROS install runs (`ros2 launch ilc_bringup <file>`). launch is not on
PyPI, so they are run here against stand-ins of launch and launch_ros that record what they ask
for (conftest.py): every argument they read is declared, every executable and parameter file
they name exists, they work from any directory on the installed parameter files, and
learning_run.launch.py gives every node what `ilc run` gives it, file by file."""

import argparse
import filecmp
import pathlib

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from ilc_bringup import run_command
from ilc_bringup.config_files import (installed_params_directory, params_search_path,
                                      source_params_directory)
from ilc_bringup.run_plan import LEARNER_RESTARTS, WAIT_FOR_LEARNER_SEC
from ilc_formats.errors import ILCInputError
from ilc_formats.parameter_files import load_parameter_file

PACKAGE = pathlib.Path(__file__).resolve().parents[1]
ROOT = PACKAGE.parents[1]
SHARE = pathlib.Path(get_package_share_directory("ilc_bringup"))
LAUNCH_FILES = sorted(path.name for path in (PACKAGE / "launch").glob("*.launch.py"))
SCENARIO = "oh_bien_suh_1988_two_link"   # 1 s trials
# what each launch file needs given (the rest has defaults)
REQUIRED = {"learning_run.launch.py": {},
            "learner.launch.py": {"scenario_file": PACKAGE / "params" / f"{SCENARIO}.yaml"},
            "controller.launch.py": {"controller_file": PACKAGE / "params"
                                     / "controller_oh_1988.yaml"}}
EXPECTED = {("learning_run.launch.py", "composed"): {("ilc_learner", "learner"),
                                                     ("ilc_bringup", "sim_and_controller")},
            ("learning_run.launch.py", "separate"): {("ilc_learner", "learner"),
                                                     ("sim_bridge", "simulator"),
                                                     ("ilc_controller", "controller")},
            ("learner.launch.py", None): {("ilc_learner", "learner")},
            ("controller.launch.py", None): {("ilc_controller", "controller")}}


def executable(package, name):
    return pathlib.Path(get_package_prefix(package)) / "lib" / package / name


def test_the_launch_files_and_every_shipped_parameter_file_are_installed():
    assert set(LAUNCH_FILES) == set(REQUIRED)
    for name in LAUNCH_FILES:
        assert filecmp.cmp(SHARE / "launch" / name, PACKAGE / "launch" / name, shallow=False)
    shipped = sorted(path.relative_to(PACKAGE / "params")
                     for path in (PACKAGE / "params").rglob("*.yaml"))
    assert len(shipped) > 20 and pathlib.Path("variants") in {p.parent for p in shipped}
    for relative in shipped:
        assert filecmp.cmp(SHARE / "params" / relative, PACKAGE / "params" / relative,
                           shallow=False), relative
    # the workspace's params/ is the package's
    assert (ROOT / "params").resolve() == (PACKAGE / "params").resolve()


def test_the_params_directory_is_the_checkouts_else_the_installed_share(tmp_path):
    assert source_params_directory() == PACKAGE / "params"
    assert installed_params_directory() == SHARE / "params"
    # from anywhere: the checkout's, then the share's; from the workspace, ./params is the same
    assert params_search_path(tmp_path) == [PACKAGE / "params", SHARE / "params"]
    assert params_search_path(ROOT) == [ROOT / "params", SHARE / "params"]
    (tmp_path / "params").mkdir()   # a user's own files come first
    assert params_search_path(tmp_path)[0] == tmp_path / "params"


@pytest.mark.parametrize("name, layout", sorted(EXPECTED, key=str))
def test_every_argument_executable_and_parameter_file_it_names_exists(launch_file, tmp_path,
                                                                      monkeypatch, name, layout):
    monkeypatch.chdir(tmp_path)   # not the workspace: the installed files are found
    launched = launch_file(name)
    assert launched.read <= set(launched.declared), \
        f"arguments read but not declared: {launched.read - set(launched.declared)}"
    arguments = dict(REQUIRED[name], **({"layout": layout} if layout else {}))
    nodes = launched.nodes(**arguments)
    assert {(node.kwargs["package"], node.kwargs["executable"]) for node in nodes} \
        == EXPECTED[name, layout]
    for node in nodes:
        assert executable(node.kwargs["package"], node.kwargs["executable"]).is_file()
        for parameters in node.kwargs["parameters"]:
            if not isinstance(parameters, dict):
                assert pathlib.Path(parameters).is_file(), parameters


def test_a_learning_run_from_any_directory_uses_the_installed_files_and_a_new_run_directory(
        launch_file, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    launched = launch_file("learning_run.launch.py")
    assert pathlib.Path(launched.declared["params_dir"]) == SHARE / "params"
    nodes = launched.nodes(scenario=SCENARIO)
    (run,) = (tmp_path / "runs").iterdir()
    assert run.name.startswith(f"{SCENARIO}-")
    files = [pathlib.Path(f) for node in nodes for f in node.kwargs["parameters"]]
    assert all(path.parent == run / "params" for path in files), files
    learner = load_parameter_file(run / "params" / "learner.yaml", "ilc_learner")
    assert learner["store.directory"] == str(run / "store")
    assert learner["trial.directory"] == str(run / "trials")
    # the scenario's trials, and the controller's trajectory (ilc run's merge), not the file's
    controller = load_parameter_file(run / "params" / "run.yaml", "ilc_controller")
    assert controller["trial.count"] == 20 and learner["sample_period"] == 0.0025


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_the_learner_is_respawned_and_the_controller_waits_for_it(launch_file, tmp_path, layout):
    """A learner that dies is started again (a bounded number of times, after a delay), as ilc run
    does; meanwhile the controller waits for its answer (learner.fallback wait) for longer than
    that."""
    nodes = {node.kwargs["executable"]: node
             for node in launch_file("learning_run.launch.py").nodes(
                 layout=layout, run_directory=tmp_path / "run")}
    learner = nodes.pop("learner").kwargs
    assert learner["respawn"] is True and learner["respawn_delay"] == 2.0
    assert learner["respawn_max_retries"] == LEARNER_RESTARTS
    # their death ends the run, as in ilc run
    assert not any(node.kwargs.get("respawn") for node in nodes.values())
    for node in nodes.values():
        assert "cannot go on without it" in node.kwargs["on_exit"].kwargs["reason"]
    assert "on_exit" not in learner
    controller = nodes["sim_and_controller" if layout == "composed" else "controller"]
    values = {}
    for path in controller.kwargs["parameters"]:
        values.update(load_parameter_file(path, "ilc_controller"))
    assert values["learner.fallback"] == "wait" \
        and values["learner.timeout"] == WAIT_FOR_LEARNER_SEC > 60.0


def ilc_run_processes(*command_line):
    """The processes `ilc run COMMAND_LINE` starts (planned and written as it plans them)."""
    parser = argparse.ArgumentParser()
    run_command.add_arguments(parser)
    plan, _ = run_command.plan_from_arguments(parser.parse_args([str(a) for a in command_line]))
    plan.write()
    return plan, plan.processes()


def contents(paths, run_directory):
    """The parameter files' text in order, the run directory's name written as RUN."""
    return [pathlib.Path(path).read_text().replace(str(run_directory), "RUN") for path in paths]


@pytest.mark.parametrize("layout", ["composed", "separate"])
@pytest.mark.parametrize("namespace", ["", "arm1"])
def test_ros2_launch_gives_every_node_what_ilc_run_gives_it(launch_file, tmp_path, layout,
                                                            namespace):
    override = "law.initial_covariance=1000.0"
    nodes = launch_file("learning_run.launch.py").nodes(
        scenario=SCENARIO, layout=layout, trials=3, run_directory=tmp_path / "launched",
        overrides=override, namespace=namespace)
    plan, processes = ilc_run_processes(
        ROOT / "params" / f"{SCENARIO}.yaml", "--trials", 3, "--processes", layout,
        "--out", tmp_path / "ilc_run", "--set", override)
    if namespace:
        processes = [spec.in_namespace(namespace) for spec in processes]
    assert [(node.kwargs["package"], node.kwargs["executable"]) for node in nodes] \
        == [(spec.package, spec.executable) for spec in processes]
    for node, spec in zip(nodes, processes):
        assert node.kwargs["namespace"] == spec.namespace == namespace
        assert len(node.kwargs["parameters"]) == len(spec.parameter_files()) >= 1
        assert contents(node.kwargs["parameters"], tmp_path / "launched") \
            == contents(spec.parameter_files(), tmp_path / "ilc_run"), spec.name
    learner = load_parameter_file(tmp_path / "launched" / "params" / "learner.yaml",
                                  "ilc_learner")
    assert learner["law.initial_covariance"] == 1000.0


def test_what_the_launch_files_cannot_run_is_refused_with_its_reason(launch_file, tmp_path):
    with pytest.raises(ILCInputError, match="scenario_file:=.*no such file"):
        launch_file("learner.launch.py").nodes(scenario_file=tmp_path / "missing.yaml")
    with pytest.raises(ILCInputError, match="controller_file: give a parameter file"):
        launch_file("controller.launch.py").nodes(controller_file="")
    # a scenario is not a robot's controller file
    with pytest.raises(ILCInputError):
        launch_file("controller.launch.py").nodes(
            controller_file=PACKAGE / "params" / f"{SCENARIO}.yaml")
    run = tmp_path / "run"
    (run / "store").mkdir(parents=True)
    with pytest.raises(ILCInputError, match="already holds a run"):
        launch_file("learning_run.launch.py").nodes(run_directory=run)
    with pytest.raises(ILCInputError, match="not NAME=VALUE"):
        launch_file("learning_run.launch.py").nodes(run_directory=tmp_path / "other",
                                                    overrides="law.gain")
    # robot:= picks the robot's files; the deLuca scenario cannot learn on the KUKA's 7 joints
    with pytest.raises(ILCInputError, match="controller_kuka_iiwa.yaml's trajectory"):
        launch_file("learning_run.launch.py").nodes(run_directory=tmp_path / "other",
                                                    robot="kuka_iiwa")
    for wrong, reason in ({"layout": "three"}, "must be one of composed, separate"), (
            {"trials": "0"}, "1 or more"), ({"trials": "many"}, "whole number"):
        with pytest.raises(ILCInputError, match=reason):
            launch_file("learning_run.launch.py").nodes(run_directory=tmp_path / "other", **wrong)


def test_ilc_run_resume_goes_on_with_a_run_the_launch_file_started(launch_file, tmp_path):
    """The launch file writes the run directory ilc run writes (run.json, params/): a launch that
    stopped is resumed by `ilc run --resume`, with the same processes and files."""
    run = tmp_path / "run"
    nodes = launch_file("learning_run.launch.py").nodes(scenario=SCENARIO, trials=3,
                                                        layout="separate", run_directory=run)
    launched = contents([f for node in nodes for f in node.kwargs["parameters"]], run)
    plan, processes = ilc_run_processes("--resume", run)
    assert (plan.directory, plan.trials, plan.layout, plan.resumed) == (run, 3, "separate", 1)
    assert contents([f for spec in processes for f in spec.parameter_files()], run) == launched
