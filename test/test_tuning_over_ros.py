"""The tuning walk-through over ROS, on the PyBullet arm whose J and D differ from Table 1
(params/sim_deluca_1989_perturbed.yaml, given to the simulator alone with --sim-params): two
trials with `ilc run --excite 2`, `ilc identify` on their bags, `ilc design`, and `ilc run` of the
design. The identified loop holds the true one within its radius, and the design learns the
paper's 12-trial ratio within 3 trials and 100x within 5 (plus the excitation trial)."""

import json

import numpy as np
import pytest

from ilc_core import systems
from ilc_core.identification.excitation import Excitation, excitation_of_recording
from ilc_core.scenario import load_scenario
from ilc_core.trial_bag import read_trial_bag
from ilc_test_support import PARAMS, ROOT
from test_ilc_run import ilc

SCENARIO = PARAMS / "deluca_paesano_ulivi_1989.yaml"
TRUE_ARM = PARAMS / "sim_deluca_1989_perturbed.yaml"
PAPER_RATIO = 0.0528      # the paper's alpha = 0.25, 12 trials, the Table 1 arm (docs/tuning.md)


def ratios(summary):
    first = summary["trials"][0]["rms"]
    return [max(trial["rms"][joint] / first[joint] for joint in first)
            for trial in summary["trials"]]


@pytest.mark.slow
def test_two_trials_identify_and_design_a_law_that_learns_the_perturbed_arm_fast(ros_env,
                                                                                 tmp_path):
    tune = ilc("run", SCENARIO, "--trials", 2, "--excite", 2, "--sim-params", TRUE_ARM,
               "--out", tmp_path / "tune", "--json", env=ros_env, cwd=ROOT)
    assert tune.returncode == 0, tune.stderr
    bags = tmp_path / "tune" / "trials"
    plain, excited = (read_trial_bag(bags / name) for name in ("trial_0001", "trial_0002"))
    assert excitation_of_recording(plain.custom_data) is None
    excitation = excitation_of_recording(excited.custom_data)
    assert isinstance(excitation, Excitation) and excitation.band_hz == (0.5, 20.0)
    signal = excitation.signal(excited.trial.n_samples, excited.trial.sample_period)
    assert np.allclose(excited.trial.feedforward - excited.memory.values, signal, atol=1e-9)

    identified, designed = tmp_path / "id.yaml", tmp_path / "design.yaml"
    result = ilc("identify", bags, "--params", SCENARIO, "--out", identified, env=ros_env)
    assert result.returncode == 0, result.stderr
    result = ilc("design", "--params", SCENARIO, "--identified", identified, "--out", designed,
                 env=ros_env)
    assert result.returncode == 0, result.stderr
    assert "certificate: converges" in designed.read_text()

    # the true loop: the engine's arm with the simulator's perturbation (sim_bridge follows it to
    # 0.6 %)
    truth = load_scenario([SCENARIO], ["plant.perturbation.inertia_scale=[1.3, 0.75]",
                                       "plant.perturbation.damping_scale=[0.8, 1.25]"])
    loop = load_scenario([SCENARIO, identified]).plant.identified
    for index, joint in enumerate(truth.plant.joint_names):
        found = loop.joints[joint]
        num, den = truth.plant.loop.arm.closed_loop_transfer(index)
        true_response = systems.TransferFunction(
            num, den, lead=-truth.plant.sample_period / 2).frequency_response(found.frequencies_hz)
        model = found.model().frequency_response(found.frequencies_hz)
        assert np.all(np.abs(model - true_response) / np.abs(model)
                      <= found.relative_radius + 0.01)

    learn = ilc("run", designed, "--trials", 5, "--sim-params", TRUE_ARM,
                "--out", tmp_path / "learn", "--json", env=ros_env, cwd=ROOT)
    assert learn.returncode == 0, learn.stderr
    summary = json.loads(learn.stdout)
    ratio = ratios(summary)
    assert ratio[2] <= PAPER_RATIO   # trial 3 (+ the excitation trial: 4) against the paper's 12
    assert ratio[4] <= 0.01              # 100x by trial 5 (+1: 6 trials; the goal is 8)
    assert all(trial["action"] == "updated" for trial in summary["trials"])


def test_a_missing_simulator_file_is_refused_in_one_line(ros_env, tmp_path):
    result = ilc("run", SCENARIO, "--sim-params", tmp_path / "none.yaml",
                 "--out", tmp_path / "run", env=ros_env)
    assert (result.returncode == 2 and len(result.stderr.splitlines()) == 1
            and "none.yaml" in result.stderr)
