"""The ADMM step of norm_optimal_rate: with a rate bound it is the dense QP's (a hand-checked KKT
point, reached by the exact polish of norm_optimal_rate_polish) with all three bounds active at
1,000 samples, and a memory that violates a lowered rate
bound goes to the nearest feasible memory (the law does not offer the rate bound: too slow on
long trials, see norm_optimal_rate); NormOptimalConstrained falls back to it where its active
sets cycle, and is otherwise what it was, bit for bit."""

import pathlib

import numpy as np
import pytest

from ilc_core import lifted, systems
from ilc_core.laws import NormOptimal, NormOptimalConstrained
from ilc_core.laws.norm_optimal_box import ActiveSetNotSettled, bounded_step
from ilc_core.laws.norm_optimal_constrained import step_box
from ilc_core.laws.norm_optimal_rate import nearest_memory, rate_bounds, rate_step
from ilc_core.laws.norm_optimal_solver import BandedNormOptimal, causal_plant, default_r_weight
from ilc_core.scenario import load_scenario
from ilc_core.trial import Memory, TrialData
from ilc_formats.parameter_files import ParameterError
from law_cases import PERIOD, PLANT

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
ARM_PERIOD = 4e-4
LOOP = systems.TransferFunction([1.0], [82.5, 130.0 + 20.4 * 45.7, 22.7 * 45.7])  # joint 2
NAMES = ("joint2",)
N_SAMPLES = 1000


def _trial(error, memory_values, period=ARM_PERIOD, names=NAMES):
    reference = np.zeros_like(error)
    return TrialData(names, period, reference, reference - error, memory_values, trial_index=1)


def _case(relative_r=1.0, memory_cycles=1.0):
    """The 1,000-sample error of the bounded test, the unconstrained step, a memory at half
    its peak."""
    rng = np.random.default_rng(7)
    time = np.arange(N_SAMPLES) * ARM_PERIOD
    error = (1e-2 * np.sin(2 * np.pi * time / time[-1])
             + 5e-3 * np.sign(np.sin(6 * np.pi * time / time[-1])))
    error += 1e-4 * np.cumsum(rng.standard_normal(N_SAMPLES))
    plant = causal_plant(LOOP, ARM_PERIOD)
    r = relative_r * default_r_weight(plant, 1.0)
    banded = BandedNormOptimal(plant, np.ones(N_SAMPLES), np.full(N_SAMPLES, r))
    free = BandedNormOptimal(plant, np.ones(N_SAMPLES),
                             np.full(N_SAMPLES, default_r_weight(plant, 1.0))).gain(error)
    memory = 0.5 * np.abs(free).max() * np.cos(memory_cycles * np.pi * time / time[-1])
    return error, r, banded, free, memory


def _dense_kkt_optimum(hessian, gradient, constraints, lower, upper, candidate):
    """The QP's optimum, hand-checked: the constraints the candidate meets (to 1e-7) taken as
    equalities, the dense KKT system solved, and the result accepted only if it is feasible
    and every multiplier has the sign of its bound (then it is THE optimum: H > 0)."""
    values = constraints @ candidate
    tolerance = 1e-7 * np.maximum(np.abs(lower), np.abs(upper))
    at_upper = np.abs(values - upper) <= tolerance
    at_lower = (np.abs(values - lower) <= tolerance) & ~at_upper
    active = at_upper | at_lower
    rows = constraints[active]
    size, count = hessian.shape[0], int(active.sum())
    kkt = np.block([[hessian, rows.T], [rows, np.zeros((count, count))]])
    solution = np.linalg.solve(kkt, np.r_[gradient, np.where(at_upper, upper, lower)[active]])
    optimum, multiplier = solution[:size], solution[size:]
    sign = np.where(at_upper, 1.0, -1.0)[active]
    assert np.all(multiplier * sign >= -1e-9 * np.abs(multiplier).max())   # KKT signs
    scale = np.abs(upper).max()
    assert np.all(constraints @ optimum <= upper + 1e-12 * scale)
    assert np.all(constraints @ optimum >= lower - 1e-12 * scale)
    return optimum, at_upper, at_lower


