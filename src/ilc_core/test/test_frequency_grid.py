"""The certificate's grid and its refinement: a narrow mode cannot fall between points, peaks
and band edges are exact to their tolerance."""

import numpy as np
import pytest

from ilc_core import certificate, filters, frequency_grid, peak_search, systems
from ilc_core.models.transmission import (TransmissionChain, TransmissionMode,
                                          closed_loop_with_transmission)

PERIOD_1989 = 0.0004
OLD_GRID = np.linspace(0.0, 0.5 / PERIOD_1989, 2001)  # what the certificate used: 0.625 Hz steps


def mode(frequency_hz, zeta):
    w = 2 * np.pi * frequency_hz
    return systems.TransferFunction([w * w], [1.0, 2 * zeta * w, w * w])


def test_a_light_mode_between_two_points_of_the_old_grid_is_found_exactly():
    """zeta = 0.005 at 30.3125 Hz, midway between the old grid's 30.0 and 30.625 Hz. Learning
    gain 0.02 and no memory filter: contraction 0.02 |H|, peak 0.02 / (2 zeta sqrt(1 - zeta^2))
    = 2.00003 at f_n sqrt(1 - 2 zeta^2). The old grid sees at most 0.88: a wrong 'converges'."""
    zeta, f_n, gain = 0.005, 30.3125, 0.02
    plant = mode(f_n, zeta)
    assert 30.0 < f_n < 30.625 and np.isclose(np.abs(OLD_GRID - f_n).min(), 0.3125)
    old = certificate.contraction(0.0, gain, plant, OLD_GRID, PERIOD_1989)
    assert old.max() < 0.9                                            # the old grid misses it ...
    assert certificate.certify_filters("j", 0.0, gain, plant, PERIOD_1989, freqs_hz=OLD_GRID,
                                       refine=False)[0].verdict == "converges_monotonically"
    entry = certificate.certify_filters("j", 0.0, gain, plant, PERIOD_1989)[0]
    analytic = gain / (2 * zeta * np.sqrt(1 - zeta ** 2))
    assert entry.max_contraction == pytest.approx(analytic, rel=1e-3)  # ... the new one reports it
    assert entry.max_contraction == pytest.approx(analytic, rel=1e-9)  # (exactly, in fact)
    assert entry.max_contraction_hz == pytest.approx(f_n * np.sqrt(1 - 2 * zeta ** 2),
                                                     abs=2 * entry.max_contraction_tolerance_hz)
    assert entry.verdict == "may_diverge"
    (low, high), = entry.bands_above_1
    # |H| = 1/gain = 50 where (1 - r^2)^2 + (2 zeta r)^2 = gain^2: the band edges in closed form
    r = np.sqrt(np.roots([1.0, 4 * zeta ** 2 - 2, 1 - gain ** 2]).real)
    np.testing.assert_allclose([low, high], np.sort(r) * f_n, rtol=1e-9)


def in_loop(zeta, frequency_hz=30.3125):
    """Joint 2 of Table 1 with a transmission mode inside its PD loop."""
    chain = TransmissionChain((TransmissionMode(frequency_hz, zeta),))
    return systems.TransferFunction(*closed_loop_with_transmission(82.5, 130.0, 22.7 * 45.7,
                                                                   20.4 * 45.7, chain))


def test_the_same_mode_inside_the_1989_loop_is_reported_as_a_dense_search_finds_it():
    """beta = 1, a zeta = 0.04 mode at 30.3125 Hz inside the PD loop (closed-loop damping 0.01):
    the refined peak is what a brute-force search on a 0.025 mHz grid finds; the old grid
    underestimated it by a third of its excess over 1."""
    loop = in_loop(0.04)
    entry = certificate.certify_filters("joint2", 1.0, 0.25, loop, PERIOD_1989)[0]
    fine = np.arange(entry.max_contraction_hz - 0.5, entry.max_contraction_hz + 0.5, 2.5e-5)
    brute = certificate.contraction(1.0, 0.25, loop, fine, PERIOD_1989)
    assert entry.max_contraction == pytest.approx(brute.max(), rel=1e-9)
    assert entry.max_contraction >= brute.max()
    assert entry.max_contraction_hz == pytest.approx(fine[np.argmax(brute)], abs=5e-5)
    assert entry.max_contraction == pytest.approx(1.7186, abs=1e-4)
    assert certificate.contraction(1.0, 0.25, loop, OLD_GRID, PERIOD_1989).max() < 1.42


def test_a_mode_the_pd_loop_destabilises_is_refused_not_certified():
    """zeta = 0.005 inside the loop: the PD's phase lag at 30 Hz makes the closed loop unstable
    (poles at +4.7 +- 190j rad/s); |1 - alpha w(jw)| stays below 1 there, a meaningless figure."""
    loop = in_loop(0.005)
    assert np.max(np.roots(loop.den).real) > 4.0
    entry = certificate.certify_filters("joint2", 1.0, 0.25, loop, PERIOD_1989)[0]
    assert (entry.verdict == "may_diverge" and "unstable" in entry.summary
            and "30.3" in entry.summary)


