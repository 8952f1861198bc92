"""An identification trial over ROS: the controller and the simulator in one process on a domain
of their own, the oh_1988 arm (1 s trial, effort limit [60, 30] N m). The excitation is switched on
at run time for trial 2 only; its bag records ``ilc.excitation``, from which the excitation is
regenerated exactly as applied_feedforward - memory_played, and the arm moved as the same loop
played straight on the simulator. And ``ilc run --excite`` hands the scenario's excitation to the
controller for those trials."""

import json

import numpy as np
import pytest
from rclpy.parameter import Parameter

from ilc_bringup.run_plan import plan_run
from ilc_controller.direct import play_trial
from ilc_controller.excitation_settings import excitation_of_trial
from ilc_controller.feedforward import MemoryChoice
from ilc_controller.settings import build_controller
from ilc_controller.trial_loop import TrialLoop
from ilc_core.identification.excitation import CUSTOM_DATA_KEY, Excitation
from ilc_core.memory_message import memory_from_message
from ilc_core.trial_bag import read_trial_bag
from ilc_formats.parameter_files import load_parameter_file
from sim_bridge.parameters import simulator_from_parameters

import controller_rig as rig

JOINTS, PERIOD, N = ("joint1", "joint2"), 2.5e-3, 401
# Two whole periods in the 1 s trial, lines every 2 Hz up to 60 Hz
SHAPE = {"excitation.period": 0.5, "excitation.band_hz": [2.0, 60.0], "excitation.seed": 5,
         "excitation.ramp": 0.1}


def test_an_excitation_trial_records_what_regenerates_it_and_plays_it_on_that_trial_only(
        ros_context, spin, tmp_path):
    learner = rig.MemoryServer(ros_context, lambda k, names: rig.constant_memory(
        names, PERIOD, N, [1.0, -0.5], k))
    sim, controller = rig.make_pair(ros_context, "oh_1988", tmp_path / "trials",
                                    controller_overrides=SHAPE)
    spinner = spin(sim, controller, learner.node)
    try:
        # the value in force: every trial
        assert list(controller.get_parameter("excitation.trials").value) == [0]
        plain = read_trial_bag(rig.run_one_trial(controller).bag_path)
        assert CUSTOM_DATA_KEY not in plain.custom_data
        np.testing.assert_array_equal(plain.trial.feedforward, plain.memory.values)

        results = controller.set_parameters([Parameter("excitation.kind", value="multisine"),
                                             Parameter("excitation.trials", value=[2, 4])])
        assert all(result.successful for result in results), [result.reason for result in results]
        finished = rig.run_one_trial(controller)
        assert finished.outcome == finished.OUTCOME_COMPLETE and finished.trial_index == 2
        record = read_trial_bag(finished.bag_path)
        excitation = Excitation.from_json(record.custom_data[CUSTOM_DATA_KEY])
        assert excitation == controller.settings.excitation.excitation
        assert excitation.amplitude == pytest.approx((1.2, 0.6))  # 2 % of the effort limit
        trial = record.trial
        regenerated = excitation.signal(trial.n_samples, trial.sample_period)
        np.testing.assert_allclose(trial.feedforward - record.memory.values, regenerated, rtol=0,
                                   atol=1e-9)
        # memory_played: alone
        np.testing.assert_array_equal(record.memory.values, np.tile([1.0, -0.5], (N, 1)))
        assert record.memory.provenance.law == "constant_test"

        third = read_trial_bag(rig.run_one_trial(controller).bag_path)
        assert CUSTOM_DATA_KEY not in third.custom_data and third.trial.trial_index == 3
    finally:
        spinner.close()
        sim.close()
        for node in (sim, controller, learner.node):
            node.destroy_node()

    # the same trial played straight on the simulator, without ROS: the arm moved the same
    memory = memory_from_message(rig.constant_memory(JOINTS, PERIOD, N, [1.0, -0.5], 2),
                                 list(JOINTS))
    built = controller._built
    loop = TrialLoop(built.law, built.reference, MemoryChoice(memory, "played", ""), 2,
                     excitation=excitation_of_trial(built.settings.excitation, 2))
    simulator, _ = simulator_from_parameters(load_parameter_file(rig.PARAMS / "sim_oh_1988.yaml",
                                                                 "sim_bridge"))
    try:
        direct = play_trial(simulator, loop)
    finally:
        simulator.close()
    np.testing.assert_array_equal(trial.position, direct.position)
    np.testing.assert_array_equal(trial.feedforward, direct.feedforward)


def test_ilc_run_excite_gives_the_controller_the_scenarios_excitation_on_those_trials(tmp_path):
    plan, scenario = plan_run(tmp_path / "run", [rig.PARAMS / "oh_bien_suh_1988_two_link.yaml"],
                              ["excitation.seed=4"], 3, "composed", [rig.PARAMS], excite=(3, 2))
    plan.write()
    values = {}
    # as the controller reads them
    for path in (plan.robot.controller, plan.params_directory / "run.yaml"):
        values.update(load_parameter_file(path, "ilc_controller"))
    controller = build_controller(values).settings.excitation
    assert controller.trials == (2, 3) and controller.excitation.seed == 4
    assert controller == scenario.excitation  # the learner's scenario says the same
    # from the controller file's limit
    assert controller.excitation.amplitude == pytest.approx((1.2, 0.6))
    assert json.loads((plan.directory / "run.json").read_text())["excite"] == [2, 3]
    plain, _ = plan_run(tmp_path / "plain", [rig.PARAMS / "oh_bien_suh_1988_two_link.yaml"], [], 3,
                        "composed", [rig.PARAMS])
    plain.write()
    assert "excitation" not in (plain.params_directory / "run.yaml").read_text()