def test_rate_bounded_update_is_the_dense_qp_at_1000_samples():
    error, r, _, free, memory = _case()
    peak, peak_rate = np.abs(free).max(), np.abs(np.diff(free)).max() / ARM_PERIOD
    max_abs, max_change, max_rate = 0.6 * peak, 0.45 * peak, 0.5 * peak_rate
    gain = NormOptimal({"joint2": LOOP}).gains.for_joint("joint2")
    banded = gain.banded(N_SAMPLES, ARM_PERIOD)
    answer = rate_step(banded, error, rate_bounds(memory, max_abs, max_change,
                                                  max_rate * ARM_PERIOD))
    step = answer.step
    following = memory + step
    print("ADMM iterations at 1,000 samples:", answer.iterations, "polished:", answer.polished)
    assert answer.polished      # the exact polish of the rate rows answered, not ADMM's iterate
    plant = lifted.plant_lifted_matrix(LOOP, N_SAMPLES, ARM_PERIOD)
    hessian = plant.T @ plant + r * np.eye(N_SAMPLES)
    difference = np.diff(np.eye(N_SAMPLES), axis=0)
    constraints = np.vstack([np.eye(N_SAMPLES), difference])
    box_lower, box_upper = step_box(memory, max_abs, max_change)
    rate_limit = max_rate * ARM_PERIOD
    lower = np.r_[box_lower, -rate_limit - np.diff(memory)]
    upper = np.r_[box_upper, rate_limit - np.diff(memory)]
    optimum, at_upper, at_lower = _dense_kkt_optimum(hessian, plant.T @ error, constraints,
                                                     lower, upper, step)
    agreement = np.linalg.norm(step - optimum) / np.linalg.norm(optimum)
    print(f"ADMM vs the dense KKT optimum at 1,000 samples: {agreement:.2e}")
    assert agreement < 1e-6
    # all three bounds active somewhere
    on_abs = np.isclose(np.abs(following), max_abs, rtol=1e-7)
    on_change = np.isclose(np.abs(step), max_change, rtol=1e-7)
    on_rate = (at_upper | at_lower)[N_SAMPLES:]
    assert on_abs.sum() > 10 and on_change.sum() > 10 and on_rate.sum() > 5
    assert np.abs(following).max() <= max_abs * (1 + 1e-9)
    assert np.abs(step).max() <= max_change * (1 + 1e-9)
    assert np.abs(np.diff(following)).max() / ARM_PERIOD <= max_rate * (1 + 1e-9)


def test_the_cycling_active_set_case_falls_back_to_admm():
    """r_weight 1e-6 of the default: the active sets of the bounded step cycle (the law used to
    refuse the update); ADMM, polished from its sets, answers with the exact box QP."""
    error, r, banded, free, _ = _case(relative_r=1e-6)
    peak = np.abs(free).max()
    time = np.arange(N_SAMPLES) * ARM_PERIOD
    memory = 0.5 * peak * np.cos(3 * np.pi * time / time[-1])
    max_abs, max_change = 0.6 * peak, 0.45 * peak
    lower, upper = step_box(memory, max_abs, max_change)
    with pytest.raises(ActiveSetNotSettled, match="did not settle"):
        bounded_step(banded, error, lower, upper)
    law = NormOptimalConstrained({"joint2": LOOP}, r_weight=r, max_abs=max_abs,
                                 max_change=max_change)
    result = law.update(_trial(error[:, None], memory[:, None]),
                        Memory(NAMES, ARM_PERIOD, memory[:, None], trial_index=1))
    assert result.diagnostics["method"] == {"joint2": "admm"}
    print("fallback ADMM iterations:", result.diagnostics["admm_iterations"])
    step = result.memory.values[:, 0] - memory
    assert np.all(step >= lower - 1e-12 * peak) and np.all(step <= upper + 1e-12 * peak)
    # the box QP's KKT conditions, dense: mu = g - H x is 0 where free, >= 0 at upper, <= 0 at
    # lower
    plant = lifted.plant_lifted_matrix(LOOP, N_SAMPLES, ARM_PERIOD)
    multiplier = plant.T @ error - (plant.T @ plant + r * np.eye(N_SAMPLES)) @ step
    size = np.abs(plant.T @ error).max()
    near = 1e-9 * peak
    free_samples = (step > lower + near) & (step < upper - near)
    assert np.abs(multiplier[free_samples]).max(initial=0.0) <= 1e-9 * size
    assert np.all(multiplier[step >= upper - near] >= -1e-9 * size)
    assert np.all(multiplier[step <= lower + near] <= 1e-9 * size)


