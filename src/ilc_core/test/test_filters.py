"""filters: apply, response and lifted matrix of every filter against independent computations."""

import numpy as np
import pytest
import scipy.signal

from ilc_core import filters, lifted, systems
from ilc_core.laws import InverseModel
from ilc_core.trial import ILCInputError

PERIOD = 0.01
RNG = np.random.default_rng(7)

# Kavli 1992 Table 2, b0 .. b13 (b26-n = bn), as printed.
KAVLI_TABLE_2 = np.array([-0.00026, -0.00080, -0.00101, 0.0, 0.00322, 0.00948, 0.01919, 0.03219,
                          0.04764, 0.06412, 0.07982, 0.09280, 0.10138, 0.10438])


def brute_force_fir(taps, origin, padding, signal):
    """Pad by hand, then numpy.convolve: y[n] = sum_i taps[i] u[n - (i - origin)]."""
    before, after = len(taps) - 1 - origin, origin
    padded = {"constant": np.r_[[signal[0]] * before, signal, [signal[-1]] * after],
              "zero": np.r_[np.zeros(before), signal, np.zeros(after)],
              "reflect": np.r_[signal[1:before + 1][::-1], signal, signal[-after - 1:-1][::-1]],
              "reflect_odd": np.r_[2 * signal[0] - signal[1:before + 1][::-1], signal,
                                   2 * signal[-1] - signal[-after - 1:-1][::-1]],
              "periodic": np.r_[signal[len(signal) - before:], signal, signal[:after]]}[padding]
    return np.convolve(padded, taps, mode="valid")


def all_filters(padding):
    return {
        "fir": filters.FIR([0.1, 0.2, 0.4, 0.2, 0.1, 0.05], origin=2, padding=padding),
        "sinc": filters.windowed_sinc_lowpass(5.0, 27, PERIOD, padding=padding),
        "wcam": filters.wcam(1, 4, padding=padding),
        "wcam2": filters.wcam(2, 1, weights=[1.0, 1.5, 0.5], padding=padding),
        "lead": filters.time_lead(0.03, padding=padding),
        "delay": filters.time_lead(-0.02, padding=padding),
        "fractional_lead": filters.time_lead(0.025, padding=padding, interpolation="linear"),
        "zero_phase_iir": filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.05, 1.0]),
                                               padding=padding),
        "cascade": filters.Cascade(filters.time_lead(0.02, padding=padding),
                                   filters.wcam(1, 2, padding=padding)),
        "sum": filters.Gain(0.5) + filters.time_lead(0.01, padding=padding),
        "fir_end_hold": filters.FIR([0.1, 0.2, 0.4, 0.2, 0.1, 0.05], origin=2, padding=padding,
                                    end="hold"),
    }


@pytest.mark.parametrize("padding", filters.PADDINGS)
def test_fir_apply_matches_brute_force_convolution(padding):
    taps, origin = np.array([0.1, 0.2, 0.4, 0.2, 0.1, 0.05]), 2
    signal = RNG.standard_normal(40)
    fir = filters.FIR(taps, origin=origin, padding=padding)
    np.testing.assert_allclose(fir.apply(signal, PERIOD),
                               brute_force_fir(taps, origin, padding, signal), atol=1e-12)
    both = np.c_[signal, 2 * signal]
    np.testing.assert_allclose(fir.apply(both, PERIOD)[:, 1], 2 * fir.apply(signal, PERIOD),
                               atol=1e-12)


