"""The matrix-free lifted trial map against the dense one: every filter's and plant's forward and
transpose, the paper scenarios' spectral radius and sigma_max to 1e-6, the full-length trials."""

import pathlib

import numpy as np
import pytest
import scipy.linalg

from ilc_core import filters, lifted, lifted_operator, spectral_norm, systems
from ilc_core.laws import ModelInverse
from ilc_core.scenario import load_scenario
from ilc_core.scenario.analysis import analyze

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
PERIOD, N = 0.01, 57
RNG = np.random.default_rng(7)
LOW_PASS = systems.TransferFunction([1.0], [0.05, 1.0])

FILTERS = {
    "gain": filters.Gain(0.3),
    "wcam twice": filters.wcam(1, 2),
    "centred FIR": filters.FIR(RNG.standard_normal(7), origin=3),
    "causal FIR": filters.FIR(RNG.standard_normal(5), origin=0),
    "causal FIR, zero padding": filters.FIR(RNG.standard_normal(5), origin=0, padding="zero"),
    "FIR, reflect": filters.FIR(RNG.standard_normal(7), origin=2, padding="reflect"),
    "FIR, reflect_odd": filters.FIR(RNG.standard_normal(7), origin=4, padding="reflect_odd"),
    "FIR, periodic": filters.FIR(RNG.standard_normal(7), origin=1, padding="periodic"),
    "FIR, end hold": filters.FIR(RNG.standard_normal(6), origin=2, end="hold"),
    "time lead": filters.time_lead(0.03),
    "delay": filters.time_lead(-0.02),
    "causal IIR, held start": filters.CausalIIR(LOW_PASS),
    "causal IIR, from zero": filters.CausalIIR(LOW_PASS, initial="zero"),
    "zero-phase IIR": filters.ZeroPhaseIIR(LOW_PASS),
    "zero-phase IIR, reflect_odd": filters.ZeroPhaseIIR(
        systems.TransferFunction([1.0], [0.2, 0.3, 1.0]), padding="reflect_odd"),
    "zero-phase IIR, zero padding": filters.ZeroPhaseIIR(LOW_PASS, padding="zero", pad_length=10),
    "derivative": filters.Derivative(),
    "integral": filters.CumulativeIntegral(),
    "cascade": filters.Cascade(filters.CausalIIR(LOW_PASS), filters.time_lead(0.02)),
    "sum": filters.wcam(1, 1) + filters.Gain(0.5),
}
PLANTS = {
    "discrete, anticausal shift": systems.DiscreteTransferFunction([0.2, 0.1], [1.0, -0.7], PERIOD,
                                                                   shift=2),
    "discrete, delayed": systems.DiscreteTransferFunction([0.2, 0.1], [1.0, -0.7], PERIOD,
                                                          shift=-3),
    "continuous (ZOH)": systems.TransferFunction([4.0], [1.0, 2.0, 4.0]),
    "FIR": systems.FIRFilter([0.5, -1.0], PERIOD),
    "impulse response": np.array([0.0, 1.0, 0.5, 0.25]),
    "lifted matrix": np.tril(RNG.standard_normal((N, N))),
}


@pytest.mark.parametrize("name", sorted(FILTERS))
def test_every_filter_applies_and_transposes_as_its_dense_lifted_matrix(name):
    item = FILTERS[name]
    operator = lifted_operator.filter_operator(item, N, PERIOD)
    dense = item.lifted_matrix(N, PERIOD)
    np.testing.assert_allclose(operator.forward(np.eye(N)), dense, atol=1e-13)
    np.testing.assert_allclose(operator.transpose(np.eye(N)), dense.T, atol=1e-12)
    assert operator.lower_triangular == (lifted.triangular_structure(dense) == "lower"
                                         and name != "gain") or name == "gain"
    if operator.lower_triangular:
        np.testing.assert_allclose(operator.diagonal(), np.diag(dense), atol=1e-14)


@pytest.mark.parametrize("name", sorted(PLANTS))
def test_every_plant_form_applies_and_transposes_as_its_dense_lifted_matrix(name):
    plant = PLANTS[name]
    operator = lifted_operator.plant_operator(plant, N, PERIOD)
    dense = lifted.plant_lifted_matrix(plant, N, PERIOD)
    np.testing.assert_allclose(operator.forward(np.eye(N)), dense, atol=1e-13)
    np.testing.assert_allclose(operator.transpose(np.eye(N)), dense.T, atol=1e-13)
    assert operator.lower_triangular == (lifted.triangular_structure(dense) == "lower")


