"""The PyBullet arm with noise.* over ROS: the engine's realisation of trial k, trial by trial.

The simulator and the controller in one process (the 1989 arm, params/sim_deluca_1989.yaml, the
short 5 deg back-and-forth of test_direct_port.py), zero memory (no learner: learner.fallback
zero): with the noise of params/deluca_paesano_ulivi_1989_noisy.yaml two trials differ, a new
simulator with the same seed plays them again to the last bit, over the topics as it did over the
direct hardware port, and their non-repeating part (e_2 - e_1) / sqrt 2 is the engine's within
NONREPEATING_AGREEMENT; without noise two trials are bit-identical. Then `ilc run` on the noisy
scenario runs its trials to the end with the noise the scenario gives, each bag from trial k's
realisation, and no node warns about the noise keys."""

from __future__ import annotations

import dataclasses
import json
import pathlib
import subprocess

import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor

import controller_rig as rig
from ilc_controller.controller_node import ControllerNode
from ilc_core.scenario import load_scenario
from ilc_core.simulation import simulate_trial
from ilc_core.trial_bag import read_trial_bag
from ilc_formats.parameter_files import load_parameter_file
from ilc_formats.trial_noise import NoiseSpec
from ilc_test_support import PARAMS, SpinningExecutor
from sim_bridge.simulator_node import SimulatorNode

NOISY = PARAMS / "deluca_paesano_ulivi_1989_noisy.yaml"
SHORT = {"reference.travel": [5.0, 5.0]}   # 1.5 s, 3,786 samples
# The simulator draws the engine's very realisation (the same NoiseSpec.for_trial draws in the same
# order, one row per 400 us sample); what differs is the arm: PyBullet's coupled links under the
# 10 % of gravity the springs leave against the engine's decoupled J q'' + D q' = u, which the
# difference of two trials at one memory nearly cancels. Measured: within 0.06 % on both joints.
NONREPEATING_AGREEMENT = 0.05


def scenario_noise() -> dict:
    """The noisy scenario's noise.*, as ilc run hands them to the simulator."""
    flat = load_parameter_file(NOISY, "sim_bridge")
    return NoiseSpec.from_flat(flat).to_flat()


def composed_trials(context, directory, port, noise, trials=2):
    """The bags of ``trials`` trials at zero memory, simulator and controller in one process."""
    sim = SimulatorNode(context=context, parameter_overrides=rig.parameters(
        PARAMS / "sim_deluca_1989.yaml", "sim_bridge", **noise))
    controller = ControllerNode(context=context, hardware=sim.direct_port,
                                parameter_overrides=rig.parameters(
                                    PARAMS / "controller_deluca_1989.yaml", "ilc_controller",
                                    **{"trial.directory": str(directory),
                                       "trial.start_delay": 0.0, "learner.timeout": 0.3,
                                       "learner.fallback": "zero", "hardware.port": port,
                                       **SHORT}))
    spinner = SpinningExecutor(context, sim, controller,
                               executor=SingleThreadedExecutor(context=context))
    try:
        finished = [rig.run_one_trial(controller, timeout=240) for _ in range(trials)]
        assert all(f.outcome == f.OUTCOME_COMPLETE for f in finished), [
            f.abort_reason for f in finished]
        return [read_trial_bag(pathlib.Path(f.bag_path)).trial for f in finished]
    finally:
        spinner.close()
        sim.close()
        for node in (controller, sim):
            node.destroy_node()


def nonrepeating_rms(first, second) -> np.ndarray:
    """RMS per joint of one trial's non-repeating error, (e_2 - e_1) / sqrt 2, at one memory."""
    difference = (second.reference - second.position) - (first.reference - first.position)
    return np.sqrt(np.mean((difference / np.sqrt(2.0)) ** 2, axis=0))


def engine_trials():
    scenario = load_scenario([NOISY], [f"{key}={value}" for key, value in SHORT.items()])
    return [simulate_trial(scenario.plant.loop, scenario.plant.reference, None, trial_index=k)
            for k in (1, 2)]


def node_parameters(spec, node_name) -> dict:
    """What the node ``node_name`` of the process ``spec`` is given, its files merged as rcl
    merges them."""
    flat = {}
    for path in spec.parameter_files():
        flat.update(load_parameter_file(path, node_name))
    return flat


