"""Benchmark of the ILC engine's hot paths against straightforward reference implementations.

Run (workspace sourced): python bench/bench_core.py   (a few minutes on two cores)

* one update of De Luca-Paesano-Ulivi (alpha = 0.25, zero-phase beta = 1/(1 + 0.008 s)) and of
  Kavli (27-tap 5 Hz FIR B and the 31-tap L = B P^-1) for 1, 2, 7 joints x 10^3..10^5 samples,
  against a per-joint Python loop (filtfilt per column / numpy.convolve per column);
* a lifted certificate (Kavli law, one joint, one AR(4) model) for 500 and 2000 samples,
  against lifted matrices built column by column and dense eig + full SVD;
* the lifted test of the 1989 law (alpha = 0.25, causal beta = 1/(1 + 0.008 s), joint 2 of
  Table 1 at 400 us; and beta = 1, the clustered-spectrum case): matrix-free (lifted_operator)
  against the dense path the engine used before (lifted.trial_map, spectral_radius,
  max_singular_value) at 2,000 samples, then matrix-free alone at the 1989 trial's 22,501
  samples (the dense matrix would be 4 GB), and the 7-joint 10^4-sample scenario's whole analysis.
* one norm-optimal update (banded solver, the 1989 effort loops of joints 2 and 3, default r) at
  the 1989 trial's 22,501 samples beside the alpha/beta update of the same trial and the dense
  solution (lifted G, Cholesky) at 2,000 samples, and one constrained norm-optimal update
  (norm_optimal_constrained, |v| <= half the unconstrained memory's peak per joint) at 22,501.
* one coupled norm-optimal update (norm_optimal_coupled, the 1988 two-link arm's MIMO
  linearisation, 1001 samples) beside the same law per joint.
Goals checked at the end: one update for 7 joints x 10^4 samples under 20 ms; the lifted test of
22,501 samples on one joint under 10 s; the 22,501-sample norm-optimal update under 100 x the
alpha/beta update.
"""

from __future__ import annotations

import pathlib
import time

import numpy as np
import scipy.signal

from ilc_core import certificate, filters, lifted, lifted_operator, systems
from ilc_core.laws import (FilterPairLaw, NormOptimal, NormOptimalConstrained,
                           NormOptimalCoupled, ar_model, inverse_model_lowpass)
from ilc_core.models.two_link_1988 import MODELED_PARAMETERS, TwoLinkArm1988
from ilc_core.models.two_link_linearised import linearise_torque_loop
from ilc_core.trajectories import oh_1988_two_link_reference
from ilc_core.trial import Memory, TrialData

PERIOD = 0.001
CENTRED = [333.3, -1173.4, 1596.2, -991.8, 236.7]
GOAL_SECONDS = 0.020
NORM_OPTIMAL_GOAL_RATIO = 100.0
LIFTED_GOAL_SECONDS = 10.0
PARAMS = pathlib.Path(__file__).resolve().parents[1] / "params"


def best_time(function, repeats):
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def make_case(n_joints, n_samples, rng):
    names = tuple(f"joint_{i}" for i in range(n_joints))
    reference = np.cumsum(rng.standard_normal((n_samples, n_joints)), axis=0) * 1e-3
    position = reference - 1e-3 * rng.standard_normal((n_samples, n_joints))
    memory_values = rng.standard_normal((n_samples, n_joints))
    effort = rng.standard_normal((n_samples, n_joints))
    effort_trial = TrialData(names, PERIOD, reference, position, memory_values,
                             feedback_effort=effort)
    reference_trial = TrialData(names, PERIOD, reference, position, memory_values,
                                injection="position_reference")
    return (effort_trial, Memory(names, PERIOD, memory_values),
            reference_trial, Memory(names, PERIOD, memory_values, injection="position_reference"))