def test_end_hold_repeats_the_last_output_computed_from_recorded_samples():
    taps, origin = np.array([333.3, -1173.4, 1596.2, -991.8, 236.7]), 1  # Kavli's inverse AR model
    signal = RNG.standard_normal(30)
    held = filters.FIR(taps, origin=origin, end="hold").apply(signal, PERIOD)
    padded = filters.FIR(taps, origin=origin).apply(signal, PERIOD)
    before = taps.size - 1 - origin  # the start is held (at rest) ...
    full = np.convolve(np.r_[[signal[0]] * before, signal],
                       taps)[before + origin:before + origin + signal.size]
    # ... no sample past the end is read but by the last
    np.testing.assert_allclose(held[:-1], full[:-1], atol=1e-9)
    assert held[-1] == held[-2] and padded[-1] != padded[-2]
    with pytest.raises(ILCInputError, match="too short"):
        filters.FIR(taps, origin=4, end="hold").apply(signal[:3], PERIOD)
    with pytest.raises(ILCInputError, match="end must be"):
        filters.FIR(taps, origin=1, end="guess")


@pytest.mark.parametrize("padding", filters.PADDINGS)
def test_lifted_matrix_is_apply_on_identity_columns(padding):
    n_samples = 35
    for name, item in all_filters(padding).items():
        brute = np.column_stack([item.apply(column, PERIOD) for column in np.eye(n_samples)])
        np.testing.assert_allclose(item.lifted_matrix(n_samples, PERIOD), brute, atol=1e-12,
                                   err_msg=name)


def test_causal_iir_lifted_and_apply_match_lfilter():
    beta = filters.CausalIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    signal = 1.0 + RNG.standard_normal(60)
    b, a = beta.coefficients(0.0008)
    expected = scipy.signal.lfilter(b, a, signal, zi=scipy.signal.lfilter_zi(b, a) * signal[0])[0]
    np.testing.assert_allclose(beta.apply(signal, 0.0008), expected)
    brute = np.column_stack([beta.apply(column, 0.0008) for column in np.eye(30)])
    np.testing.assert_allclose(beta.lifted_matrix(30, 0.0008), brute, atol=1e-12)
    zero_start = filters.CausalIIR((b, a), initial="zero")
    np.testing.assert_allclose(zero_start.apply(signal, 0.0008),
                               scipy.signal.lfilter(b, a, signal))


def test_1989_beta_as_implemented_has_its_20_hz_cutoff():
    beta = filters.CausalIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    cutoff = 1.0 / (2 * np.pi * 0.008)
    assert cutoff == pytest.approx(19.89, abs=0.01)
    # bilinear at 0.8 ms (the stored data rate) barely warps 20 Hz
    response = beta.frequency_response([cutoff], 0.0008)[0]
    assert abs(response) == pytest.approx(1 / np.sqrt(2), abs=2e-3)


def test_zero_phase_iir_squares_the_magnitude_and_matches_filtfilt_inside():
    b, a = scipy.signal.butter(2, 0.1)
    zero_phase = filters.ZeroPhaseIIR((b, a))
    freqs = np.linspace(0, 50, 51)
    _, causal = scipy.signal.freqz(b, a, worN=freqs, fs=100.0)
    response = zero_phase.frequency_response(freqs, PERIOD)
    np.testing.assert_allclose(response, np.abs(causal) ** 2, atol=1e-14)
    assert np.all(response.imag == 0)
    signal = np.sin(2 * np.pi * 0.7 * np.arange(400) * PERIOD) + 0.1 * RNG.standard_normal(400)
    ours = zero_phase.apply(signal, PERIOD)
    reference = scipy.signal.filtfilt(b, a, signal, padtype="constant", padlen=150)
    np.testing.assert_allclose(ours[60:-60], reference[60:-60], atol=1e-9)


def test_wcam_response_is_the_closed_form_and_real():
    freqs = np.linspace(0, 200, 101)
    wcam = filters.wcam(1, 4)
    expected = ((1 + 2 * np.cos(2 * np.pi * freqs * 0.0025)) / 3) ** 4
    np.testing.assert_allclose(wcam.frequency_response(freqs, 0.0025), expected, atol=1e-14)
    signal = RNG.standard_normal(20)
    once = filters.wcam(1, 1).apply(signal, 0.0025)
    # eq. (21)
    np.testing.assert_allclose(once[1:-1], (signal[:-2] + signal[1:-1] + signal[2:]) / 3)


