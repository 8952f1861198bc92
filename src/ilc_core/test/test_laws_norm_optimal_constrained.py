"""NormOptimalConstrained: the bounded step is the dense QP's, bounds hold on every trial, the
error converges to the constrained optimum, inactive bounds change nothing, the 1989 arm."""

import pathlib

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

from ilc_core import lifted, systems
from ilc_core.laws import LAWS, NormOptimal, NormOptimalConstrained
from ilc_core.laws.norm_optimal_box import bounded_step
from ilc_core.laws.norm_optimal_constrained import step_box
from ilc_core.laws.norm_optimal_solver import BandedNormOptimal, causal_plant, default_r_weight
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from ilc_core.trial import ILCInputError, Memory, TrialData
from ilc_formats.parameter_files import ParameterError
from law_cases import PERIOD, PLANT

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
ARM_PERIOD = 4e-4
# the 1989 arm's effort loops (joints 2, 3): 1 / (J s^2 + (D + Kd) s + Kp), Table 1
LOOPS = {"joint2": systems.TransferFunction([1.0], [82.5, 130.0 + 20.4 * 45.7, 22.7 * 45.7]),
         "joint3": systems.TransferFunction([1.0], [26.0, 100.0 + 12.3 * 27.5, 47.2 * 27.5])}
NAMES = ("joint2", "joint3")
ROUNDING = 1 + 1e-12


def _trial(error, memory_values, period, names, trial_index=1):
    reference = np.zeros_like(error)
    return TrialData(names, period, reference, reference - error, memory_values,
                     trial_index=trial_index)


def _memory(values, period, names, trial_index=1):
    return Memory(names, period, values, trial_index=trial_index)


def _dense_qp(plant, error, q, r, lower, upper):
    """argmin ||e - G x||_q^2 + ||x||_r^2 over lower <= x <= upper, dense: as the bounded least
    squares min ||L^T x - L^-1 g|| (H = G^T q G + r = L L^T, g = G^T q e) by scipy's
    trust-region reflective method (its BVLS agrees to 1e-12, four times slower)."""
    hessian = q * plant.T @ plant + r * np.eye(plant.shape[1])
    factor = np.linalg.cholesky(hessian)
    target = scipy.linalg.solve_triangular(factor, q * plant.T @ error, lower=True)
    result = scipy.optimize.lsq_linear(factor.T, target, bounds=(lower, upper), method="trf",
                                       tol=1e-14)
    assert result.success
    return result.x


def test_bounded_update_is_the_dense_qp_at_1000_samples():
    n_samples = 1000
    rng = np.random.default_rng(7)
    time = np.arange(n_samples) * ARM_PERIOD
    error = np.column_stack([1e-2 * np.sin(2 * np.pi * time / time[-1]),
                             5e-3 * np.sign(np.sin(6 * np.pi * time / time[-1]))])
    error += 1e-4 * np.cumsum(rng.standard_normal((n_samples, 2)), axis=0)
    unconstrained = NormOptimal(LOOPS)
    step = unconstrained.update(_trial(error, np.zeros_like(error), ARM_PERIOD, NAMES),
                                Memory.zeros(NAMES, ARM_PERIOD, n_samples)).memory.values
    peaks = np.abs(step).max(axis=0)
    # a memory already near its bound, both bounds active somewhere on both joints
    max_abs = dict(zip(NAMES, 0.6 * peaks))
    max_change = dict(zip(NAMES, 0.45 * peaks))
    memory = 0.5 * peaks * np.column_stack([np.cos(3 * np.pi * time / time[-1])] * 2)
    law = NormOptimalConstrained(LOOPS, max_abs=max_abs, max_change=max_change)
    result = law.update(_trial(error, memory, ARM_PERIOD, NAMES),
                        _memory(memory, ARM_PERIOD, NAMES))
    for column, joint in enumerate(NAMES):
        plant = lifted.plant_lifted_matrix(LOOPS[joint], n_samples, ARM_PERIOD)
        r = default_r_weight(causal_plant(LOOPS[joint], ARM_PERIOD), 1.0)
        lower = np.maximum(-max_abs[joint] - memory[:, column], -max_change[joint])
        upper = np.minimum(max_abs[joint] - memory[:, column], max_change[joint])
        expected = _dense_qp(plant, error[:, column], 1.0, r, lower, upper)
        actual = result.memory.values[:, column] - memory[:, column]
        assert np.linalg.norm(actual - expected) / np.linalg.norm(expected) < 1e-6
        on_memory_bound = np.isclose(np.abs(result.memory.values[:, column]), max_abs[joint])
        on_change_bound = np.isclose(np.abs(actual), max_change[joint])
        assert on_memory_bound.sum() > 10 and on_change_bound.sum() > 10
        # optimised, not clipped: the clipped unconstrained step is worse for the model
        clipped = np.clip(step[:, column], lower, upper)

        def cost(x):
            return (np.sum((error[:, column] - plant @ x) ** 2) + r * np.sum(x ** 2))
        assert cost(actual) < cost(clipped) * (1 - 1e-3)
    assert result.diagnostics["bounded_samples"]["joint2"] > 0


