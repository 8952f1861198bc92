"""NormOptimal: the lifted minimiser, monotone error decrease, and its refusals."""

import pathlib

import numpy as np
import pytest

from ilc_core import lifted, systems
from ilc_core.laws import NormOptimal
from ilc_core.laws.norm_optimal_solver import causal_plant
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from ilc_core.trial import ILCInputError, Memory, TrialData
from law_cases import PERIOD, PLANT

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"


def test_update_is_the_lifted_minimiser_and_the_error_decreases_monotonically():
    n_samples = 50
    law = NormOptimal(PLANT, q_weight=1.0, r_weight=0.01)
    plant = lifted.plant_lifted_matrix(PLANT, n_samples, PERIOD)
    gain = np.linalg.solve(plant.T @ plant + 0.01 * np.eye(n_samples), plant.T)
    initial_error = np.sin(np.linspace(0, 2 * np.pi, n_samples))
    memory = Memory.zeros(("j",), PERIOD, n_samples)
    norms = []
    for trial_index in range(6):
        error = initial_error - plant @ memory.values[:, 0]
        norms.append(np.linalg.norm(error))
        reference = np.zeros(n_samples)
        trial = TrialData(("j",), PERIOD, reference, reference - error, memory.values,
                          trial_index=trial_index)
        memory = law.update(trial, memory).memory
        predicted = np.linalg.matrix_power(np.eye(n_samples) - plant @ gain,
                                           trial_index + 1) @ initial_error
        np.testing.assert_allclose(initial_error - plant @ memory.values[:, 0], predicted,
                                   atol=1e-9)
    assert all(later < earlier for earlier, later in zip(norms, norms[1:]))
    # memory map I - K G: eigenvalues r / (q s_i^2 + r), real in (0, 1]; exactly 1 for the last
    # input sample, which a strictly causal plant never shows in the trial
    eigenvalues = np.linalg.eigvals(np.eye(n_samples) - gain @ plant)
    assert np.all(np.abs(eigenvalues.imag) < 1e-9)
    assert eigenvalues.real.min() > 0 and eigenvalues.real.max() == pytest.approx(1.0)
    assert np.sort(eigenvalues.real)[-2] < 1.0


def test_frequency_response_is_the_long_trial_limit():
    law = NormOptimal(PLANT, 2.0, 0.5)
    freqs = np.linspace(0, 50, 11)
    response = PLANT.frequency_response(freqs)
    expected = 2.0 * np.conj(response) / (2.0 * np.abs(response) ** 2 + 0.5)
    np.testing.assert_allclose(
        law.contraction_terms("j").learning_filter.frequency_response(freqs, PERIOD), expected)


def test_refusals():
    law = NormOptimal(PLANT, 1.0, 0.0, max_samples=10)
    trial = TrialData(("j",), PERIOD, np.zeros(11), np.zeros(11), np.zeros(11))
    with pytest.raises(ILCInputError, match="max_samples"):
        law.update(trial, Memory.zeros(("j",), PERIOD, 11))
    singular = NormOptimal(np.zeros(5), 1.0, 0.0)
    trial = TrialData(("j",), PERIOD, np.zeros(5), np.zeros(5), np.zeros(5))
    with pytest.raises(ILCInputError, match="positive definite"):
        singular.update(trial, Memory.zeros(("j",), PERIOD, 5))
    with pytest.raises(ILCInputError, match="q_weight"):
        NormOptimal(PLANT, np.ones(3), 1.0).update(trial, Memory.zeros(("j",), PERIOD, 5))


def test_impulse_response_plant_has_the_fir_response():
    impulse = np.array([0.0, 0.3, 0.1, 0.06])
    law = NormOptimal(impulse, 1.0, 0.1)
    freqs = np.linspace(0, 50, 6)
    response = systems.FIRFilter(impulse, PERIOD).frequency_response(freqs)
    np.testing.assert_allclose(
        law.contraction_terms("j").learning_filter.frequency_response(freqs, PERIOD),
        np.conj(response) / (np.abs(response) ** 2 + 0.1))


# --- the banded solver: any trial length, no N x N matrix -----------------------------------
ARM_PERIOD = 4e-4
# joint 2 of the 1989 arm: from the effort memory to the position, 1 / (J s^2 + (D + Kd) s + Kp)
ARM_EFFORT_LOOP = systems.TransferFunction([1.0], [82.5, 130.0 + 20.4 * 45.7, 22.7 * 45.7])
ARM_JOINT3 = systems.TransferFunction([1.0], [26.0, 100.0 + 12.3 * 27.5, 47.2 * 27.5])


def _update(law, error, period, names):
    trial = TrialData(names, period, np.zeros_like(error), -error, np.zeros_like(error))
    return law.update(trial, Memory.zeros(names, period, error.shape[0])).memory.values


def _relative(actual, expected):
    return np.linalg.norm(actual - expected) / np.linalg.norm(expected)