def test_time_lead_response_and_shift():
    freqs = np.linspace(0, 50, 26)
    lead = filters.time_lead(0.03)
    np.testing.assert_allclose(lead.frequency_response(freqs, PERIOD),
                               np.exp(2j * np.pi * freqs * 0.03), atol=1e-12)
    signal = np.arange(10.0)
    np.testing.assert_allclose(lead.apply(signal, PERIOD), np.r_[signal[3:], [9.0] * 3])
    with pytest.raises(ILCInputError, match="whole number"):
        lead.apply(signal, 0.007)
    fractional = filters.time_lead(0.025, interpolation="linear")
    np.testing.assert_allclose(fractional.apply(signal, PERIOD)[:5], signal[:5] + 2.5)


def test_kavli_table_2_is_regenerated_and_firwin_is_not_the_same_window():
    design = filters.windowed_sinc_design(5.0, 27, PERIOD)
    assert design.origin == 13
    np.testing.assert_allclose(design.taps, design.taps[::-1])
    # The printed values are the computed ones cut to 5 decimals (b11 is off by one in the
    # last digit: 0.0928103 computed, 0.09280 printed), so the tolerance is 1.1e-5.
    np.testing.assert_allclose(design.taps[:14], KAVLI_TABLE_2, atol=1.1e-5, rtol=0)
    assert design.dc_gain() == pytest.approx(1.0)
    firwin = scipy.signal.firwin(27, 5.0, fs=100.0, window="hann")
    assert np.max(np.abs(firwin[:14] - KAVLI_TABLE_2)) > 1e-3
    scipy_definition = filters.windowed_sinc_design(5.0, 27, PERIOD, definition="scipy")
    np.testing.assert_allclose(scipy_definition.taps, firwin, atol=1e-15)
    with pytest.raises(ILCInputError, match="odd"):
        filters.windowed_sinc_design(5.0, 26, PERIOD)


def test_cascade_applies_in_order_and_multiplies():
    first, second = filters.time_lead(0.02), filters.wcam(1, 1)
    cascade = filters.Cascade(first, second)
    signal = RNG.standard_normal(30)
    np.testing.assert_allclose(cascade.apply(signal, PERIOD),
                               second.apply(first.apply(signal, PERIOD), PERIOD))
    freqs = np.linspace(0, 50, 11)
    np.testing.assert_allclose(cascade.frequency_response(freqs, PERIOD),
                               first.frequency_response(freqs, PERIOD)
                               * second.frequency_response(freqs, PERIOD))
    np.testing.assert_allclose(cascade.lifted_matrix(30, PERIOD),
                               second.lifted_matrix(30, PERIOD) @ first.lifted_matrix(30, PERIOD))
    # a * b means b first
    np.testing.assert_allclose((second * first).apply(signal, PERIOD),
                               cascade.apply(signal, PERIOD))


def test_derivative_and_integral_match_numpy_and_scipy():
    signal = np.sin(np.arange(50) * 0.2)
    np.testing.assert_allclose(filters.Derivative().apply(signal, PERIOD),
                               np.gradient(signal, PERIOD))
    integral = filters.CumulativeIntegral()
    brute = np.column_stack([integral.apply(column, PERIOD) for column in np.eye(12)])
    np.testing.assert_allclose(integral.lifted_matrix(12, PERIOD), brute, atol=1e-15)