@pytest.mark.parametrize("layout", ["composed", "separate"])
def test_every_plan_hands_the_scenarios_noise_to_the_simulator_and_the_learner(layout, tmp_path):
    """ilc run's plan and the launch file's (learning_run.launch.py plans through
    launch_plans.learning_run): the simulator gets the scenario's noise.* and the first trial's
    index, the learner the noise among its scenario parameters (it learns on that scenario), the
    controller none."""
    from ilc_bringup.launch_plans import LearningRunRequest, learning_run
    from ilc_bringup.run_plan import plan_new_run
    from sim_bridge.parameters import options_from_parameters
    expected = NoiseSpec.from_flat(load_parameter_file(NOISY, "sim_bridge"))
    assert expected.enabled
    plan, _ = plan_new_run([NOISY], ["noise.seed=5"], 2, layout, directory=tmp_path / "run")
    plan.first_trial = 2  # as a resumed run
    plan.write()
    _, launched = learning_run(LearningRunRequest(str(NOISY), PARAMS, layout=layout, trials=2,
                                                  run_directory=str(tmp_path / "launch")))
    for processes, seed, first in ((plan.processes(), 5, 2), (launched, expected.seed, 1)):
        by_name = {spec.name: spec for spec in processes}
        simulator = by_name["sim_and_controller" if layout == "composed" else "simulator"]
        options, _ = options_from_parameters(node_parameters(simulator, "sim_bridge"),
                                             ignore_unknown=True)
        assert options.noise == dataclasses.replace(expected, seed=seed)
        assert options.first_trial == first
        learner = node_parameters(by_name["learner"], "ilc_learner")
        assert NoiseSpec.from_flat(learner).seed == seed
        controller = by_name["sim_and_controller" if layout == "composed" else "controller"]
        assert not [key for key in node_parameters(controller, "ilc_controller")
                    if key.startswith("noise.")]


def test_noisy_trials_differ_repeat_from_the_seed_and_match_the_engines_spread(
        ros_context, tmp_path):
    noise = scenario_noise()
    direct = composed_trials(ros_context, tmp_path / "direct", "direct", noise)
    # a new simulator of the same seed, driven over the topics: the same trials to the last bit
    topics = composed_trials(ros_context, tmp_path / "topics", "topics", noise)
    assert not np.array_equal(direct[0].position, direct[1].position)
    for trial, over_topics in zip(direct, topics):
        assert trial.position.tobytes() == over_topics.position.tobytes()
        assert trial.velocity.tobytes() == over_topics.velocity.tobytes()
    # each trial starts from its own start error, read through the resolver as the engine reads it
    spec = NoiseSpec.from_flat(noise)
    for k, trial in enumerate(direct, start=1):
        realisation = spec.for_trial(k, trial.joint_names)
        start, _ = realisation.measure(trial.reference[0] + realisation.start_offset,
                                       np.zeros(trial.n_joints))
        np.testing.assert_array_equal(trial.position[0], start)
    simulated, engine = nonrepeating_rms(*direct), nonrepeating_rms(*engine_trials())
    print(f"non-repeating RMS: simulator {simulated}, engine {engine}, ratio "
          f"{simulated / engine}")
    np.testing.assert_allclose(simulated, engine, rtol=NONREPEATING_AGREEMENT)


def test_without_noise_the_simulators_trials_are_bit_identical(ros_context, tmp_path):
    first, second = composed_trials(ros_context, tmp_path, "direct", {})
    for name in ("position", "velocity", "command"):
        assert getattr(first, name).tobytes() == getattr(second, name).tobytes(), name


@pytest.mark.slow
def test_ilc_run_on_the_noisy_scenario_runs_to_the_end_with_trial_to_trial_differences(
        ros_env, tmp_path):
    """Six trials: the learner's measured floor arrives once three settling trials and two more
    are behind it (trial 5), in the report, `ilc run`'s line and JSON, and its trials plot."""
    run = tmp_path / "run"
    result = subprocess.run(["ilc", "run", str(NOISY), "--trials", "6", "--out", str(run),
                             "--json"], env=ros_env, capture_output=True, text=True,
                            timeout=1200, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert [t["trial"] for t in summary["trials"]] == [1, 2, 3, 4, 5, 6]
    assert [("floor" in t) for t in summary["trials"]] == [False] * 4 + [True] * 2
    floor = summary["floor"]
    assert floor == summary["trials"][-1]["floor"] and floor["trials_used"] == 3
    for joint in summary["joints"]:
        low, high = floor["nonrepeating_rms_interval"][joint]
        assert 0 < low <= floor["nonrepeating_rms"][joint] <= high
        assert floor["floor_rms"][joint] > floor["nonrepeating_rms"][joint]
        assert isinstance(summary["trials"][-1]["at_floor"][joint], bool)
    assert "floor: joint2" in result.stderr  # under trials 5 and 6 (--json: the table on stderr)
    assert (run / "plots" / "trials.png").is_file()
    spec = NoiseSpec.from_flat(load_parameter_file(NOISY, "sim_bridge"))
    bags = [read_trial_bag(run / "trials" / f"trial_{k:04d}").trial for k in (1, 2, 3)]
    for k, trial in enumerate(bags, start=1):
        # the simulator drew trial k's realisation: its start error through its resolver
        realisation = spec.for_trial(k, trial.joint_names)
        start, _ = realisation.measure(trial.reference[0] + realisation.start_offset,
                                       np.zeros(trial.n_joints))
        np.testing.assert_array_equal(trial.position[0], start)
        # quantised: every position a whole number of resolver counts
        counts = trial.position / spec.position_resolution
        np.testing.assert_allclose(counts, np.round(counts), rtol=0, atol=1e-6)
    starts = np.array([trial.position[0] for trial in bags])
    assert len({row.tobytes() for row in starts}) == 3
    logs = {path.name: path.read_text() for path in (run / "logs").glob("*.log")}
    assert "noise.* on" in logs["sim_and_controller.log"]
    for name, text in logs.items():
        assert "ignoring parameter" not in text and "noise." not in "".join(
            line for line in text.splitlines() if "WARN" in line), name