def test_bounds_hold_on_every_trial_and_the_error_converges_to_the_constrained_optimum():
    n_samples = 200
    plant = lifted.plant_lifted_matrix(PLANT, n_samples, PERIOD)
    target = np.sin(np.linspace(0, 2 * np.pi, n_samples)) + 0.3 * np.sign(
        np.sin(np.linspace(0, 8 * np.pi, n_samples)))
    free_optimum = np.linalg.lstsq(plant, target, rcond=None)[0]
    max_abs = 0.5 * np.abs(free_optimum).max()
    max_change = 0.3 * max_abs
    # the constrained optimum: min ||target - G u|| over |u| <= max_abs, dense
    optimum = scipy.optimize.lsq_linear(plant, target, bounds=(-max_abs, max_abs),
                                        method="bvls", tol=1e-14)
    optimal_error = np.linalg.norm(target - plant @ optimum.x)
    law = NormOptimalConstrained(PLANT, max_abs=max_abs, max_change=max_change)
    memory = Memory.zeros(("j",), PERIOD, n_samples)
    norms = []
    for trial_index in range(1, 41):
        error = target - plant @ memory.values[:, 0]
        norms.append(np.linalg.norm(error))
        following = law.update(_trial(error[:, None], memory.values, PERIOD, ("j",),
                                      trial_index), memory).memory
        assert np.abs(following.values).max() <= max_abs * ROUNDING
        assert np.abs(following.values - memory.values).max() <= max_change * ROUNDING
        memory = following
    norms.append(np.linalg.norm(target - plant @ memory.values[:, 0]))
    assert all(later <= earlier * ROUNDING for earlier, later in zip(norms, norms[1:]))
    assert norms[0] > 1.5 * optimal_error      # the bound matters
    assert norms[-1] <= optimal_error * (1 + 1e-3)
    assert norms[-1] >= optimal_error * (1 - 1e-9)


def test_bounds_never_active_give_the_unconstrained_update():
    n_samples = 3000
    error = 1e-3 * np.cumsum(np.random.default_rng(2).standard_normal((n_samples, 2)), axis=0)
    trial = _trial(error, np.zeros_like(error), ARM_PERIOD, NAMES)
    memory = Memory.zeros(NAMES, ARM_PERIOD, n_samples)
    expected = NormOptimal(LOOPS).update(trial, memory).memory.values
    peaks = np.abs(expected).max(axis=0)
    law = NormOptimalConstrained(LOOPS, max_abs=dict(zip(NAMES, 2 * peaks)),
                                 max_change=float(2 * peaks.max()))
    result = law.update(trial, memory)
    np.testing.assert_allclose(result.memory.values, expected, rtol=0,
                               atol=1e-12 * np.abs(expected).max())
    assert result.diagnostics["bounded_samples"] == {"joint2": 0, "joint3": 0}
    # the certificate's terms are the unconstrained law's
    freqs = np.linspace(0.0, 100.0, 5)
    np.testing.assert_allclose(
        law.contraction_terms("joint2").learning_filter.frequency_response(freqs, ARM_PERIOD),
        NormOptimal(LOOPS).contraction_terms("joint2").learning_filter.frequency_response(
            freqs, ARM_PERIOD))


def test_a_memory_outside_its_bound_steps_to_the_bound():
    lower, upper = step_box(np.array([5.0, 1.2, -3.0, 0.0]), max_abs=1.0, max_change=0.5)
    # beyond max_abs + max_change the memory bound wins; elsewhere both hold
    np.testing.assert_allclose(lower, [-4.0, -0.5, 2.0, -0.5])
    np.testing.assert_allclose(upper, [-4.0, -0.2, 2.0, 0.5])