def test_a_memory_that_violates_a_lowered_rate_bound_goes_to_the_nearest_feasible_memory():
    n_samples = 200
    rng = np.random.default_rng(3)
    memory = np.cumsum(rng.standard_normal(n_samples))          # rates up to ~3 per sample
    max_abs, rate_limit, max_change = 8.0, 0.5, 0.2
    centre = nearest_memory(memory, max_abs, rate_limit)
    assert np.abs(centre).max() <= max_abs * (1 + 1e-9)
    assert np.abs(np.diff(centre)).max() <= rate_limit * (1 + 1e-9)
    # the projection: (u - c) . (w - c) <= 0 for every feasible w (a few checked)
    for feasible in (np.zeros(n_samples), 0.5 * centre, np.clip(np.linspace(-20, 20, n_samples),
                                                                -max_abs, max_abs) * 0.1):
        assert np.dot(memory - centre, feasible - centre) <= 1e-6 * np.linalg.norm(memory)
    np.testing.assert_array_equal(nearest_memory(centre * 0.5, max_abs, rate_limit),
                                  centre * 0.5)              # a feasible memory stays
    banded = NormOptimal(PLANT, 1.0, 0.1).gains.for_joint("j").banded(n_samples, PERIOD)
    error = 0.1 * np.sin(np.linspace(0, 4 * np.pi, n_samples))
    following = memory + rate_step(banded, error, rate_bounds(memory, max_abs, max_change,
                                                              rate_limit)).step
    assert np.abs(following).max() <= max_abs * (1 + 1e-9)
    assert np.abs(np.diff(following)).max() <= rate_limit * (1 + 1e-9)
    # max_change is measured from the nearest feasible memory on this trial
    assert np.abs(following - centre).max() <= max_change * (1 + 1e-6)


def test_where_the_active_sets_settle_the_law_is_what_it_was_and_takes_no_rate_bound():
    error, _, banded, free, memory = _case(memory_cycles=3.0)
    peak = np.abs(free).max()
    law = NormOptimalConstrained({"joint2": LOOP}, max_abs=0.6 * peak, max_change=0.45 * peak)
    result = law.update(_trial(error[:, None], memory[:, None]),
                        Memory(NAMES, ARM_PERIOD, memory[:, None], trial_index=1))
    lower, upper = step_box(memory, 0.6 * peak, 0.45 * peak)
    expected = memory + bounded_step(banded, error, lower, upper).step
    np.testing.assert_array_equal(result.memory.values[:, 0], expected)    # bit for bit
    assert result.diagnostics["method"] == {"joint2": "active_set"}
    assert "max_rate" not in law.parameters()
    with pytest.raises(TypeError, match="max_rate"):
        NormOptimalConstrained(PLANT, max_rate=1.0)
    with pytest.raises(ParameterError, match="max_rate is not offered.*guard.max_rate"):
        load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                      ["law.type=norm_optimal_constrained", "law.model=nominal",
                       "law.max_rate=100.0"])
