"""The error the learned noise adds at the floor, on the finite trial, edges included.

At the floor the memory's non-repeating part is v~_k = sum_{j >= 1} T^{j-1} L n_{k-j}, T = M - L P
the trial-to-trial map as the law implements it (its filters' edge policies included), and the
error it adds is -G_e v~_k. With n independent between trials the terms are uncorrelated, so

    E ||G_e v~||^2 = sum_{j >= 1} E ||G_e T^{j-1} L n||^2,

each expectation the mean over the R draws of n. Per DFT bin this sum is the geometric series
|G_e L|^2 S_n / (1 - |a|^2); on the trial it differs where the filters' edges learn the noise
differently from their middle: Kavli's L = B P^-1, an inverse model with taps of a few hundred,
learns the noise at a trial's ends far more than in its middle (tenfold on the 301-sample trial).
The series is summed until a term adds less than ``RELATIVE_TOLERANCE`` of the sum (|a| < 1 makes
it geometric); all draws are filtered at once, P and G_e as FFT convolutions with the loop's
impulse responses.
"""

from __future__ import annotations

import numpy as np
from scipy import fft

from .. import filters

RELATIVE_TOLERANCE = 1e-4
MAX_TERMS = 2000


class _Convolution:
    """Causal convolution with an impulse response, on (n_samples, channels), by FFT."""

    def __init__(self, impulse: np.ndarray):
        self.n_samples = impulse.size
        self.length = fft.next_fast_len(2 * impulse.size, real=True)
        self.response = np.fft.rfft(impulse, self.length)[:, None]

    def __call__(self, series: np.ndarray) -> np.ndarray:
        spectrum = np.fft.rfft(series, self.length, axis=0) * self.response
        return np.fft.irfft(spectrum, self.length, axis=0)[:self.n_samples]


def learned_noise_power(memory_filter, learning_filter, error_impulse: np.ndarray,
                        signal_impulse: np.ndarray, signal_noise: np.ndarray,
                        sample_period: float) -> float:
    """E of the mean square over the trial of G_e v~ at the floor, one joint.

    Parameters
    ----------
    memory_filter, learning_filter : filter
        M and L of the joint.
    error_impulse, signal_impulse : numpy.ndarray
        h_e and h_s (n_samples,).
    signal_noise : numpy.ndarray
        (R, n_samples) draws of n, the learned signal's non-repeating part.
    sample_period : float
        s.

    Returns
    -------
    float
        The mean square (the error's unit squared); inf when the series does not converge.
    """
    memory, learning = filters.as_filter(memory_filter), filters.as_filter(learning_filter)
    plant, error = _Convolution(signal_impulse), _Convolution(error_impulse)
    draws = np.asarray(signal_noise, dtype=float).T          # (n_samples, R)
    n_samples, count = draws.shape
    state = learning.apply(draws, sample_period)             # L n, then T^j L n
    total = 0.0
    for _ in range(MAX_TERMS):
        term = float(np.sum(error(state) ** 2)) / (n_samples * count)
        total += term
        if term <= RELATIVE_TOLERANCE * total or total == 0.0:
            return total
        state = memory.apply(state, sample_period) - learning.apply(plant(state), sample_period)
        if not np.all(np.isfinite(state)):
            break
    return float("inf")
