"""OhBienSuh: RLS in the iteration domain against batch least squares; Example 1 of the paper."""

import numpy as np
import pytest

from ilc_core.laws import OhBienSuh
from ilc_core.trial import ILCInputError, Memory, TrialData

RNG = np.random.default_rng(11)


def example_1_simulation(inputs, period):
    """Oh-Bien-Suh eq. (19) from x(0) = 0, input linearly interpolated between samples, RK4."""
    time = np.arange(inputs.size) * period

    def rate(t, state):
        drive = np.interp(t, time, inputs)
        return np.array([state[1], -(2 + 5 * t) * state[0] - (3 + 2 * t) * state[1] + drive])

    states = [np.zeros(2)]
    step = period / 4
    for sample in range(inputs.size - 1):
        state = states[-1]
        for sub in range(4):
            t = time[sample] + sub * step
            k1 = rate(t, state)
            k2 = rate(t + step / 2, state + step / 2 * k1)
            k3 = rate(t + step / 2, state + step / 2 * k2)
            k4 = rate(t + step, state + step * k3)
            state = state + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(state)
    states = np.array(states)
    acceleration = np.array([rate(t, s)[1] for t, s in zip(time, states)])
    return states[:, 0], states[:, 1], acceleration


def example_1_trial(inputs, period, trial_index):
    time = np.arange(inputs.size) * period
    position, velocity, acceleration = example_1_simulation(inputs, period)
    return TrialData(("x",), period, time ** 3 * (4 - 3 * time), position, inputs,
                     velocity=velocity, reference_velocity=12 * time ** 2 * (1 - time),
                     reference_acceleration=24 * time - 36 * time ** 2, acceleration=acceleration,
                     trial_index=trial_index)


def test_example_1_reaches_the_tolerance_in_five_iterations():
    period, n_samples = 0.01, 101
    # eq. (21)-(22)
    law = OhBienSuh([[0, 1], [0, 0]], [[0], [0.5]], initial_covariance=1e4, forgetting=1.0)
    memory = Memory.zeros(("x",), period, n_samples)
    state_errors = []
    for trial_index in range(7):
        trial = example_1_trial(memory.values[:, 0], period, trial_index)
        error = np.c_[trial.error, trial.reference_velocity - trial.velocity]
        state_errors.append(np.max(np.abs(error)))
        memory = law.update(trial, memory).memory
    assert state_errors[0] == pytest.approx(1.7777, abs=1e-3)  # free response to u = 0: x = 0
    assert state_errors[4] > 0.005 > state_errors[5]  # within eps* = 0.005 after five updates
    assert state_errors[6] < 0.001


def synthetic_trial(a_true, b_true, offset, n_samples, period, trial_index):
    """Data that satisfy xdot = A(t) x + B u + c exactly at every sample (random x, u); the
    first row of A must be [0 1] (and of B, c zero) since x = [q; qdot]."""
    position, velocity, inputs = (RNG.standard_normal((n_samples, 1)) for _ in range(3))
    state = np.hstack([position, velocity])
    rate = np.einsum("tij,tj->ti", a_true, state) + b_true[:, :, 0] * inputs + offset
    trial = TrialData(("j",), period, np.zeros((n_samples, 1)), position, inputs,
                      velocity=velocity, reference_velocity=np.zeros((n_samples, 1)),
                      reference_acceleration=np.zeros((n_samples, 1)), acceleration=rate[:, 1:],
                      trial_index=trial_index)
    return trial, np.hstack([state, inputs]), rate


@pytest.mark.parametrize("form", ["paper", "exponential"])
def test_recursion_equals_weighted_batch_least_squares(form):
    n_samples, period, weight, prior = 6, 0.01, 0.8, 50.0
    a_true = RNG.standard_normal((n_samples, 2, 2))
    b_true = RNG.standard_normal((n_samples, 2, 1))
    a_true[:, 0], b_true[:, 0] = [0.0, 1.0], 0.0
    a0, b0 = np.zeros((2, 2)), np.array([[0.0], [1.0]])
    law = OhBienSuh(a0, b0, initial_covariance=prior, forgetting=weight, forgetting_form=form)
    regressors, targets = [], []
    for trial_index in range(4):
        trial, psi, rate = synthetic_trial(a_true, b_true, 0.0, n_samples, period, trial_index)
        law.update(trial, Memory(("j",), period, trial.feedforward, injection="effort"))
        regressors.append(psi)
        targets.append(rate)
    theta0 = np.hstack([a0, b0])
    k_total = len(regressors)
    for sample in range(n_samples):
        # paper form: sum_k alpha psi psi^T; exponential: alpha^(K-k) on old data and prior
        if form == "paper":
            weights, prior_weight = [weight] * k_total, 1.0
        else:
            weights, prior_weight = ([weight ** (k_total - 1 - k) for k in range(k_total)],
                                     weight ** k_total)
        information = prior_weight * np.eye(3) / prior
        moment = prior_weight * theta0 / prior
        for w_k, psi, rate in zip(weights, regressors, targets):
            information = information + w_k * np.outer(psi[sample], psi[sample])
            moment = moment + w_k * np.outer(rate[sample], psi[sample])
        batch = np.linalg.solve(information, moment.T).T
        np.testing.assert_allclose(law.theta[sample], batch, rtol=1e-8, atol=1e-10)


