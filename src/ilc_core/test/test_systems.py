"""systems: transfer functions against scipy.signal and closed forms."""

import numpy as np
import pytest
import scipy.signal

from ilc_core import systems
from ilc_core.trial import ILCInputError

FREQS = np.linspace(0.0, 40.0, 81)


def test_continuous_response_matches_scipy_freqs_and_lead_is_a_pure_phase():
    tf = systems.TransferFunction([2.0, 3.0], [1.0, 4.0, 5.0], lead=0.01)
    _, expected = scipy.signal.freqs([2.0, 3.0], [1.0, 4.0, 5.0], worN=2 * np.pi * FREQS)
    np.testing.assert_allclose(tf.frequency_response(FREQS),
                               expected * np.exp(2j * np.pi * FREQS * 0.01))
    assert tf.dc_gain() == pytest.approx(0.6)


def test_arithmetic_responses_combine_like_the_operators():
    a = systems.TransferFunction([1.0], [0.1, 1.0])
    b = systems.TransferFunction([1.0, 2.0], [1.0, 3.0, 2.0])
    ra, rb = a.frequency_response(FREQS), b.frequency_response(FREQS)
    np.testing.assert_allclose((a * b).frequency_response(FREQS), ra * rb)
    np.testing.assert_allclose((a + b).frequency_response(FREQS), ra + rb)
    np.testing.assert_allclose((a - b).frequency_response(FREQS), ra - rb)
    np.testing.assert_allclose((-a).frequency_response(FREQS), -ra)
    np.testing.assert_allclose((a / b).frequency_response(FREQS), ra / rb)
    np.testing.assert_allclose((1 - 0.5 * a).frequency_response(FREQS), 1 - 0.5 * ra)
    np.testing.assert_allclose(a.inverse().frequency_response(FREQS), 1 / ra)
    delayed = systems.TransferFunction([1.0], [1.0, 1.0], lead=-0.002)
    np.testing.assert_allclose((a * delayed).frequency_response(FREQS),
                               ra * delayed.frequency_response(FREQS))
    with pytest.raises(ILCInputError, match="different leads"):
        a + delayed


def test_first_order_lag_closed_form():
    beta = systems.TransferFunction([1.0], [0.008, 1.0])
    cutoff = 1 / (2 * np.pi * 0.008)
    assert abs(beta.frequency_response([cutoff])[0]) == pytest.approx(1 / np.sqrt(2))
    assert np.angle(beta.frequency_response([cutoff])[0]) == pytest.approx(-np.pi / 4)


def test_discretize_matches_cont2discrete_and_zoh_step_is_exact():
    tf = systems.TransferFunction([5.0], [1.0, 5.0])
    period = 0.01
    for method in ("bilinear", "zoh"):
        discrete = tf.discretize(period, method)
        num, den, _ = scipy.signal.cont2discrete(([5.0], [1.0, 5.0]), period, method=method)
        np.testing.assert_allclose(discrete.num, np.ravel(num))
        np.testing.assert_allclose(discrete.den, den)
    zoh = tf.discretize(period, "zoh")
    step = scipy.signal.lfilter(zoh.num, zoh.den, np.ones(50))
    exact = 1 - np.exp(-5.0 * period * np.arange(50))  # sampled step response of 5/(s+5)
    np.testing.assert_allclose(step, exact, atol=1e-12)


def test_discretize_turns_whole_sample_lead_into_shift_and_refuses_fractions():
    tf = systems.TransferFunction([1.0], [0.1, 1.0], lead=0.015)
    assert tf.discretize(0.0025).shift == 6
    assert systems.TransferFunction([1.0], [1.0, 1.0], lead=-0.02).discretize(0.01).shift == -2
    with pytest.raises(ILCInputError, match="not a whole number of samples"):
        tf.discretize(0.004)
    with pytest.raises(ILCInputError, match="improper"):
        systems.TransferFunction([1.0, 0.0], [1.0]).discretize(0.01)


