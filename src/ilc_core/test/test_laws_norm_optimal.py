"""NormOptimal: the lifted minimiser, monotone error decrease, and its refusals."""

import numpy as np
import pytest

from ilc_core import lifted, systems
from ilc_core.laws import NormOptimal
from ilc_core.trial import ILCInputError, Memory, TrialData
from law_cases import PERIOD, PLANT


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
