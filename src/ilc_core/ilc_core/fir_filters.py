"""FIR-type filters: non-causal FIR with edge policies, time lead, numerical derivative and
integral."""

from __future__ import annotations

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.ndimage

from . import systems
from .filter_base import Filter
from .padding import DEFAULT_PADDING, _pad_weights, check_padding, pad_series
from .systems import check_sample_period
from .trial import ILCInputError


END_POLICIES = ("pad", "hold")


class FIR(Filter):
    """Non-causal FIR y[n] = sum_i taps[i] u[n - (i - origin)] with an edge ``padding``.

    ``end``: the last ``origin`` outputs need samples past the end of the record.
    'pad' computes them from the padding; 'hold' holds the last output computed
    from recorded samples instead. Use 'hold' for an inverse model: its large
    alternating taps turn any guess of the unrecorded future into a large
    error, and a memory sample whose effect is never measured (the plant's
    delay) would otherwise accumulate it trial after trial (Kavli's 3 s trial:
    lifted spectral radius 6.5 with 'pad', below 1 with 'hold').

    Parameters
    ----------
    taps : array_like or systems.FIRFilter
        The taps (a systems.FIRFilter brings its origin and sample period along).
    origin : int, optional
        Index of the tap at lag 0 (default 0: causal).
    padding : str, optional
        One of ``PADDINGS``; default ``DEFAULT_PADDING``.
    sample_period : float, optional
        The rate the taps are designed for; None (default): per sample whatever the rate.
    end : {'pad', 'hold'}, optional
        How the last ``origin`` outputs are computed (default 'pad').

    Raises
    ------
    ILCInputError
        An origin outside the taps, or an unknown padding or end.
    """

    def __init__(self, taps, origin: int = 0, padding: str = DEFAULT_PADDING, sample_period=None,
                 end: str = "pad"):
        if isinstance(taps, systems.FIRFilter):
            origin, sample_period, taps = taps.origin, taps.sample_period, taps.taps
        self.taps = systems._coefficients("taps", taps)
        if int(origin) != origin or not 0 <= origin < self.taps.size:
            raise ILCInputError(f"origin must be a tap index in [0, {self.taps.size - 1}], got "
                                f"{origin!r}")
        self.origin = int(origin)
        self.padding = check_padding(padding)
        if end not in END_POLICIES:
            raise ILCInputError(f"end must be one of {END_POLICIES}, got {end!r}")
        self.end = end
        self.sample_period = None if sample_period is None else check_sample_period(sample_period)

    def _hold_end(self, out):
        """With end='hold', repeat the last output that needs no sample past the record."""
        if self.end == "hold" and self.origin > 0:
            n_samples = out.shape[0]
            if n_samples <= self.origin:
                raise ILCInputError(f"a trial of {n_samples} samples is too short for an FIR "
                                    f"reaching {self.origin} samples ahead")
            out[n_samples - self.origin:] = out[n_samples - self.origin - 1]
        return out

    def _check(self, period):
        if self.sample_period is not None and not np.isclose(period, self.sample_period, rtol=1e-9,
                                                             atol=0):
            raise ILCInputError(f"FIR designed for sample_period {self.sample_period} s, used at "
                                f"{period} s")

    def _apply(self, series, period):
        self._check(period)
        length = self.taps.size
        padded = pad_series(series, length - 1 - self.origin, self.origin, self.padding)
        # y[n] = sum_j taps[L-1-j] padded[n+j]: a correlation with the reversed taps, run by
        # ndimage over all columns at once in C (lfilter would loop over columns in Python).
        out = scipy.ndimage.correlate1d(padded, self.taps[::-1], axis=0, mode="constant")
        centre = length // 2
        return self._hold_end(out[centre: centre + series.shape[0]])

    def _response(self, freqs, period):
        self._check(period)
        return systems.FIRFilter(self.taps, period, self.origin).frequency_response(freqs)

    def _lifted(self, n_samples, period):
        self._check(period)
        reach = max(self.taps.size - 1 - self.origin, self.origin)
        if self.padding in ("reflect", "reflect_odd") and reach >= n_samples:
            raise ILCInputError(
                f"a trial of {n_samples} samples is too short for {self.padding!r} padding of "
                f"{reach} samples")
        lags = np.arange(self.taps.size) - self.origin
        column = np.zeros(n_samples)
        row = np.zeros(n_samples)
        for tap, lag in zip(self.taps, lags):
            if 0 <= lag < n_samples:
                column[lag] += tap
            if 0 <= -lag < n_samples and lag != 0:
                row[-lag] += tap
        row[0] = column[0]
        matrix = scipy.linalg.toeplitz(column, row)
        # Taps that reach outside the record read padded values: fold them back.
        for tap, lag in zip(self.taps, lags):
            rows = np.arange(n_samples)
            sources = rows - lag
            outside = (sources < 0) | (sources >= n_samples)
            for out_row, source in zip(rows[outside], sources[outside]):
                for column_index, weight in _pad_weights(int(source), n_samples, self.padding):
                    matrix[out_row, column_index] += tap * weight
        return self._hold_end(matrix)

    def describe(self):
        return {"type": "FIR", "n_taps": int(self.taps.size), "origin": self.origin,
                "padding": self.padding, "end": self.end}


