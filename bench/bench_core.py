"""Benchmark of the ILC engine's hot paths against straightforward reference implementations.

Run: /tmp/probe/v/bin/python bench/bench_core.py   (about a minute on two cores)

* one update of De Luca-Paesano-Ulivi (alpha = 0.25, zero-phase beta = 1/(1 + 0.008 s)) and of
  Kavli (27-tap 5 Hz FIR B and the 31-tap L = B P^-1) for 1, 2, 7 joints x 10^3..10^5 samples,
  against a per-joint Python loop (filtfilt per column / numpy.convolve per column);
* a lifted certificate (Kavli law, one joint, one AR(4) model) for 500 and 2000 samples,
  against lifted matrices built column by column and dense eig + full SVD.
The goal checked at the end: one update for 7 joints x 10^4 samples under 20 ms.
"""

from __future__ import annotations

import pathlib
import sys
import time

import numpy as np
import scipy.signal

for _package in ("ilc_core", "ilc_formats"):
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "src" / _package))

from ilc_core import certificate, filters, systems  # noqa: E402
from ilc_core.laws import FilterPairLaw, ar_model, inverse_model_lowpass  # noqa: E402
from ilc_core.trial import Memory, TrialData  # noqa: E402

PERIOD = 0.001
CENTRED = [333.3, -1173.4, 1596.2, -991.8, 236.7]
GOAL_SECONDS = 0.020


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
    effort_trial = TrialData(names, PERIOD, reference, position, memory_values, feedback_effort=effort)
    reference_trial = TrialData(names, PERIOD, reference, position, memory_values, injection="position_reference")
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
    learning = np.column_stack([learning_filter.apply(eye[:, k], period) for k in range(n_samples)])
    plant_matrix = np.column_stack([scipy.signal.lfilter(plant.num, plant.den, eye[:, k]) for k in range(n_samples)])
    step = memory - learning @ plant_matrix
    return np.max(np.abs(np.linalg.eigvals(step))), np.linalg.norm(step, 2)


def main():
    rng = np.random.default_rng(0)
    beta = filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    dpu = FilterPairLaw.de_luca_paesano_ulivi(0.25, beta)
    b, a = beta.coefficients(PERIOD)
    pad = filters._default_pad_length(b, a)
    lowpass = filters.windowed_sinc_design(50.0, 27, PERIOD)  # Kavli's 5 Hz at 100 Hz, scaled to 1 kHz
    learning = inverse_model_lowpass(CENTRED, lowpass)
    kavli = FilterPairLaw.kavli(learning, lowpass)

    print(f"{'case':<34}{'engine ms':>11}{'reference ms':>14}{'speed-up':>10}")
    goal = {}
    for n_samples in (1_000, 10_000, 100_000):
        for n_joints in (1, 2, 7):
            effort_trial, effort_memory, reference_trial, reference_memory = make_case(n_joints, n_samples, rng)
            repeats = 20 if n_samples <= 10_000 else 3
            ours = dpu.update(effort_trial, effort_memory).memory.values
            np.testing.assert_allclose(ours, reference_dpu(effort_trial, effort_memory, b, a, pad), atol=1e-9)
            engine = best_time(lambda: dpu.update(effort_trial, effort_memory), repeats)
            baseline = best_time(lambda: reference_dpu(effort_trial, effort_memory, b, a, pad), repeats)
            print(f"{f'DPU update {n_joints} j x {n_samples}':<34}{engine * 1e3:>11.2f}{baseline * 1e3:>14.2f}"
                  f"{baseline / engine:>10.1f}")
            if (n_joints, n_samples) == (7, 10_000):
                goal["DeLucaPaesanoUlivi"] = engine
            ours = kavli.update(reference_trial, reference_memory).memory.values
            np.testing.assert_allclose(ours, reference_kavli(reference_trial, reference_memory, lowpass, learning),
                                       atol=1e-9)
            engine = best_time(lambda: kavli.update(reference_trial, reference_memory), repeats)
            baseline = best_time(lambda: reference_kavli(reference_trial, reference_memory, lowpass, learning),
                                 repeats)
            print(f"{f'Kavli update {n_joints} j x {n_samples}':<34}{engine * 1e3:>11.2f}{baseline * 1e3:>14.2f}"
                  f"{baseline / engine:>10.1f}")
            if (n_joints, n_samples) == (7, 10_000):
                goal["Kavli"] = engine

    period = 0.01
    kavli_100 = FilterPairLaw.kavli(inverse_model_lowpass(CENTRED, filters.windowed_sinc_design(5.0, 27, period)),
                                    filters.windowed_sinc_design(5.0, 27, period))
    plant = ar_model([651.5, -2301.3, 3093.2, -1871.5, 429.2], period)
    for n_samples in (500, 2000):
        result = {}

        def engine_run():
            result["cert"] = certificate.certify(kavli_100, {"joint": plant}, period, n_samples=n_samples)

        engine = best_time(engine_run, 1)
        reference_values = {}

        def reference_run():
            reference_values["rho"], reference_values["sigma"] = reference_certificate(kavli_100, plant, n_samples,
                                                                                      period)

        baseline = best_time(reference_run, 1)
        entry = result["cert"].entries[0]
        assert abs(entry.lifted_spectral_radius - reference_values["rho"]) < 1e-8
        assert abs(entry.lifted_max_singular_value - reference_values["sigma"]) < 1e-6
        print(f"{f'lifted certificate N={n_samples}':<34}{engine * 1e3:>11.1f}{baseline * 1e3:>14.1f}"
              f"{baseline / engine:>10.1f}")

    for law, seconds in goal.items():
        verdict = "met" if seconds < GOAL_SECONDS else "NOT met"
        print(f"goal: {law} update for 7 joints x 10^4 samples in {seconds * 1e3:.2f} ms < 20 ms: {verdict}")


if __name__ == "__main__":
    main()
