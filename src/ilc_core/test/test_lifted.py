"""lifted: plant matrices against simulation, spectral radius and norm against numpy.linalg."""

import numpy as np
import pytest
import scipy.signal

from ilc_core import certificate, filters, lifted, systems
from ilc_core.trial import ILCInputError

RNG = np.random.default_rng(3)


def simulate_columns(model, n_samples):
    """Brute force: the response to each unit impulse, one lfilter run per column."""
    columns = []
    for column in np.eye(n_samples):
        causal = scipy.signal.lfilter(model.num, model.den,
                                      np.r_[column, np.zeros(max(model.shift, 0))])
        # z^shift: output sample n is the causal response at n + shift
        shifted = np.zeros(n_samples)
        for n in range(n_samples):
            if 0 <= n + model.shift < causal.size:
                shifted[n] = causal[n + model.shift]
        columns.append(shifted)
    return np.column_stack(columns)


@pytest.mark.parametrize("shift", [0, 2, -3])
def test_discrete_plant_matrix_matches_simulation(shift):
    model = systems.DiscreteTransferFunction([0.2, 0.1], [1.0, -0.7], 0.01, shift=shift)
    np.testing.assert_allclose(lifted.plant_lifted_matrix(model, 25, 0.01),
                               simulate_columns(model, 25), atol=1e-14)


def test_continuous_plant_is_the_zoh_sampled_system():
    plant = systems.TransferFunction([4.0], [1.0, 2.0, 4.0])
    period, n_samples = 0.05, 40
    matrix = lifted.plant_lifted_matrix(plant, n_samples, period)
    inputs = RNG.standard_normal(n_samples)
    time = np.arange(n_samples) * period
    # lsim with a held (piecewise constant) input is the exact sampled-data response
    _, expected, _ = scipy.signal.lsim((plant.num, plant.den), inputs, time, interp=False)
    np.testing.assert_allclose(matrix @ inputs, expected, atol=1e-10)


def test_plant_from_impulse_response_and_from_matrix():
    impulse = np.array([0.0, 1.0, 0.5, 0.25])
    matrix = lifted.plant_lifted_matrix(impulse, 6, 0.01)
    np.testing.assert_allclose(matrix[:, 0], np.r_[impulse, 0, 0])
    assert np.all(np.triu(matrix) == 0)
    np.testing.assert_array_equal(lifted.plant_lifted_matrix(matrix, 6, 0.01), matrix)
    with pytest.raises(ILCInputError, match="6 x 6"):
        lifted.plant_lifted_matrix(np.eye(5), 6, 0.01)


def test_trial_map_is_memory_minus_learning_times_plant():
    beta, alpha = filters.wcam(1, 2), filters.Gain(0.25)
    plant = systems.DiscreteTransferFunction([0.0, 0.5], [1.0, -0.5], 0.01)
    expected = beta.lifted_matrix(20, 0.01) - 0.25 * lifted.plant_lifted_matrix(plant, 20, 0.01)
    np.testing.assert_allclose(lifted.trial_map(beta, alpha, plant, 20, 0.01), expected)


def test_spectral_radius_and_norm_against_numpy():
    full = RNG.standard_normal((30, 30)) / 10
    assert lifted.spectral_radius(full) == pytest.approx(np.max(np.abs(np.linalg.eigvals(full))))
    lower = np.tril(full)
    assert lifted.triangular_structure(lower) == "lower"
    assert lifted.spectral_radius(lower) == pytest.approx(np.max(np.abs(np.linalg.eigvals(lower))))
    assert lifted.max_singular_value(full) == pytest.approx(np.linalg.norm(full, 2))
    large = RNG.standard_normal((700, 700))  # above the dense limit: ARPACK
    assert lifted.max_singular_value(large) == pytest.approx(np.linalg.norm(large, 2), rel=1e-8)


def test_triangular_shortcut_is_exact_where_dense_eigenvalues_are_not():
    """A non-normal triangular Toeplitz map: eigenvalues all 0.5. Hidden by an orthogonal
    change of basis, the same spectrum comes back from LAPACK spread on a circle far from 0.5
    (roundoff on a Jordan-like block is amplified enormously)."""
    n_samples = 120
    matrix = 0.5 * np.eye(n_samples) + 2.0 * np.eye(n_samples, k=-1)
    assert lifted.spectral_radius(matrix) == 0.5
    rotation, _ = np.linalg.qr(RNG.standard_normal((n_samples, n_samples)))
    assert np.max(np.abs(np.linalg.eigvals(rotation @ matrix @ rotation.T))) > 1.0


def test_frequency_and_finite_trial_tests_disagree_transient_growth():
    """The classic lower-triangular example: T = 0.5 I + S (S the one-sample shift), i.e.
    learning gain 1 on a plant with impulse response [0.5, -1]. Spectral radius 0.5: the
    iteration converges. But |T(e^jw)| = |0.5 + e^-jw| reaches 1.5 and sigma_max > 1: the
    error grows enormously for many trials before it decays."""
    period, n_samples = 0.01, 20
    plant = systems.FIRFilter([0.5, -1.0], period)
    matrix = lifted.trial_map(1.0, 1.0, plant, n_samples, period)
    np.testing.assert_allclose(matrix, 0.5 * np.eye(n_samples) + np.eye(n_samples, k=-1))
    analysis = lifted.analyse(matrix)
    assert analysis["structure"] == "lower"
    assert analysis["spectral_radius"] == 0.5
    assert analysis["max_singular_value"] > 1.4
    freqs = np.linspace(0, 50, 101)
    assert certificate.contraction(1.0, 1.0, plant, freqs, period).max() == pytest.approx(1.5)
    norms = []
    error = np.ones(n_samples)
    for _ in range(300):
        error = matrix @ error
        norms.append(np.linalg.norm(error))
    assert max(norms) > 1e4 * np.sqrt(n_samples)
    assert norms[-1] < 1e-10
    cert = certificate.certify_filters("joint", 1.0, 1.0, plant, period, freqs, n_samples)[0]
    assert cert.verdict == "may_diverge"
    assert "converges in theory" in cert.summary


@pytest.mark.parametrize("call, message", [
    (lambda: lifted.spectral_radius(np.ones((2, 3))), "square"),
    (lambda: lifted.max_singular_value(np.full((2, 2), np.nan)), "NaN"),
    (lambda: lifted.plant_lifted_matrix(systems.FIRFilter([1.0], 0.02), 5, 0.01), "sample"),
    (lambda: lifted.plant_lifted_matrix([1.0, np.inf], 5, 0.01), "NaN"),
    (lambda: lifted.toeplitz_from_impulse([1.0], 0), "n_samples"),
])
def test_bad_input_is_refused_with_a_named_problem(call, message):
    with pytest.raises(ILCInputError, match=message):
        call()