def reference_dpu(trial, memory, b, a, pad):
    """Per-joint loop: pad by holding the ends, filtfilt, cut."""
    out = np.empty_like(memory.values)
    for joint in range(trial.n_joints):
        column = memory.values[:, joint]
        padded = np.r_[np.full(pad, column[0]), column, np.full(pad, column[-1])]
        smoothed = scipy.signal.filtfilt(b, a, padded, padtype=None)[pad:-pad]
        out[:, joint] = 0.25 * trial.feedback_effort[:, joint] + smoothed
    return out


def fir_by_convolve(taps, origin, column):
    before, after = len(taps) - 1 - origin, origin
    padded = np.r_[np.full(before, column[0]), column, np.full(after, column[-1])]
    return np.convolve(padded, taps, mode="valid")


def reference_kavli(trial, memory, lowpass, learning):
    out = np.empty_like(memory.values)
    error = trial.error
    for joint in range(trial.n_joints):
        out[:, joint] = (fir_by_convolve(lowpass.taps, lowpass.origin, memory.values[:, joint])
                         + fir_by_convolve(learning.taps, learning.origin, error[:, joint]))
    return out


def reference_certificate(law, plant, n_samples, period):
    """Lifted matrices column by column from apply/simulation, then dense eig and SVD."""
    terms = law.contraction_terms("joint")
    memory_filter, learning_filter = terms.memory_filter, terms.learning_filter
    eye = np.eye(n_samples)
    memory = np.column_stack([memory_filter.apply(eye[:, k], period) for k in range(n_samples)])
    learning = np.column_stack([learning_filter.apply(eye[:, k], period)
                                for k in range(n_samples)])
    plant_matrix = np.column_stack([scipy.signal.lfilter(plant.num, plant.den, eye[:, k])
                                    for k in range(n_samples)])
    step = memory - learning @ plant_matrix
    return np.max(np.abs(np.linalg.eigvals(step))), np.linalg.norm(step, 2)