def test_the_grid_holds_dc_the_dft_frequencies_log_points_and_every_resonance():
    n_samples = 1000
    grid = frequency_grid.resolving_grid(0.001, [mode(123.4, 0.002), filters.wcam(1, 2)],
                                         n_samples)
    freqs = grid.freqs_hz
    assert freqs[0] == 0.0 and freqs[-1] == pytest.approx(500.0) and np.all(np.diff(freqs) > 0)
    dft = np.arange(n_samples // 2 + 1) / (n_samples * 0.001)
    assert np.abs(freqs[:, None] - dft[None, :]).min(axis=0).max() < 1e-9   # every k / (N T)
    assert np.abs(freqs - 123.4).min() < 1e-9  # the mode's own frequency
    assert np.sum(np.abs(freqs - 123.4) < 123.4 * 0.002) >= 6  # points within its half-width
    kinds = dict(grid.composition.points_per_kind)
    assert (kinds["dft"] == n_samples // 2 + 1 and kinds["log_spaced"]
            == frequency_grid.DEFAULT_LOG_POINTS)
    assert grid.composition.to_dict()["n_points"] == freqs.size
    assert grid.composition.low_hz == pytest.approx(frequency_grid.LOW_BOUND_OF_NYQUIST * 500.0)


def test_discrete_poles_map_to_their_frequency_and_damping():
    continuous = mode(40.0, 0.05)
    discrete = continuous.discretize(0.001, "zoh")
    found = frequency_grid.features(discrete, 0.001).resonances
    poles = [item for item in found if abs(item.damping - 0.05) < 1e-6]
    assert len(poles) == 2 and all(item.frequency_hz == pytest.approx(40.0, rel=1e-9)
                                   for item in poles)
    delays = frequency_grid.features(systems.TransferFunction([1.0], [0.01, 1.0], lead=-0.02),
                                     0.001).delays_s
    assert delays == (0.02,)


def test_peaks_and_band_edges_are_exact_to_their_tolerance_on_the_1989_loops():
    """The paper's Table 1 loops with beta: each refined peak is a true maximum (no higher value
    near it), each band edge a root of |beta - alpha w| - threshold."""
    beta = systems.TransferFunction([1.0], [0.008, 1.0])
    for inertia, damping, kp, kd in ((82.5, 130.0, 22.7 * 45.7, 20.4 * 45.7),
                                     (26.0, 100.0, 47.2 * 27.5, 12.3 * 27.5)):
        loop = systems.pd_closed_loop(inertia, damping, kp, kd)
        entry = certificate.certify_filters("j", beta, 0.25, loop, PERIOD_1989, n_samples=22501)[0]
        f, tol = entry.max_contraction_hz, entry.max_contraction_tolerance_hz
        assert 0.0 < tol < 1e-6 * f
        around = np.linspace(f - 0.01, f + 0.01, 20001)
        assert certificate.contraction(beta, 0.25, loop, around,
                                       PERIOD_1989).max() <= entry.max_contraction + 1e-14
        (low, high), = entry.bands_above_margin
        assert low == 0.0
        assert certificate.contraction(beta, 0.25, loop, [high], PERIOD_1989)[0] == pytest.approx(
            certificate.KAVLI_MARGIN, abs=1e-12)


def test_a_peak_rising_above_the_threshold_between_two_grid_points_opens_a_band():
    def magnitude(freqs):
        return 2.0 * np.exp(-((np.asarray(freqs) - 5.05) / 0.01) ** 2)
    freqs = np.arange(0.0, 10.01, 0.5)   # points at 5.0 and 5.5: both far below 1
    values = magnitude(freqs)
    assert values.max() < 1.0
    peaks = peak_search.refine_peaks(magnitude, freqs, values)
    top = max(peaks, key=lambda peak: peak.value)
    assert (top.value == pytest.approx(2.0, rel=1e-9)
            and top.frequency_hz == pytest.approx(5.05, abs=1e-6))
    (low, high), = peak_search.bands_above(magnitude, freqs, values, 1.0, peaks)
    half_width = 0.01 * np.sqrt(np.log(2.0))
    assert low == pytest.approx(5.05 - half_width,
                                abs=1e-9) and high == pytest.approx(5.05 + half_width, abs=1e-9)
    assert peak_search.bands_above(None, freqs, values, 1.0) == []  # sampled values alone: nothing


def test_window_corners_refined_between_grid_points_agree_with_the_grid():
    models = {"a": mode(3.0, 0.3), "b": systems.TransferFunction([1.0], [0.05, 1.0], lead=-0.02)}
    freqs = np.linspace(0.0, 20.0, 81)
    window = certificate.AmplitudePhaseWindow.envelope(models, freqs, 0.01).widened(1.1, 5.0)
    on_grid = window.corners()
    off_grid = window.corners_at(freqs)
    for key, value in on_grid.items():
        np.testing.assert_allclose(off_grid[key], value, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(window.interior_at(freqs), window.interior(), rtol=1e-12,
                               atol=1e-14)
