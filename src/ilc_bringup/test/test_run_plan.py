"""What `ilc run` gives the learner (run_plan.learner_parameters): the safety envelope's largest
|memory| is the controller's effort limit unless the scenario sets its own."""

import pathlib
import shutil

import pytest

from ilc_bringup.run_plan import learned_scenario, plan_run
from ilc_core.learning import GuardSettings, LearningSession
from ilc_formats.parameter_files import load_parameter_file

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"


def test_ilc_run_gives_the_learner_the_controllers_effort_limit_as_its_largest_memory(tmp_path):
    plan, _ = plan_run(tmp_path / "run", [PARAMS / "deluca_paesano_ulivi_1989.yaml"], [], 2,
                       "composed", [PARAMS])
    controller = load_parameter_file(PARAMS / "controller_deluca_1989.yaml", "ilc_controller")
    assert controller["controller.effort_limit"] == [457.0, 275.0]
    assert plan.learner["guard.max_abs"] == [457.0, 275.0]
    plan.write()
    assert load_parameter_file(plan.params_directory / "learner.yaml",
                               "ilc_learner")["guard.max_abs"] == [457.0, 275.0]
    # what `ilc learn` on the run's learner.yaml reads too
    scenario = learned_scenario(plan.directory)
    session = LearningSession(scenario, tmp_path / "store",
                              GuardSettings.from_parameters(scenario.parameters))
    assert session.envelope.max_abs == (457.0, 275.0)


def test_a_scenarios_own_largest_memory_wins_and_a_reference_memory_gets_none(tmp_path):
    given, _ = plan_run(tmp_path / "given", [PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                        ["guard.max_abs=300.0"], 2,
                        "composed", [PARAMS])
    assert given.learner["guard.max_abs"] == 300.0
    elastic, scenario = plan_run(tmp_path / "elastic", [PARAMS / "deluca_ulivi_1992.yaml"], [], 2,
                                 "composed",
                                 [PARAMS])
    assert scenario.plant.loop.injection == "position_reference" \
        and "guard.max_abs" not in elastic.learner


def test_a_scenario_of_the_users_own_finds_the_shipped_robot_files_from_any_directory(
        tmp_path, monkeypatch):
    """``ilc run my.yaml`` outside the workspace: the robot's files come from the checkout's (or
    the installed) params/, as the launch files find them."""
    from ilc_bringup.config_files import source_params_directory
    from ilc_bringup.run_plan import plan_new_run
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "elsewhere" / "my_scenario.yaml"
    mine.parent.mkdir()
    shutil.copyfile(PARAMS / "oh_bien_suh_1988_two_link.yaml", mine)
    plan, _ = plan_new_run([mine], [], 2, "separate")
    assert plan.directory.parent == tmp_path / "runs"
    assert plan.robot.controller.parent == source_params_directory()
    assert plan.robot.controller.name == "controller_oh_1988.yaml"


def test_a_process_in_a_namespace_gives_its_files_to_a_launch_file_and_its_remap_to_a_shell():
    from ilc_bringup.processes import ProcessSpec
    spec = ProcessSpec("learner", "ilc_learner", "learner",
                       ["--params-file", "a.yaml", "--params-file", "b.yaml"],
                       restartable=True).in_namespace("/cell/arm2/")
    assert (spec.name, spec.namespace) == ("cell_arm2_learner", "cell/arm2")
    assert spec.parameter_files() == ["a.yaml", "b.yaml"]
    assert spec.command()[1:] == ["--ros-args", "--params-file", "a.yaml", "--params-file",
                                  "b.yaml", "-r", "__ns:=/cell/arm2"]
    other = ProcessSpec("learner", "ilc_learner", "learner", ["-p", "x:=1"])
    with pytest.raises(ValueError, match="'-p'.*is not a --params-file FILE"):
        other.parameter_files()