def test_end_of_record_policy_can_make_a_convergent_iteration_diverge():
    """The issue's warning. Learning with alpha = beta/w (Kavli's L = B P^-1) on a PD joint of
    the 1989 arm: an exact model, so the frequency test gives |beta - alpha w| = 0 everywhere.
    On a finite trial the inverse must decide what lies past the record's end. The default
    (recursive inverse, hold the last sample) converges; the naive FFT inverse wraps the end
    of the record onto its start (a periodic end-of-record policy on a non-periodic trial) and
    the same iteration diverges."""
    period, n_samples = 0.005, 100
    joint = systems.pd_closed_loop(26.0, 100.0, 47.2 * 27.5, 12.3 * 27.5)
    beta = filters.ZeroPhaseIIR(systems.TransferFunction([1.0], [0.008, 1.0]))
    freqs = np.linspace(0, 100, 201)
    for implementation in ("recursive", "fft"):
        alpha = filters.Cascade(InverseModel(joint, implementation=implementation), beta)
        contraction = np.abs(beta.frequency_response(freqs, period)
                             - alpha.frequency_response(freqs, period)
                             * joint.discretize(period, "zoh")
                             .frequency_response(freqs))
        assert contraction.max() < 1e-9
    default = lifted.trial_map(beta, filters.Cascade(InverseModel(joint), beta), joint, n_samples,
                               period)
    naive = lifted.trial_map(beta, filters.Cascade(InverseModel(joint, implementation="fft"),
                                                   beta), joint, n_samples, period)
    assert lifted.spectral_radius(default) < 0.65  # the last sample, which no error sees
    assert lifted.spectral_radius(naive) > 1.25
    # and by iteration: the memory error of the naive policy grows, the default's vanishes
    start = RNG.standard_normal(n_samples)
    default_run, naive_run = start.copy(), start.copy()
    for _ in range(60):
        default_run, naive_run = default @ default_run, naive @ naive_run
    assert np.linalg.norm(default_run) < 1e-6 * np.linalg.norm(start)
    assert np.linalg.norm(naive_run) > 1e3 * np.linalg.norm(start)


def test_padding_changes_transient_growth():
    """Odd reflection (scipy.filtfilt's default padtype) keeps edge ramps, so at the edges it
    filters least: the largest singular value of the finite-trial map grows most with it."""
    period, n_samples = 0.01, 60
    plant = systems.FIRFilter([0.0, 0.0, 1.0], period)  # two-sample transport delay
    sigmas = {}
    for padding in filters.PADDINGS:
        alpha = filters.Cascade(filters.wcam(1, 2, padding=padding),
                                filters.time_lead(0.02, padding=padding), filters.Gain(1.5))
        sigmas[padding] = lifted.max_singular_value(
            lifted.trial_map(0.98, alpha, plant, n_samples, period))
    assert sigmas["reflect_odd"] == max(sigmas.values())
    assert sigmas["reflect_odd"] > 2 * sigmas["constant"] > 2.0


@pytest.mark.parametrize("call, message", [
    (lambda: filters.FIR([1.0], padding="mirror"), "padding"),
    (lambda: filters.FIR([1.0, 1.0], origin=2), "origin"),
    (lambda: filters.FIR([1.0]).apply(np.array([1.0, np.nan]), PERIOD), "non-finite"),
    (lambda: filters.FIR([1.0]).apply(np.ones((3, 2, 2)), PERIOD), "shape"),
    (lambda: filters.FIR([1.0]).apply(np.ones(3), 0.0), "sample_period"),
    (lambda: filters.FIR([1.0]).lifted_matrix(0, PERIOD), "n_samples"),
    (lambda: filters.FIR([1.0, 1.0, 1.0], origin=1, padding="reflect").apply(np.ones(1), PERIOD),
     "too short"),
    (lambda: filters.windowed_sinc_lowpass(60.0, 27, PERIOD), "cutoff_hz"),
    (lambda: filters.wcam(0), "wcam"),
    (lambda: filters.time_lead(float("inf")), "finite"),
    (lambda: filters.as_filter("beta"), "filter"),
    (lambda: filters.FIR(systems.FIRFilter([1.0], 0.01)).apply(np.ones(4), 0.02), "sample_period"),
])
def test_bad_input_is_refused_with_a_named_problem(call, message):
    with pytest.raises(ILCInputError, match=message):
        call()