def main():
    rng = np.random.default_rng(0)
    beta = filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    dpu = FilterPairLaw.de_luca_paesano_ulivi(0.25, beta)
    b, a = beta.coefficients(PERIOD)
    pad = filters._default_pad_length(b, a)
    # Kavli's 5 Hz at 100 Hz, scaled to 1 kHz
    lowpass = filters.windowed_sinc_design(50.0, 27, PERIOD)
    learning = inverse_model_lowpass(CENTRED, lowpass)
    kavli = FilterPairLaw.kavli(learning, lowpass)

    print(f"{'case':<34}{'engine ms':>11}{'reference ms':>14}{'speed-up':>10}")
    goal = {}
    for n_samples in (1_000, 10_000, 100_000):
        for n_joints in (1, 2, 7):
            effort_trial, effort_memory, reference_trial, reference_memory = make_case(
                n_joints, n_samples, rng)
            repeats = 20 if n_samples <= 10_000 else 3
            ours = dpu.update(effort_trial, effort_memory).memory.values
            np.testing.assert_allclose(ours, reference_dpu(effort_trial, effort_memory, b, a, pad),
                                       atol=1e-9)
            engine = best_time(lambda: dpu.update(effort_trial, effort_memory), repeats)
            baseline = best_time(lambda: reference_dpu(effort_trial, effort_memory, b, a, pad),
                                 repeats)
            print(f"{f'DPU update {n_joints} j x {n_samples}':<34}{engine * 1e3:>11.2f}"
                  f"{baseline * 1e3:>14.2f}{baseline / engine:>10.1f}")
            if (n_joints, n_samples) == (7, 10_000):
                goal["DeLucaPaesanoUlivi"] = engine
            ours = kavli.update(reference_trial, reference_memory).memory.values
            np.testing.assert_allclose(ours, reference_kavli(reference_trial, reference_memory,
                                                             lowpass, learning),
                                       atol=1e-9)
            engine = best_time(lambda: kavli.update(reference_trial, reference_memory), repeats)
            baseline = best_time(lambda: reference_kavli(reference_trial, reference_memory,
                                                         lowpass, learning),
                                 repeats)
            print(f"{f'Kavli update {n_joints} j x {n_samples}':<34}{engine * 1e3:>11.2f}"
                  f"{baseline * 1e3:>14.2f}{baseline / engine:>10.1f}")
            if (n_joints, n_samples) == (7, 10_000):
                goal["Kavli"] = engine

    period = 0.01
    kavli_100 = FilterPairLaw.kavli(
        inverse_model_lowpass(CENTRED, filters.windowed_sinc_design(5.0, 27, period)),
        filters.windowed_sinc_design(5.0, 27, period))
    plant = ar_model([651.5, -2301.3, 3093.2, -1871.5, 429.2], period)
    terms = kavli_100.contraction_terms("joint")
    print(f"{'Kavli lifted certificate':<34}{'engine ms':>11}{'old dense ms':>14}"
          f"{'column ref ms':>15}{'vs old':>8}")
    for n_samples in (500, 2000):
        result = {}

        def engine_run():
            result["cert"] = certificate.certify(kavli_100, {"joint": plant}, period,
                                                 n_samples=n_samples)

        engine = best_time(engine_run, 1)
        old = {}

        def old_run():  # the engine's dense path before lifted_operator, the same law and plant
            old["rho"], old["sigma"] = dense_lifted(terms.memory_filter, terms.learning_filter,
                                                    plant, n_samples, period)

        old_seconds = best_time(old_run, 1)
        reference_values = {}

        def reference_run():
            reference_values["rho"], reference_values["sigma"] = reference_certificate(
                kavli_100, plant, n_samples, period)

        baseline = best_time(reference_run, 1)
        entry = result["cert"].entries[0]
        assert abs(entry.lifted_spectral_radius - reference_values["rho"]) < 1e-8
        assert abs(entry.lifted_max_singular_value - reference_values["sigma"]) < 1e-6
        assert abs(old["sigma"] - entry.lifted_max_singular_value) < 1e-6
        print(f"{f'N={n_samples}, {entry.lifted.spectral_radius_method}':<34}{engine * 1e3:>11.1f}"
              f"{old_seconds * 1e3:>14.1f}{baseline * 1e3:>15.1f}{old_seconds / engine:>8.1f}")

    lifted_seconds = lifted_1989_benchmarks()
    norm_optimal_ratio = norm_optimal_benchmark()
    coupled_norm_optimal_benchmark()
    for law, seconds in goal.items():
        verdict = "met" if seconds < GOAL_SECONDS else "NOT met"
        print(f"goal: {law} update for 7 joints x 10^4 samples in {seconds * 1e3:.2f} ms "
              f"< 20 ms: {verdict}")
    verdict = "met" if lifted_seconds < LIFTED_GOAL_SECONDS else "NOT met"
    print(f"goal: lifted test of the 1989 law, 22,501 samples, one joint, "
          f"in {lifted_seconds:.2f} s < {LIFTED_GOAL_SECONDS:g} s: {verdict}")
    verdict = "met" if norm_optimal_ratio < NORM_OPTIMAL_GOAL_RATIO else "NOT met"
    print(f"goal: norm-optimal update at 22,501 samples {norm_optimal_ratio:.1f} x the alpha/beta "
          f"update < {NORM_OPTIMAL_GOAL_RATIO:g} x: {verdict}")


def dense_lifted(memory_filter, learning_filter, plant, n_samples, period):
    """The engine's lifted test before the matrix-free operator: dense N x N matrices."""
    matrix = lifted.trial_map(memory_filter, learning_filter, plant, n_samples, period)
    return lifted.spectral_radius(matrix), lifted.max_singular_value(matrix)


