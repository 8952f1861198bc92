"""ModelInverse: alpha = 1/w learns in one trial on an exact model; the inverse filter itself."""

import numpy as np
import pytest

from ilc_core import certificate, filters, lifted, systems
from ilc_core.laws import InverseModel, ModelInverse
from ilc_core.trial import ILCInputError, Memory, TrialData

PERIOD = 0.005
JOINT = systems.pd_closed_loop(26.0, 100.0, 47.2 * 27.5, 12.3 * 27.5)  # 1989 joint 3


def test_inverse_lifted_matrix_is_apply_and_inverts_the_sampled_loop():
    inverse = InverseModel(JOINT)
    n_samples = 40
    brute = np.column_stack([inverse.apply(column, PERIOD) for column in np.eye(n_samples)])
    np.testing.assert_allclose(inverse.lifted_matrix(n_samples, PERIOD), brute, atol=1e-10)
    loop = lifted.plant_lifted_matrix(JOINT, n_samples, PERIOD)
    product = loop @ inverse.lifted_matrix(n_samples, PERIOD)
    # w alpha = 1 where reachable
    np.testing.assert_allclose(product[1:], np.eye(n_samples)[1:], atol=1e-9)
    np.testing.assert_allclose(product[0], 0.0, atol=1e-15)
    freqs = np.linspace(0, 100, 21)
    np.testing.assert_allclose(inverse.frequency_response(freqs, PERIOD) *
                               JOINT.discretize(PERIOD, "zoh").frequency_response(freqs), 1.0,
                               atol=1e-10)


def test_exact_inverse_with_beta_one_learns_in_one_trial():
    """1989 eq. (11): alpha = 1/w, beta = 1 gives exact tracking after one trial. In the lifted
    loop u' = drive - w v; after one update only u'[0] is left (no input can change the first
    sample of a strictly causal loop)."""
    n_samples = 60
    loop = lifted.plant_lifted_matrix(JOINT, n_samples, PERIOD)
    drive = np.random.default_rng(5).standard_normal(n_samples)
    law = ModelInverse(JOINT, beta=1.0)
    memory = Memory.zeros(("j",), PERIOD, n_samples)
    trial = TrialData(("j",), PERIOD, np.zeros(n_samples), np.zeros(n_samples), memory.values,
                      feedback_effort=drive)
    memory = law.update(trial, memory).memory
    effort_after = drive - loop @ memory.values[:, 0]
    assert abs(effort_after[0] - drive[0]) < 1e-12
    assert np.max(np.abs(effort_after[1:])) < 1e-8 * np.max(np.abs(drive))


def test_lowpass_inverse_certifies_as_exact_and_plain_inverse_keeps_no_margin():
    beta = filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    freqs = certificate.frequency_grid(PERIOD, 201)
    discrete = JOINT.discretize(PERIOD, "zoh")
    lowpass_inverse = certificate.certify(ModelInverse(JOINT, beta, learning="lowpass_inverse"),
                                          {"j": discrete}, PERIOD, freqs_hz=freqs, n_samples=100)
    assert lowpass_inverse.entries[0].max_contraction < 1e-9
    assert lowpass_inverse.entries[0].lifted_spectral_radius < 0.65
    plain = certificate.certify(ModelInverse(JOINT, beta), {"j": discrete}, PERIOD, freqs_hz=freqs)
    response = beta.frequency_response(freqs, PERIOD).real
    # |beta - 1|
    np.testing.assert_allclose(plain.entries[0].contraction, np.abs(response - 1.0), atol=1e-9)


def test_non_minimum_phase_model_is_refused():
    nonminimum = systems.TransferFunction([-1.0, 5.0], [1.0, 6.0, 5.0])
    with pytest.raises(ILCInputError, match="outside"):
        InverseModel(nonminimum).apply(np.ones(10), PERIOD)
    with pytest.raises(ILCInputError, match="implementation"):
        InverseModel(JOINT, implementation="svd")
    with pytest.raises(ILCInputError, match="learning"):
        ModelInverse(JOINT, learning="fast")
