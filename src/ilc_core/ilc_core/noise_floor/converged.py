"""The converged repeating error of a filter-pair law, on the finite trial.

The fixed point of v = M[v] + L[s_r - P v] is (I - M + L P) v = L s_r; the converged error is then
e_r - G_e v. Per DFT bin this is the certificate's ``converged_error_ratio`` times e_r; on the
trial it differs where the loop's tails run past the trial's end (the 1989 arm's slow pole: 0.9 s
against a 0.1 s final hold), so it is solved here in the time domain: M and L applied as the law
applies them (edges included), P and G_e as the causal convolutions with the loop's measured
impulse responses, the lifted system solved matrix-free by GMRES preconditioned with its own
per-bin inverse 1 / (1 - M + L P) (a few iterations of one FFT convolution each, where the law
itself needs |M - L P|^k to die out).
"""

from __future__ import annotations

import numpy as np
from scipy import fft, signal
from scipy.sparse.linalg import LinearOperator, gmres

from .. import filters

_TOLERANCE = 1e-10
_RESTART = 40
_MAX_ITERATIONS = 20


def _causal(impulse: np.ndarray, series: np.ndarray) -> np.ndarray:
    return signal.fftconvolve(impulse, series)[:series.size]


def converged_error(memory_filter, learning_filter, error_impulse: np.ndarray,
                    signal_impulse: np.ndarray, first_error: np.ndarray,
                    first_signal: np.ndarray, sample_period: float) -> np.ndarray:
    """e_inf = e_r - h_e * v_inf, v_inf = (I - M + L P)^-1 L s_r, one joint.

    Parameters
    ----------
    memory_filter, learning_filter : filter
        M and L of the joint (anything ``filters.as_filter`` takes).
    error_impulse, signal_impulse : numpy.ndarray
        h_e and h_s (n_samples,): e and s respond to the memory as -h * v.
    first_error, first_signal : numpy.ndarray
        e_r and s_r (n_samples,), the repeating error and signal at the zero memory.
    sample_period : float
        s.

    Returns
    -------
    numpy.ndarray
        The converged repeating error (n_samples,).
    """
    memory, learning = filters.as_filter(memory_filter), filters.as_filter(learning_filter)
    n_samples = first_error.size

    def operator(values):
        values = np.asarray(values, dtype=float).reshape(-1)
        return (values - memory.apply(values, sample_period)
                + learning.apply(_causal(signal_impulse, values), sample_period))

    right = learning.apply(np.asarray(first_signal, float), sample_period)
    scale = float(np.linalg.norm(right))
    if scale == 0.0:
        return np.asarray(first_error, float).copy()
    system = LinearOperator((n_samples, n_samples), matvec=operator, dtype=float)
    # preconditioned by the operator's own response per bin, 1 - M + L P = 1 - (M - L P): the
    # circular inverse on a doubled grid, exact but for the edges, so GMRES has only those left
    length = fft.next_fast_len(2 * n_samples, real=True)
    freqs = np.fft.rfftfreq(length, sample_period)
    response = (1.0 - memory.frequency_response(freqs, sample_period)
                + learning.frequency_response(freqs, sample_period)
                * np.fft.rfft(signal_impulse, length))

    def inverse(values):
        values = np.asarray(values, dtype=float).reshape(-1)
        return np.fft.irfft(np.fft.rfft(values, length) / response, length)[:n_samples]

    preconditioner = LinearOperator((n_samples, n_samples), matvec=inverse, dtype=float)
    solution, _ = gmres(system, right / scale, rtol=_TOLERANCE, atol=0.0, M=preconditioner,
                        restart=_RESTART, maxiter=_MAX_ITERATIONS)
    return first_error - _causal(error_impulse, solution * scale)