def test_an_offset_needs_differences_or_an_affine_term():
    """Linearised nonlinear plant: xdot = A x + B u + c(t). The paper's absolute regression has no
    intercept and stays biased; 'difference' and 'affine' recover A and B."""
    n_samples, period = 5, 0.01
    a_true = np.tile(np.array([[0.0, 1.0], [-4.0, -2.0]]), (n_samples, 1, 1))
    b_true = np.tile(np.array([[0.0], [2.0]]), (n_samples, 1, 1))
    offset = np.array([0.0, 9.81])
    errors = {}
    for regression in ("absolute", "difference", "affine"):
        law = OhBienSuh(np.zeros((2, 2)), [[0.0], [1.0]], initial_covariance=1e6,
                        regression=regression)
        for trial_index in range(8):
            trial, _, _ = synthetic_trial(a_true, b_true, offset, n_samples, period, trial_index)
            law.update(trial, Memory(("j",), period, trial.feedforward))
        a_estimate, b_estimate = law.estimates()
        errors[regression] = max(np.abs(a_estimate - a_true).max(),
                                 np.abs(b_estimate - b_true).max())
    assert errors["difference"] < 1e-3 and errors["affine"] < 1e-3
    assert errors["absolute"] > 0.1


def test_time_varying_initial_b_and_numerical_derivatives_are_reported():
    n_samples, period = 8, 0.01
    initial_b = np.zeros((n_samples, 2, 1))
    initial_b[:, 1, 0] = np.linspace(1, 2, n_samples)  # e.g. D~^-1(theta^D(t)) of Example 2
    law = OhBienSuh(np.zeros((2, 2)), initial_b)
    trial = TrialData(("j",), period, np.linspace(0, 1, n_samples), np.zeros(n_samples),
                      np.zeros(n_samples), velocity=np.zeros(n_samples))
    result = law.update(trial, Memory.zeros(("j",), period, n_samples))
    assert (set(result.diagnostics["numerical_derivatives"])
            == {"acceleration", "reference_velocity", "reference_acceleration"})
    # zero state and input: nothing to estimate, so u_hat = B0^+ (edot - A0 e), A0 = 0
    edot = np.gradient(np.linspace(0, 1, n_samples), period)
    second = np.gradient(edot, period)
    np.testing.assert_allclose(result.memory.values[:, 0], second / initial_b[:, 1, 0], atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    (dict(initial_A=np.zeros((2, 3)), initial_B=np.zeros((2, 1))), "initial_A"),
    (dict(initial_A=np.zeros((2, 2)), initial_B=np.zeros((3, 1))), "initial_B"),
    (dict(initial_A=np.zeros((2, 2)), initial_B=np.zeros((2, 1)), forgetting=1.5), "forgetting"),
    (dict(initial_A=np.zeros((2, 2)), initial_B=np.zeros((2, 1)), regression="robust"),
     "regression"),
    (dict(initial_A=np.zeros((4, 4)), initial_B=np.zeros((4, 1))), "n = 2 m"),
])
def test_bad_configuration_is_refused(kwargs, message):
    with pytest.raises(ILCInputError, match=message):
        OhBienSuh(**kwargs)


def test_trial_that_does_not_fit_the_estimator_is_refused():
    law = OhBienSuh(np.zeros((2, 2)), [[0.0], [1.0]])
    trial = TrialData(("j",), 0.01, np.zeros(5), np.zeros(5), np.zeros(5), velocity=np.zeros(5))
    law.update(trial, Memory.zeros(("j",), 0.01, 5))
    longer = TrialData(("j",), 0.01, np.zeros(6), np.zeros(6), np.zeros(6), velocity=np.zeros(6))
    with pytest.raises(ILCInputError, match="5 samples"):
        law.update(longer, Memory.zeros(("j",), 0.01, 6))
    without_velocity = TrialData(("j",), 0.01, np.zeros(5), np.zeros(5), np.zeros(5))
    with pytest.raises(ILCInputError, match="velocity"):
        law.update(without_velocity, Memory.zeros(("j",), 0.01, 5))
    assert law.contraction_terms("j").learning_filter is None


def test_example_1_comparison_with_arimoto_d_type_on_velocity():
    """The paper's comparison: Arimoto's u_{k+1} = u_k + Gamma d/dt(x2^D - x2), output y = x2.
    Paper: max error 0.06 after ten iterations with Gamma = 1 (true B) and 0.21 with Gamma = 2
    (tuned for B~_0). Computed here: the ordering and the second figure are reproduced, the
    first is smaller (about 0.007)."""
    from ilc_core.laws import Arimoto
    period, n_samples = 0.01, 101
    final = {}
    for gamma in (1.0, 2.0):
        law = Arimoto(d_gain=gamma, output="velocity")
        memory = Memory.zeros(("x",), period, n_samples)
        for trial_index in range(11):
            trial = example_1_trial(memory.values[:, 0], period, trial_index)
            if trial_index == 10:
                final[gamma] = np.max(np.abs(trial.reference_velocity - trial.velocity))
            result = law.update(trial, memory)
            assert result.diagnostics["error_derivative"] == "recorded"
            memory = result.memory
    assert final[1.0] < 0.06 < final[2.0]
    assert final[2.0] == pytest.approx(0.21, abs=0.03)