def test_discrete_response_matches_freqz_with_shift():
    dtf = systems.DiscreteTransferFunction([0.0, 1.0], [333.3, -1173.4, 1596.2, -991.8, 236.7],
                                           0.01, shift=2)
    _, expected = scipy.signal.freqz([0.0, 1.0], [333.3, -1173.4, 1596.2, -991.8, 236.7],
                                     worN=FREQS, fs=100.0)
    np.testing.assert_allclose(dtf.frequency_response(FREQS),
                               expected * np.exp(2j * np.pi * FREQS * 0.02))
    # inverse moves the z^-1 of the numerator into the shift
    inverse = systems.DiscreteTransferFunction([0.0, 1.0], [2.0, -1.0], 0.01).inverse()
    assert inverse.shift == 1
    np.testing.assert_allclose(inverse.frequency_response(FREQS)
                               * systems.DiscreteTransferFunction(
                                   [0.0, 1.0], [2.0, -1.0], 0.01).frequency_response(FREQS), 1.0)


def test_fir_response_and_convolution():
    fir = systems.FIRFilter([0.25, 0.5, 0.25], 0.01, origin=1)
    omega_t = 2 * np.pi * FREQS * 0.01
    np.testing.assert_allclose(fir.frequency_response(FREQS), 0.5 + 0.5 * np.cos(omega_t),
                               atol=1e-14)
    causal = systems.FIRFilter([1.0, -1.0], 0.01, origin=0)
    _, expected = scipy.signal.freqz([1.0, -1.0], [1.0], worN=FREQS, fs=100.0)
    np.testing.assert_allclose(causal.frequency_response(FREQS), expected)
    product = fir * causal
    assert product.origin == 1 and product.taps.size == 4
    np.testing.assert_allclose(product.frequency_response(FREQS),
                               fir.frequency_response(FREQS) * expected)
    with pytest.raises(ILCInputError, match="convolve"):
        fir * systems.FIRFilter([1.0], 0.02)


def test_pd_closed_loop_is_eq16():
    joint = systems.pd_closed_loop(82.5, 130.0, 22.7 * 45.7, 20.4 * 45.7)
    s = 2j * np.pi * FREQS
    kp, kd = 22.7 * 45.7, 20.4 * 45.7
    np.testing.assert_allclose(joint.frequency_response(FREQS),
                               (kd * s + kp) / (82.5 * s ** 2 + (130 + kd) * s + kp))
    assert joint.dc_gain() == pytest.approx(1.0)
    with pytest.raises(ILCInputError, match="inertia"):
        systems.pd_closed_loop(0.0, 1.0, 1.0, 1.0)


def test_frequency_response_helper_accepts_everything_with_a_response():
    np.testing.assert_allclose(systems.frequency_response(0.25, FREQS), 0.25)
    evaluated = np.exp(1j * FREQS)
    np.testing.assert_allclose(systems.frequency_response(evaluated, FREQS), evaluated)
    fir = systems.FIRFilter([1.0], 0.01)
    np.testing.assert_allclose(systems.frequency_response(fir, FREQS, 0.01), 1.0)
    with pytest.raises(ILCInputError, match="one value per frequency"):
        systems.frequency_response(np.ones(3), FREQS)
    with pytest.raises(ILCInputError, match="TransferFunction"):
        systems.frequency_response(([1.0], [1.0, 1.0]), [0.0, 1.0])
    with pytest.raises(ILCInputError, match="sample_period"):
        systems.frequency_response(fir, FREQS, 0.02)


@pytest.mark.parametrize("call, message", [
    (lambda: systems.TransferFunction([1.0], [np.nan]), "den"),
    (lambda: systems.TransferFunction([1.0], [0.0]), "zero"),
    (lambda: systems.DiscreteTransferFunction([1.0], [0.0, 1.0], 0.01), "a0"),
    (lambda: systems.DiscreteTransferFunction([1.0], [1.0], -0.01), "sample_period"),
    (lambda: systems.DiscreteTransferFunction([1.0], [1.0], 0.01, shift=0.5), "shift"),
    (lambda: systems.FIRFilter([], 0.01), "taps"),
    (lambda: systems.FIRFilter([1.0], 0.0), "sample_period"),
    (lambda: systems.TransferFunction([1.0], [1.0, 1.0]).frequency_response([-1.0]), ">= 0"),
    (lambda: systems.TransferFunction([1.0], [1.0, 1.0]).frequency_response([[1.0]]), "1-D"),
    (lambda: systems.TransferFunction([1.0], [1.0, 1.0]).discretize(float("nan")),
     "sample_period"),
])
def test_bad_input_is_refused_with_a_named_problem(call, message):
    with pytest.raises(ILCInputError, match=message):
        call()