def test_a_filter_it_does_not_know_transposes_through_its_dense_matrix_up_to_a_limit():
    inverse = ModelInverse(
        systems.TransferFunction([1.0], [0.05, 1.0]).discretize(PERIOD, "zoh")).inverse.shared
    operator = lifted_operator.filter_operator(inverse, N, PERIOD)
    np.testing.assert_allclose(operator.transpose(np.eye(N)), inverse.lifted_matrix(N, PERIOD).T,
                               atol=1e-12)
    with pytest.raises(lifted_operator.LiftedUnavailable, match="no matrix-free transpose"):
        lifted_operator.filter_operator(inverse, lifted_operator.DENSE_FALLBACK_SAMPLES + 1,
                                        PERIOD)


def test_spectral_norm_on_an_isolated_and_on_a_clustered_top():
    isolated = RNG.standard_normal((300, 300))
    estimate = spectral_norm.largest_singular_value(lambda x: isolated @ x,
                                                    lambda y: isolated.T @ y, 300)
    assert estimate.converged and estimate.value == pytest.approx(np.linalg.norm(isolated, 2),
                                                                  rel=1e-9)
    # a lower-triangular Toeplitz matrix: its top singular values cluster near its symbol's peak
    toeplitz = scipy.linalg.toeplitz(np.r_[1.0, -0.25 * 0.9 ** np.arange(799)], np.zeros(800))
    estimate = spectral_norm.largest_singular_value(lambda x: toeplitz @ x,
                                                    lambda y: toeplitz.T @ y, 800)
    assert estimate.value == pytest.approx(np.linalg.norm(toeplitz, 2), rel=1e-6)


def paper_cases(max_samples):
    """(label, memory filter, learning filter, plant, sample period, n_samples) of every paper
    scenario's model set (the 1989 variants with a 30 Hz mode: its mode entries), trials cut to
    ``max_samples``."""
    cases = ((["deluca_paesano_ulivi_1989.yaml"], (), ""),
             (["deluca_paesano_ulivi_1989.yaml", "variants/deluca_1989_beta_one.yaml"], (), ""),
             (["deluca_paesano_ulivi_1989.yaml", "variants/deluca_1989_compliant_30hz.yaml"], (),
              "mode"),
             (["kavli_1992.yaml"], (), ""),
             (["kavli_1992.yaml", "variants/kavli_1992_6hz.yaml",
               "variants/kavli_1992_unmodelled_delay.yaml"], (), ""),
             (["kavli_1992.yaml"], ("law.learning_filter.inverse_model.end=pad",), ""),
             (["deluca_ulivi_1992.yaml"], (), ""))
    for files, overrides, only in cases:
        setup = load_scenario([PARAMS / name for name in files], overrides)
        for joint, models in setup.plant.certificate_models.items():
            terms = setup.law.contraction_terms(joint)
            for model_name, model in models.items():
                if only in model_name:
                    yield (f"{files[-1]} {joint} {model_name}", terms.memory_filter,
                           terms.learning_filter, model, setup.plant.sample_period,
                           min(setup.plant.reference.n_samples, max_samples))


def eigenvalue_sensitivity(matrix) -> float:
    """How far the dense spectral radius moves when the matrix is perturbed by 1e-13 of its norm:
    the spectral radius of a strongly non-normal map is not defined more closely than that."""
    if lifted.triangular_structure(matrix) != "full":
        return 0.0  # exact from the diagonal
    noise = np.random.default_rng(0).standard_normal(matrix.shape)
    noise *= 1e-13 * np.linalg.norm(matrix, 2) / np.linalg.norm(noise, 2)
    return abs(lifted.spectral_radius(matrix + noise) - lifted.spectral_radius(matrix))


def dense_sigma_max(matrix) -> float:
    """The largest singular value from the top eigenvalue of the Gram matrix (exact to rounding
    for the largest value; a full SVD at N = 2,500 costs 4x as much)."""
    n = matrix.shape[0]
    return float(np.sqrt(scipy.linalg.eigvalsh(matrix.T @ matrix,
                                               subset_by_index=[n - 1, n - 1])[0]))


def check_against_dense(label, memory, learning, plant, period, n_samples):
    short = min(n_samples, 200)  # the operator is the dense trial map (lifted.trial_map) ...
    np.testing.assert_allclose(
        lifted_operator.trial_map_operator(memory, learning, plant, short,
                                           period).forward(np.eye(short)),
        lifted.trial_map(memory, learning, plant, short, period), rtol=1e-10, atol=1e-12,
        err_msg=label)
    operator = lifted_operator.trial_map_operator(memory, learning, plant, n_samples, period)
    dense = operator.forward(np.eye(n_samples))  # ... and its columns are the dense matrix
    figures = lifted_operator.lifted_figures(operator, dense_eigenvalue_limit=0)
    assert figures.max_singular_value == pytest.approx(dense_sigma_max(dense), rel=1e-6), label
    tolerance = max(1e-6, 100 * eigenvalue_sensitivity(dense))
    assert figures.spectral_radius == pytest.approx(lifted.spectral_radius(dense),
                                                    abs=tolerance), label
    assert figures.structure == ("lower_triangular" if lifted.triangular_structure(dense)
                                 == "lower" else "full")