class TimeLead(Filter):
    """Shift data earlier by ``seconds`` (negative: later), the e^{s T_d} of De Luca-Ulivi
    eq. (20).

    A whole number of samples is an exact shift; otherwise ``interpolation='linear'`` blends
    the two neighbouring samples (a 2-tap FIR whose response is computed, not idealised) and
    the default ``'exact'`` refuses. Samples shifted in past the end come from ``padding``.

    Parameters
    ----------
    seconds : float
        The lead, finite (negative: a delay).
    padding : str, optional
        One of ``PADDINGS``.
    interpolation : {'exact', 'linear'}, optional
        Default 'exact'.
    """

    def __init__(self, seconds, padding: str = DEFAULT_PADDING, interpolation: str = "exact"):
        seconds = float(seconds)
        if not np.isfinite(seconds):
            raise ILCInputError(f"time lead must be finite, got {seconds!r}")
        if interpolation not in ("exact", "linear"):
            raise ILCInputError("interpolation must be 'exact' or 'linear', got "
                                f"{interpolation!r}")
        self.seconds, self.padding, self.interpolation = (seconds, check_padding(padding),
                                                          interpolation)

    def fir(self, period) -> FIR:
        """The lead at ``period`` (s) as a FIR (one tap, or two when interpolated)."""
        samples = self.seconds / period
        if self.interpolation == "exact" or abs(samples - round(samples)) <= 1e-6:
            weights = {-systems.whole_samples(self.seconds, period, "time lead"): 1.0}
        else:
            whole = int(np.floor(samples))
            fraction = samples - whole
            weights = {-whole: 1.0 - fraction, -whole - 1: fraction}
        low, high = min(min(weights), 0), max(max(weights), 0)
        taps = np.zeros(high - low + 1)
        for lag, weight in weights.items():
            taps[lag - low] = weight
        return FIR(taps, origin=-low, padding=self.padding)

    def _apply(self, series, period):
        return self.fir(period)._apply(series, period)

    def _response(self, freqs, period):
        return self.fir(period)._response(freqs, period)

    def _lifted(self, n_samples, period):
        return self.fir(period)._lifted(n_samples, period)

    def describe(self):
        return {"type": "TimeLead", "seconds": self.seconds, "padding": self.padding,
                "interpolation": self.interpolation}


class Derivative(Filter):
    """numpy.gradient along time: central differences inside, one-sided at the two ends."""

    def _apply(self, series, period):
        if series.shape[0] < 2:
            raise ILCInputError("a numerical derivative needs at least 2 samples")
        return np.gradient(series, period, axis=0, edge_order=1)

    def _response(self, freqs, period):
        return 1j * np.sin(2 * np.pi * freqs * period) / period

    def _lifted(self, n_samples, period):
        if n_samples < 2:
            raise ILCInputError("a numerical derivative needs at least 2 samples")
        matrix = (np.eye(n_samples, k=1) - np.eye(n_samples, k=-1)) / (2 * period)
        matrix[0, :2] = [-1 / period, 1 / period]
        matrix[-1, -2:] = [-1 / period, 1 / period]
        return matrix


class CumulativeIntegral(Filter):
    """Trapezoidal running integral from the trial start (0 at sample 0)."""

    def _apply(self, series, period):
        return scipy.integrate.cumulative_trapezoid(series, dx=period, axis=0, initial=0)

    def _response(self, freqs, period):
        z_inverse = np.exp(-2j * np.pi * freqs * period)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(freqs > 0, 0.5 * period * (1 + z_inverse) / (1 - z_inverse),
                            np.inf + 0j)

    def _lifted(self, n_samples, period):
        matrix = np.tril(np.full((n_samples, n_samples), period))
        matrix[:, 0] = 0.5 * period
        np.fill_diagonal(matrix, 0.5 * period)
        matrix[0, 0] = 0.0
        return matrix
