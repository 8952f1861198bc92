"""What `ilc run` gives the learner (run_plan.learner_parameters): the safety envelope's largest
|memory| is the controller's effort limit unless the scenario sets its own."""

import pathlib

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