def lifted_1989_benchmarks() -> float:
    """Matrix-free against dense at 2,000 samples, then matrix-free at 22,501; returns the
    22,501-sample time of the beta law (the goal's case)."""
    from ilc_core.scenario import load_scenario
    from ilc_core.scenario.analysis import analyze

    period = 400e-6
    loop = systems.pd_closed_loop(82.5, 130.0, 22.7 * 45.7, 20.4 * 45.7)
    beta = filters.CausalIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    print(f"{'1989 lifted test, joint 2':<34}{'N':>7}{'rho':>11}{'sigma_max':>12}{'seconds':>10}"
          f"{'dense s':>10}{'speed-up':>10}")
    goal_seconds = np.nan
    for label, memory_filter in (("beta = 1/(1 + 0.008 s)", beta),
                                 ("beta = 1 (clustered sigma)", 1.0)):
        for n_samples in (2000, 22501):
            start = time.perf_counter()
            figures = lifted_operator.trial_map_figures(memory_filter, 0.25, loop, n_samples,
                                                        period)
            seconds = time.perf_counter() - start
            dense_text = speed_up = ""
            if n_samples <= 2000:
                start = time.perf_counter()
                # ARPACK (the old path's svds) does not converge on this one
                if memory_filter == 1.0:
                    matrix = lifted.trial_map(memory_filter, 0.25, loop, n_samples, period)
                    rho, sigma = lifted.spectral_radius(matrix), float(np.linalg.norm(matrix, 2))
                else:
                    rho, sigma = dense_lifted(memory_filter, 0.25, loop, n_samples, period)
                dense_seconds = time.perf_counter() - start
                assert (abs(rho - figures.spectral_radius) < 1e-9
                        and abs(sigma - figures.max_singular_value) < 1e-6)
                dense_text, speed_up = f"{dense_seconds:.2f}", f"{dense_seconds / seconds:.0f}"
            else:
                goal_seconds = seconds if memory_filter is beta else goal_seconds
            print(f"{label:<34}{n_samples:>7}{figures.spectral_radius:>11.6f}"
                  f"{figures.max_singular_value:>12.6f}"
                  f"{seconds:>10.2f}{dense_text:>10}{speed_up:>10}")
    zero_phase = filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    for n_samples in (2000, 5000, 22501):  # a non-triangular map: rho by eigs, within its budget
        start = time.perf_counter()
        figures = lifted_operator.trial_map_figures(zero_phase, 0.25, loop, n_samples, period,
                                                    dense_eigenvalue_limit=0)
        seconds = time.perf_counter() - start
        radius = ("undetermined" if figures.spectral_radius is None
                  else f"{figures.spectral_radius:.6f}")
        print(f"{'zero-phase beta (full map)':<34}{n_samples:>7}{radius:>13}"
              f"{figures.max_singular_value:>10.6f}{seconds:>10.2f}")
    setup = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml",
                           PARAMS / "variants/deluca_1989_seven_joints_1khz.yaml"])
    start = time.perf_counter()
    analysis = analyze(setup)
    print(f"{'ilc analyze, 7 joints x 10,001':<34}{10001:>7}"
          f"{max(e.lifted_spectral_radius for e in analysis.entries):>11.6f}"
          f"{max(e.lifted_max_singular_value for e in analysis.entries):>12.6f}"
          f"{time.perf_counter() - start:>10.2f}")
    return goal_seconds