def test_refusals_and_the_scenario_keys():
    with pytest.raises(ILCInputError, match="max_abs"):
        NormOptimalConstrained(PLANT, max_abs=0.0)
    with pytest.raises(ILCInputError, match="max_change"):
        NormOptimalConstrained(PLANT, max_change={"j": -1.0})
    trial = _trial(np.zeros((20, 1)), np.zeros((20, 1)), PERIOD, ("j",))
    lifted_plant = lifted.plant_lifted_matrix(PLANT, 20, PERIOD)
    with pytest.raises(ILCInputError, match="banded"):
        NormOptimalConstrained(lifted_plant, 1.0, 0.1, max_abs=1.0).update(
            trial, Memory.zeros(("j",), PERIOD, 20))
    banded = BandedNormOptimal(causal_plant(PLANT, PERIOD), np.ones(20), np.ones(20))
    with pytest.raises(ILCInputError, match="lower bound above"):
        bounded_step(banded, np.ones(20), np.ones(20), np.zeros(20))
    assert LAWS["norm_optimal_constrained"] is NormOptimalConstrained
    scenario = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                             ["law.type=norm_optimal_constrained", "law.model=nominal",
                              "law.max_abs=[100.0, 70.0]", "law.max_change=20.0"])
    assert scenario.law.parameters()["max_abs"] == {"joint2": 100.0, "joint3": 70.0}
    assert scenario.law.parameters()["max_change"] == 20.0
    with pytest.raises(ParameterError, match="max_abs must be > 0"):
        load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                      ["law.type=norm_optimal_constrained", "law.max_abs=[100.0, 0.0]"])


def test_1989_arm_at_22501_samples_keeps_its_bound_and_reaches_the_constrained_optimum():
    unconstrained = run_learning(load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                                               ["law.type=norm_optimal", "law.model=nominal"]),
                                 trials=3)
    peaks = np.abs(unconstrained.final_memory.values).max(axis=0)
    limits = np.round(0.65 * peaks, 1)           # ~100, ~70 N m: about 3/4 of samples bounded
    scenario = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                             ["law.type=norm_optimal_constrained", "law.model=nominal",
                              f"law.max_abs=[{limits[0]}, {limits[1]}]"])
    assert scenario.plant.reference.n_samples == 22501
    learned = []
    update = scenario.law.update

    def recording_update(trial, memory, *args, **kwargs):
        result = update(trial, memory, *args, **kwargs)
        learned.append(result.memory.values)
        return result
    scenario.law.update = recording_update
    run = run_learning(scenario, trials=4)
    assert len(learned) == 4
    for values in learned:
        assert np.all(np.abs(values) <= limits * ROUNDING)
    first_error, n_samples = run.errors[0], run.errors[0].shape[0]
    for column, joint in enumerate(scenario.plant.joint_names):
        # The constrained optimum of the model, min ||e_1 - G u|| over |u| <= limit (the arm is
        # linear, e_k = e_1 - G u_k): the bounded step from u = 0 with a small r = eps
        # (1e-4 q ||G||^2) brackets it, ||e(u_eps)||^2 - eps N limit^2 <= opt^2 <= ||e(u_eps)||^2
        model = causal_plant(scenario.plant.certificate_models[joint]["nominal"], ARM_PERIOD)
        eps = 1e-2 * default_r_weight(model, 1.0)
        banded = BandedNormOptimal(model, np.ones(n_samples), np.full(n_samples, eps))
        step = bounded_step(banded, first_error[:, column], np.full(n_samples, -limits[column]),
                            np.full(n_samples, limits[column]))
        upper = np.sum((first_error[:, column] - model.apply(step.step)) ** 2)
        lower = upper - eps * n_samples * limits[column] ** 2
        optimum_upper, optimum_lower = np.sqrt(upper / n_samples), np.sqrt(lower / n_samples)
        final = run.summaries[-1].rms[joint]
        assert optimum_lower > 0.95 * optimum_upper
        assert final <= 1.05 * optimum_lower and final >= 0.95 * optimum_upper, (
            f"{joint}: {final} vs [{optimum_lower}, {optimum_upper}]")
        assert run.summaries[0].rms[joint] > 3 * final     # it learned, within the bound