@pytest.mark.slow
def test_matrix_free_figures_match_the_dense_ones_on_every_paper_scenario():
    """Every model of every paper scenario, the 9 s 1989 trial cut to 1,200 samples (the dense
    reference costs O(N^3): ~3-16 s per model at 2,500 on a busy two-core machine)."""
    for case in paper_cases(1200):
        check_against_dense(*case)


@pytest.mark.slow
def test_matrix_free_figures_match_the_dense_ones_at_2500_samples():
    """The 1989 map with beta (an isolated top singular value) and with beta = 1 (a Toeplitz map:
    its top singular values cluster, the hard case for Lanczos), at 2,500 samples."""
    for label, *case in paper_cases(2500):
        if label.endswith("joint2 nominal") and "1989" in label:
            check_against_dense(label, *case)


def test_the_ill_conditioned_kavli_radius_is_said_to_be_so():
    """Kavli's extended arm: eigenvalue condition numbers ~7e11, so no algorithm in double
    precision pins its spectral radius to 1e-6 (a 1e-13 perturbation moves it by more)."""
    setup = load_scenario([PARAMS / "kavli_1992.yaml"])
    terms = setup.law.contraction_terms("axis1")
    dense = lifted.trial_map(terms.memory_filter, terms.learning_filter,
                             setup.plant.certificate_models["axis1"]["extended"], 301, 0.01)
    assert eigenvalue_sensitivity(dense) > 1e-6


def test_the_full_1989_trial_gets_both_lifted_figures():
    analysis = analyze(load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"]))
    for entry in analysis.entries:
        assert entry.n_samples == 22501 and entry.lifted.structure == "lower_triangular"
        assert entry.lifted.spectral_radius_method == "diagonal (exact)"
        # beta holds the trial's first sample as its past: the memory's sample 0 is kept, never
        # learned (rho = 1 exactly), and it feeds beta's 8 ms transient (sigma_max ~3.34)
        assert entry.lifted_spectral_radius == pytest.approx(1.0, abs=1e-12)
        assert 3.3 < entry.lifted_max_singular_value < 3.4


@pytest.mark.slow
def test_a_seven_joint_ten_thousand_sample_trial_gets_both_lifted_figures():
    analysis = analyze(load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml",
                                      PARAMS / "variants/deluca_1989_seven_joints_1khz.yaml"]))
    assert len(analysis.entries) == 7
    assert all(entry.n_samples == 10001 and entry.lifted_max_singular_value is not None
               for entry in analysis.entries)
    skipped = analyze(load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"]), lifted=False)
    assert (all(entry.lifted is None for entry in skipped.entries)
            and "not asked for" in skipped.lifted_note)
    off = analyze(load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                                ["certificate.max_lifted_samples=0"]))
    assert all(entry.lifted is None for entry in off.entries) and "off" in off.lifted_note


def test_a_symmetric_map_gets_its_radius_from_sigma_max_and_it_is_the_dense_radius():
    """Norm-optimal on its own model: T = I - q G (G^T q G + R)^{-1} G^T is symmetric, so rho is
    sigma_max (ARPACK on its eigenvalues, crowded near 1, took minutes at 22,501 samples); a
    non-symmetric map (a running sum) is not taken for one."""
    setup = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"],
                          ["law.type=norm_optimal", "law.model=nominal"])
    terms = setup.law.contraction_terms("joint2")
    model = setup.plant.certificate_models["joint2"]["nominal"]
    operator = lifted_operator.trial_map_operator(terms.memory_filter, terms.learning_filter,
                                                  model, 1500, setup.plant.sample_period)
    figures = lifted_operator.lifted_figures(operator)
    assert figures.structure == "full" and figures.spectral_radius_method.startswith("sigma_max")
    dense = operator.forward(np.eye(1500))
    np.testing.assert_allclose(dense, dense.T, atol=1e-9)
    assert figures.spectral_radius == pytest.approx(lifted.spectral_radius(dense), abs=1e-6)
    skewed = lifted_operator.TrialOperator(1500, lambda x: np.cumsum(x) * 0.5,
                                           lambda x: np.cumsum(x[::-1])[::-1] * 0.5, False, None)
    assert not lifted_operator.is_symmetric(skewed)