def norm_optimal_benchmark(repeats: int = 5) -> float:
    """One norm-optimal update of the 1989 trial (two joints, their effort loops, banded),
    the alpha/beta update of the same trial, and the dense solution at 2,000 samples; returns the
    22,501-sample update's time over the alpha/beta update's."""
    period, names = 400e-6, ("joint2", "joint3")
    loops = {"joint2": systems.TransferFunction([1.0], [82.5, 130.0 + 20.4 * 45.7, 22.7 * 45.7]),
             "joint3": systems.TransferFunction([1.0], [26.0, 100.0 + 12.3 * 27.5, 47.2 * 27.5])}
    beta = filters.CausalIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    alpha_beta = FilterPairLaw.de_luca_paesano_ulivi(0.25, beta)
    rng = np.random.default_rng(1)

    def case(n_samples):
        error = np.cumsum(rng.standard_normal((n_samples, 2)), axis=0) * 1e-4
        trial = TrialData(names, period, np.zeros_like(error), -error, np.zeros_like(error),
                          feedback_effort=rng.standard_normal((n_samples, 2)))
        return trial, Memory.zeros(names, period, n_samples)

    trial, memory = case(22501)
    reference = best_time(lambda: alpha_beta.update(trial, memory), repeats)
    banded = NormOptimal(loops)
    start = time.perf_counter()
    banded.update(trial, memory)        # the first update factors the banded system
    first = time.perf_counter() - start
    full = best_time(lambda: banded.update(trial, memory), repeats)
    # the memory bound at half the unconstrained memory's peak: about half the samples bounded
    peaks = np.abs(banded.update(trial, memory).memory.values).max(axis=0)
    bounded = NormOptimalConstrained(loops, max_abs=dict(zip(names, 0.5 * peaks)))
    start = time.perf_counter()
    bounded_result = bounded.update(trial, memory)
    bounded_first = time.perf_counter() - start
    assert np.all(np.abs(bounded_result.memory.values) <= 0.5 * peaks * (1 + 1e-12))
    bounded_warm = best_time(lambda: bounded.update(trial, memory), repeats)
    short_trial, short_memory = case(2000)
    dense = NormOptimal(loops, solver="dense")
    start = time.perf_counter()
    dense_values = dense.update(short_trial, short_memory).memory.values
    dense_first = time.perf_counter() - start
    dense_warm = best_time(lambda: dense.update(short_trial, short_memory), repeats)
    banded_values = NormOptimal(loops).update(short_trial, short_memory).memory.values
    agreement = np.linalg.norm(banded_values - dense_values) / np.linalg.norm(dense_values)
    assert agreement < 1e-9
    print(f"{'1989 update, 2 joints':<34}{'N':>7}{'first ms':>10}{'update ms':>11}"
          f"{'x alpha/beta':>14}")
    rows = (("alpha/beta (causal beta)", 22501, reference, reference),
            ("norm-optimal, banded", 22501, first, full),
            ("norm-optimal, |v| <= peak / 2", 22501, bounded_first, bounded_warm),
            ("norm-optimal, dense", 2000, dense_first, dense_warm))
    for label, n_samples, cold, warm in rows:
        print(f"{label:<34}{n_samples:>7}{cold * 1e3:>10.2f}{warm * 1e3:>11.2f}"
              f"{warm / reference:>14.1f}")
    print(f"{'banded vs dense at 2,000':<34}{'relative difference':>28} {agreement:.1e}")
    print(f"{'bounded samples, active-set LUs':<34}"
          f"{str(bounded_result.diagnostics['bounded_samples']):>28} "
          f"{bounded_result.diagnostics['active_set_iterations']}")
    return full / reference


def coupled_norm_optimal_benchmark(repeats: int = 3) -> None:
    """One coupled norm-optimal update (MIMO banded, laws.norm_optimal_coupled) of the 1988
    two-link arm's 1001-sample trial, beside the same law per joint (G_ii only)."""
    reference = oh_1988_two_link_reference(0.001)
    start = time.perf_counter()
    model = linearise_torque_loop(TwoLinkArm1988(MODELED_PARAMETERS), reference)
    linearise = time.perf_counter() - start
    names, n_samples = model.joint_names, model.n_samples
    error = np.cumsum(np.random.default_rng(2).standard_normal((n_samples, 2)), axis=0) * 1e-4
    trial = TrialData(names, 0.001, np.zeros_like(error), -error, np.zeros_like(error))
    memory = Memory.zeros(names, 0.001, n_samples)
    print(f"{'1988 two-link update, 2 joints':<34}{'N':>7}{'first ms':>10}{'update ms':>11}")
    print(f"{'linearisation along eq. (28)':<34}{n_samples:>7}{linearise * 1e3:>10.1f}")
    for coupling in ("coupled", "per_joint"):
        law = NormOptimalCoupled(model, 1.0, None, coupling, relative_r=1e-6)
        start = time.perf_counter()
        law.update(trial, memory)         # ||G||_2 (svds) and the banded LU
        first = time.perf_counter() - start
        warm = best_time(lambda: law.update(trial, memory), repeats)
        print(f"{'norm-optimal MIMO, ' + coupling:<34}{n_samples:>7}{first * 1e3:>10.1f}"
              f"{warm * 1e3:>11.2f}")


if __name__ == "__main__":
    main()
