"""Arimoto P-, D-, PD-type laws against lifted prediction and recorded derivatives."""

import numpy as np
import pytest

from ilc_core import filters, lifted
from ilc_core.laws import Arimoto
from ilc_core.trial import ILCInputError, Memory, TrialData
from law_cases import PERIOD, PLANT


def trial_from_error(error, feedforward, **fields):
    reference = np.linspace(0, 1, error.size)
    return TrialData(("j",), PERIOD, reference, reference - error, feedforward, **fields)


def test_pd_type_with_numerical_derivative_matches_lifted_prediction():
    n_samples = 40
    law = Arimoto(p_gain=0.6, d_gain=0.004)
    plant = lifted.plant_lifted_matrix(PLANT, n_samples, PERIOD)
    learning = law.contraction_terms("j").learning_filter.lifted_matrix(n_samples, PERIOD)
    np.testing.assert_allclose(learning, 0.6 * np.eye(n_samples)
                               + 0.004 * filters.Derivative().lifted_matrix(n_samples, PERIOD))
    initial_error = np.sin(np.linspace(0, np.pi, n_samples))
    memory = Memory.zeros(("j",), PERIOD, n_samples)
    predicted = np.zeros(n_samples)
    for _ in range(8):
        error = initial_error - plant @ memory.values[:, 0]
        result = law.update(trial_from_error(error, memory.values), memory)
        assert result.diagnostics["error_derivative"] == "numerical"
        memory = result.memory
        predicted = predicted + learning @ (initial_error - plant @ predicted)
        np.testing.assert_allclose(memory.values[:, 0], predicted, atol=1e-10)


def test_recorded_velocity_error_is_used_when_present():
    n_samples = 20
    error = np.linspace(0, 1, n_samples) ** 2
    rate = np.cos(np.arange(n_samples))  # deliberately not the derivative of error
    trial = trial_from_error(error, np.zeros(n_samples), reference_velocity=rate,
                             velocity=np.zeros(n_samples))
    result = Arimoto(p_gain=0.0, d_gain=2.0).update(trial, Memory.zeros(("j",), PERIOD, n_samples))
    np.testing.assert_allclose(result.memory.values[:, 0], 2.0 * rate)
    assert result.diagnostics["error_derivative"] == "recorded"


def test_integral_term_is_the_trapezoidal_integral():
    n_samples = 15
    error = np.ones(n_samples)
    result = Arimoto(i_gain=3.0).update(trial_from_error(error, np.zeros(n_samples)),
                                        Memory.zeros(("j",), PERIOD, n_samples))
    np.testing.assert_allclose(result.memory.values[:, 0], 3.0 * PERIOD * np.arange(n_samples))


def test_per_joint_gains_and_refusals():
    law = Arimoto(p_gain={"a": 1.0, "b": 2.0})
    trial = TrialData(("a", "b"), PERIOD, np.ones((5, 2)), np.zeros((5, 2)), np.zeros((5, 2)))
    values = law.update(trial, Memory.zeros(("a", "b"), PERIOD, 5)).memory.values
    np.testing.assert_allclose(values, [[1.0, 2.0]] * 5)
    with pytest.raises(ILCInputError, match="'c'"):
        Arimoto(p_gain={"a": 1.0}).update(
            TrialData(("a", "c"), PERIOD, np.ones((5, 2)), np.zeros((5, 2)), np.zeros((5, 2))),
            Memory.zeros(("a", "c"), PERIOD, 5))
    with pytest.raises(ILCInputError, match="p_gain"):
        Arimoto(p_gain=float("nan"))
    with pytest.raises(ILCInputError, match="output"):
        Arimoto(output="torque")
    with pytest.raises(ILCInputError, match="reference_velocity"):
        Arimoto(d_gain=1.0, output="velocity").update(trial_from_error(np.zeros(5), np.zeros(5)),
                                                      Memory.zeros(("j",), PERIOD, 5))
