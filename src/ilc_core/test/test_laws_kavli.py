"""FilterPairLaw.kavli: u_{k+1} = B u_k + L e_k, the inverse AR model, against lifted
prediction."""

import numpy as np
import pytest

from ilc_core import filters, lifted
from ilc_core.laws import FilterPairLaw, ar_model, inverse_ar_model, inverse_model_lowpass
from ilc_core.trial import ILCInputError
from law_cases import PERIOD, make_trial, make_memory, lifted_matrix


CENTRED = [333.3, -1173.4, 1596.2, -991.8, 236.7]


def test_inverse_ar_model_is_the_exact_anticausal_inverse():
    inverse = inverse_ar_model(CENTRED, PERIOD)
    assert inverse.origin == 1  # a0 z + a1 + a2 z^-1 + ...
    freqs = np.linspace(0, 50, 101)
    product = (inverse.frequency_response(freqs)
               * ar_model(CENTRED, PERIOD).frequency_response(freqs))
    np.testing.assert_allclose(product, 1.0, atol=1e-10)
    signal = np.random.default_rng(2).standard_normal(40)
    plant_output = lifted.plant_lifted_matrix(ar_model(CENTRED, PERIOD), 40, PERIOD) @ signal
    recovered = filters.FIR(inverse, padding="zero").apply(plant_output, PERIOD)
    # the last input is never seen
    np.testing.assert_allclose(recovered[:-1], signal[:-1], atol=1e-8)
    with pytest.raises(ILCInputError, match="a0"):
        inverse_ar_model([0.0, 1.0], PERIOD)


def test_iteration_matches_lifted_prediction():
    n_samples = 80
    lowpass = filters.windowed_sinc_design(5.0, 27, PERIOD)
    learning = inverse_model_lowpass(CENTRED, lowpass)
    law = FilterPairLaw.kavli(learning, lowpass)
    assert law.injection == "position_reference"
    plant = lifted.plant_lifted_matrix(ar_model([651.5, -2301.3, 3093.2, -1871.5, 429.2], PERIOD),
                                       n_samples, PERIOD)
    initial_error = np.sin(np.linspace(0, 3 * np.pi, n_samples))
    l_matrix, b_matrix = lifted_matrix(learning, n_samples), lifted_matrix(lowpass, n_samples)
    memory = make_memory(np.zeros(n_samples), injection="position_reference")
    predicted = np.zeros(n_samples)
    for trial_index in range(10):
        error = initial_error - plant @ memory.values[:, 0]
        trial = make_trial(error, memory.values, injection="position_reference",
                           trial_index=trial_index)
        memory = law.update(trial, memory).memory
        predicted = b_matrix @ predicted + l_matrix @ (initial_error - plant @ predicted)
        np.testing.assert_allclose(memory.values[:, 0], predicted, atol=1e-9)
    final_error = initial_error - plant @ memory.values[:, 0]
    assert np.sqrt(np.mean(final_error ** 2)) < 0.2 * np.sqrt(np.mean(initial_error ** 2))


def test_effort_injection_is_selectable():
    law = FilterPairLaw.kavli(0.5, 1.0, injection="effort")
    trial = make_trial(np.ones(10), np.zeros(10))
    np.testing.assert_allclose(law.update(trial, make_memory(np.zeros(10))).memory.values, 0.5)
    assert law.contraction_terms("j").plant.startswith("P: closed loop from feedforward effort")
