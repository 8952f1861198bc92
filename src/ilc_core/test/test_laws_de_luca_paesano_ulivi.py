"""FilterPairLaw.de_luca_paesano_ulivi: iterated on a linear lifted loop, against the matrix-power
prediction."""

import numpy as np

from ilc_core import filters, lifted, systems
from ilc_core.laws import FilterPairLaw
from law_cases import PERIOD, PLANT, make_trial, make_memory, lifted_matrix


def test_iteration_matches_lifted_prediction_and_converges_to_the_fixed_point():
    n_samples = 60
    rng = np.random.default_rng(0)
    alpha, beta = 0.8, filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.03, 1.0]))
    loop = lifted.plant_lifted_matrix(PLANT, n_samples, PERIOD)  # w: u' responds to v as -w v
    drive = rng.standard_normal(n_samples)  # the y_d-driven part of u'
    law = FilterPairLaw.de_luca_paesano_ulivi(alpha, beta)
    a_matrix, b_matrix = lifted_matrix(alpha, n_samples), lifted_matrix(beta, n_samples)
    memory = make_memory(np.zeros(n_samples))
    predicted = np.zeros(n_samples)
    for trial_index in range(25):
        effort = drive - loop @ memory.values[:, 0]
        trial = make_trial(np.zeros(n_samples), memory.values, trial_index=trial_index,
                           feedback_effort=effort)
        memory = law.update(trial, memory).memory
        predicted = a_matrix @ (drive - loop @ predicted) + b_matrix @ predicted
        np.testing.assert_allclose(memory.values[:, 0], predicted, atol=1e-10)
    step = b_matrix - a_matrix @ loop
    assert lifted.spectral_radius(step) < 1
    fixed_point = np.linalg.solve(np.eye(n_samples) - step, a_matrix @ drive)
    transient = np.linalg.matrix_power(step, 25) @ (-fixed_point)
    np.testing.assert_allclose(memory.values[:, 0], fixed_point + transient, atol=1e-9)


def test_contraction_terms_name_the_closed_loop():
    terms = FilterPairLaw.de_luca_paesano_ulivi(0.25, 0.9).contraction_terms("any")
    assert terms.signal == "feedback_effort" and terms.plant.startswith("w:")
    assert terms.memory_filter.value == 0.9 and terms.learning_filter.value == 0.25