@pytest.mark.parametrize("weights", ["scalar", "per_joint", "per_sample"])
def test_banded_solution_is_the_dense_one_to_1e_9(weights):
    n_samples, names = 2000, ("joint2", "joint3")
    rng = np.random.default_rng(3)
    error = np.cumsum(rng.standard_normal((n_samples, 2)), axis=0) * 1e-4
    plants = {"joint2": ARM_EFFORT_LOOP, "joint3": ARM_JOINT3}
    q_weight, r_weight = {"scalar": (1.0, 1e-8),
                          "per_joint": ({"joint2": 1.0, "joint3": 3.0},
                                        {"joint2": 1e-8, "joint3": 2e-7}),
                          "per_sample": (rng.uniform(0.2, 2.0, n_samples),
                                         1e-8 * rng.uniform(0.1, 10.0, n_samples))}[weights]
    banded = NormOptimal(plants, q_weight, r_weight, solver="banded")
    dense = NormOptimal(plants, q_weight, r_weight, solver="dense")
    expected = _update(dense, error, ARM_PERIOD, names)
    assert _relative(_update(banded, error, ARM_PERIOD, names), expected) < 1e-9
    # and on the small test plant (a one-sample delay), its default r
    small = np.sin(np.linspace(0, 6, 300))[:, None]
    assert _relative(_update(NormOptimal(PLANT, q_weight=2.0), small, PERIOD, ("j",)),
                     _update(NormOptimal(PLANT, q_weight=2.0, solver="dense"), small, PERIOD,
                             ("j",))) < 1e-9


def test_banded_transpose_is_the_dense_one():
    n_samples = 400
    gain = NormOptimal(ARM_EFFORT_LOOP).contraction_terms("j").learning_filter
    dense = NormOptimal(ARM_EFFORT_LOOP, solver="dense").contraction_terms("j").learning_filter
    matrix = dense.lifted_matrix(n_samples, ARM_PERIOD)
    series = np.random.default_rng(4).standard_normal((n_samples, 3))
    np.testing.assert_allclose(gain.apply_transpose(series, ARM_PERIOD), matrix.T @ series,
                               rtol=0, atol=1e-9 * np.abs(matrix.T @ series).max())
    assert _relative(gain.lifted_matrix(n_samples, ARM_PERIOD), matrix) < 1e-9


def test_default_r_is_relative_to_the_loop_gain():
    # r = 0.01 q ||G||_inf^2: the long-trial memory contracts by about 0.01 / 1.01 at the peak
    # gain (DC for this overdamped loop), whatever the loop's scale
    for scale in (1.0, 1e-3):
        gain = NormOptimal(scale * ARM_EFFORT_LOOP, q_weight=5.0).contraction_terms(
            "j").learning_filter
        peak = causal_plant(scale * ARM_EFFORT_LOOP, ARM_PERIOD).peak_gain()
        assert peak == pytest.approx(scale / (22.7 * 45.7), rel=1e-3)
        assert gain.resolved_r_weight(ARM_PERIOD) == pytest.approx(0.01 * 5.0 * peak ** 2,
                                                                   rel=1e-12)
        response = gain.frequency_response([0.0], ARM_PERIOD)[0]
        contraction = 1 - response.real * scale / (22.7 * 45.7)
        assert contraction == pytest.approx(0.01 / 1.01, rel=1e-3)


def test_banded_refusals_and_the_dense_fallback():
    trial = TrialData(("j",), PERIOD, np.zeros(20), np.zeros(20), np.zeros(20))
    memory = Memory.zeros(("j",), PERIOD, 20)
    lifted_plant = lifted.plant_lifted_matrix(PLANT, 20, PERIOD)
    with pytest.raises(ILCInputError, match="banded"):
        NormOptimal(lifted_plant, 1.0, 0.1, solver="banded").update(trial, memory)
    with pytest.raises(ILCInputError, match="solver"):
        NormOptimal(PLANT, solver="fast")
    with pytest.raises(ILCInputError, match="give r_weight"):
        NormOptimal(lifted_plant).update(trial, memory)
    # a lifted matrix goes dense, and gives the banded answer
    error = np.random.default_rng(5).standard_normal(20)
    np.testing.assert_allclose(_update(NormOptimal(lifted_plant, 1.0, 0.1), error[:, None],
                                       PERIOD, ("j",)),
                               _update(NormOptimal(PLANT, 1.0, 0.1), error[:, None], PERIOD,
                                       ("j",)), atol=1e-12)


def _rms_ratios(scenario):
    run = run_learning(scenario, trials=3)
    return {joint: np.array([summary.rms[joint] for summary in run.summaries])
            / run.summaries[0].rms[joint] for joint in scenario.plant.joint_names}


def _scenario_1989():
    return load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                         ["law.type=norm_optimal", "law.model=nominal"])


def test_1989_arm_at_22501_samples_reaches_a_hundredth_in_three_trials():
    scenario = _scenario_1989()
    assert scenario.plant.reference.n_samples == 22501
    # the position error responds to the effort memory through 1 / den(s), the law's model
    assert all(np.size(entry["nominal"].num) == 1
               for entry in scenario.plant.certificate_models.values())
    for joint, ratios in _rms_ratios(scenario).items():
        assert ratios[1] < 0.05 and ratios[2] < 0.01, f"{joint}: {ratios}"
