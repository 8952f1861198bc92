"""FilterPairLaw.reference_learning (De Luca-Ulivi 1992): mu_k = alpha e_k + beta mu_{k-1} on the
reference."""

import numpy as np

from ilc_core import filters, lifted
from ilc_core.laws import FilterPairLaw
from law_cases import PERIOD, PLANT, make_trial, make_memory, lifted_matrix


def test_memory_is_the_reference_offset_and_matches_lifted_prediction():
    n_samples = 50
    alpha = filters.Cascade(filters.time_lead(0.01), filters.Gain(0.5))
    beta = filters.wcam(1, 4)
    law = FilterPairLaw.reference_learning(alpha, beta)
    assert law.injection == "position_reference"
    loop = lifted.plant_lifted_matrix(PLANT, n_samples, PERIOD)  # reference to position
    desired = np.linspace(0, 1, n_samples) ** 2
    a_matrix, b_matrix = lifted_matrix(alpha, n_samples), lifted_matrix(beta, n_samples)
    memory = make_memory(np.zeros(n_samples), injection="position_reference")
    predicted = np.zeros(n_samples)
    for trial_index in range(12):
        error = desired - loop @ (desired + memory.values[:, 0])  # next reference: y_d + mu
        trial = make_trial(error, memory.values, injection="position_reference",
                           trial_index=trial_index)
        memory = law.update(trial, memory).memory
        predicted = a_matrix @ (desired - loop @ (desired + predicted)) + b_matrix @ predicted
        np.testing.assert_allclose(memory.values[:, 0], predicted, atol=1e-10)
    terms = law.contraction_terms("joint_0")
    assert terms.signal == "error" and terms.learning_filter is law.alpha.for_joint("joint_0")
