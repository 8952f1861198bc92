"""Identification from trials: ARX fits in Kavli's form recover each Table 1 servo; the H1
estimate from two trials of the 1989 arm with different memories recovers w(jω) within its stated
error where the trials excite it; what cannot be identified is refused with the reason."""

import numpy as np
import pytest
import scipy.signal

from ilc_core import systems
from ilc_core.identification import estimate_frequency_response, fit_arx, select_arx_order
from ilc_core.models.kavli_servo import KAVLI_AR4, KavliServo
from ilc_core.scenario import load_scenario
from ilc_core.simulation import simulate_trial
from ilc_core.trial import ILCInputError, Memory
from ilc_test_support import PARAMS

KAVLI_PERIOD = 0.01  # 100 Hz, Kavli's sampling


def servo_data(position, n_samples=3000, noise=2.5e-4, seed=0):
    """A random-input experiment on a Table 1 servo (resolver units; output RMS about 2.5), with
    white equation noise, the disturbance the ARX form assumes: A(q) y = B(q) u + e. (Noise on the
    output instead biases least squares: with poles this near 1, |A| is 13 at Nyquist.)"""
    rng = np.random.default_rng(seed)
    servo = KavliServo(position)
    reference = rng.standard_normal(n_samples) * 10.0
    disturbance = scipy.signal.lfilter([1.0], servo.denominator / servo.denominator[0],
                                       noise * rng.standard_normal(n_samples))
    return servo, reference, servo.respond(reference, rest_position=0.0) + disturbance


@pytest.mark.parametrize("position", sorted(KAVLI_AR4))
def test_an_arx4_fit_returns_each_table_1_servo_within_one_percent_up_to_10_hz(position):
    servo, reference, measured = servo_data(position)
    model = fit_arx(reference, measured, KAVLI_PERIOD, na=4, nb=1, delay=1)
    frequencies = np.linspace(0.0, 10.0, 201)
    truth = servo.frequency_response(frequencies)
    assert np.max(np.abs(model.frequency_response(frequencies) - truth) / np.abs(truth)) < 0.01
    exact = fit_arx(reference, servo.respond(reference, rest_position=0.0), KAVLI_PERIOD, na=4,
                    nb=1, delay=1)
    # noise-free: the printed coefficients, normalised by a0 as the ARX form writes them
    np.testing.assert_allclose(exact.a, np.asarray(KAVLI_AR4[position]) / KAVLI_AR4[position][0],
                               rtol=1e-8)


def test_the_order_the_information_criterion_picks_holds_the_four_poles_and_fits_within_1_pct():
    servo, reference, measured = servo_data("centred")
    model = select_arx_order(reference, measured, KAVLI_PERIOD, na_range=range(1, 7),
                             nb_range=range(1, 4))
    assert model.orders[0] >= 4  # a lower order cannot hold the four poles
    frequencies = np.linspace(0.0, 10.0, 101)
    truth = servo.frequency_response(frequencies)
    assert np.max(np.abs(model.frequency_response(frequencies) - truth) / np.abs(truth)) < 0.01


def multisine(n_samples, period, lines_hz, seed):
    """Random-phase multisine with the given lines, unit RMS."""
    phases = np.random.default_rng(seed).uniform(0.0, 2.0 * np.pi, lines_hz.size)
    time = np.arange(n_samples) * period
    return np.cos(2.0 * np.pi * lines_hz[None, :] * time[:, None]
                  + phases[None, :]).sum(axis=1) / np.sqrt(lines_hz.size / 2)


def test_two_trials_of_the_1989_arm_recover_w_within_the_stated_error_where_they_excite_it():
    """w: the response of -u' to the memory v (eq. 16 closed loop). The reference and the repeating
    part cancel in the differences; each trial's own noise does not. The excitation is periodic in
    the 2 s segments (lines every 0.5 Hz up to 20 Hz), so a rectangular window has no leakage
    at its lines once the loop's transient has passed."""
    plant = load_scenario([PARAMS / "deluca_paesano_ulivi_1989.yaml"]).plant
    n, period = plant.reference.n_samples, plant.sample_period
    segment = int(round(2.0 / period))
    lines = np.arange(0.5, 20.0 + 1e-9, 0.5)
    excitation = np.column_stack([5.0 * multisine(n, period, lines, seed) for seed in (1, 2)])
    played = [np.zeros((n, 2)), excitation]
    trials = [simulate_trial(plant.loop, plant.reference, Memory(plant.joint_names, period, v),
                             seed=k + 1) for k, v in enumerate(played)]
    for j, joint in enumerate(plant.joint_names):
        estimate = estimate_frequency_response(played[1][:, j] - played[0][:, j],
                                               -(trials[1].feedback_effort[:, j]
                                                 - trials[0].feedback_effort[:, j]),
                                               period, segment_length=segment, window="boxcar")
        excited = np.isin(np.round(estimate.frequencies, 9), np.round(lines, 9))
        assert excited.sum() == lines.size and np.all(estimate.informed(0.95)[excited])
        # The loop as sampled: the certificate's continuous model and the zero-order hold's half
        # sample of delay (1.4 degrees at 20 Hz, which the estimate resolves: 2.5 % error
        # without it).
        nominal = plant.certificate_models[joint]["nominal"]
        truth = systems.TransferFunction(nominal.num, nominal.den,
                                         lead=-period / 2).frequency_response(
                                             estimate.frequencies[excited])
        error = np.abs(estimate.response[excited] - truth) / np.abs(truth)
        # three standard errors, and 0.5 % for what the half-sample delay only approximates of the
        # hold and for the loop's transient from rest in the first segment (joint 3's 0.2-0.3 %)
        assert np.all(error < 3.0 * estimate.relative_error()[excited] + 0.005)
        beyond = estimate.frequencies > 100.0  # not excited: nothing but noise there
        assert np.median(estimate.coherence[beyond]) < 0.5


def test_what_cannot_be_identified_is_refused_with_the_reason():
    servo, reference, measured = servo_data("centred", n_samples=200)
    with pytest.raises(ILCInputError, match="never changes"):
        fit_arx(np.zeros(200), measured, KAVLI_PERIOD, na=4, nb=1)
    with pytest.raises(ILCInputError, match="never changes"):
        estimate_frequency_response(np.ones(200), measured, KAVLI_PERIOD)
    with pytest.raises(ILCInputError, match="usable samples"):
        fit_arx(reference[:30], measured[:30], KAVLI_PERIOD, na=4, nb=1)
    with pytest.raises(ILCInputError, match="equally long"):
        fit_arx(reference, measured[:-1], KAVLI_PERIOD, na=4, nb=1)
    with pytest.raises(ILCInputError, match="NaN"):
        estimate_frequency_response(reference, np.r_[measured[:-1], np.nan], KAVLI_PERIOD)
    with pytest.raises(ILCInputError, match="segment length"):
        estimate_frequency_response(reference, measured, KAVLI_PERIOD, segment_length=500)
