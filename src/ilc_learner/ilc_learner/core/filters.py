"""Filters applied off-line between trials, with their trial edges handled on purpose.

Non-causal filtering is allowed (the whole trial is known), but a finite trial has edges:
a filter reaching k samples past the end needs k samples that were never recorded. Every
filter here pads the record by one of the ``PADDINGS`` before filtering:

* ``'constant'`` (default): hold the first/last sample. A robot trial starts and ends at
  rest, so this is what the signals would have been; it adds no artificial step.
* ``'reflect'``: even reflection about the edge sample (u[-k] = u[k]).
* ``'reflect_odd'``: odd reflection about the edge sample (u[-k] = 2 u[0] - u[k]), which
  continues the slope (scipy's filtfilt default).
* ``'zero'``: zeros outside the record. Looks innocent, but zeroing an effort or error that
  is not zero at the end pulls the learned signal towards zero there every trial (a memory
  filter then loses its unit DC gain at the edges: a biased converged memory).
* ``'periodic'``: wrap around, correct only for truly periodic trials (Kavli's d[n+N] = d[n]).
  This is what FFT-domain filtering does implicitly; on an ordinary trial it couples the end
  of the record to its start, and test_filters shows it turning a convergent iteration
  (spectral radius 0.57) into a divergent one (1.32).

Odd reflection keeps ramps at the edges, i.e. filters least there: it gives the largest
transient growth (sigma_max of the lifted map) in test_filters.

Every filter offers ``apply(series, sample_period)`` (series (n_samples,) or (n_samples,
n_joints), filtered along time), ``frequency_response(freqs_hz, sample_period)`` of what
``apply`` does away from the edges (e.g. |H|^2 for zero-phase IIR), and
``lifted_matrix(n_samples, sample_period)``: the exact matrix of ``apply`` on a trial of that
length, edges included, for the finite-trial certificate. ``a * b`` means "b, then a"
(operator composition: lifted(a * b) = lifted(a) @ lifted(b)); ``Cascade(f1, f2)`` applies f1
first; ``a + b`` adds outputs.
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.integrate
import scipy.linalg
import scipy.ndimage
import scipy.signal

from . import systems
from .systems import check_frequencies, check_sample_period
from .trial import ILCInputError

PADDINGS = ("constant", "reflect", "reflect_odd", "zero", "periodic")
DEFAULT_PADDING = "constant"
_NP_PAD = {"constant": dict(mode="edge"), "reflect": dict(mode="reflect", reflect_type="even"),
           "reflect_odd": dict(mode="reflect", reflect_type="odd"), "zero": dict(mode="constant"),
           "periodic": dict(mode="wrap")}


def check_padding(padding: str) -> str:
    if padding not in PADDINGS:
        raise ILCInputError(f"padding must be one of {PADDINGS}, got {padding!r}")
    return padding


def check_series(series, name: str = "series") -> np.ndarray:
    array = np.asarray(series, dtype=float)
    if array.ndim not in (1, 2) or array.shape[0] == 0:
        raise ILCInputError(f"{name}: expected shape (n_samples,) or (n_samples, n_joints), got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = np.argwhere(~np.isfinite(array))[0]
        raise ILCInputError(f"{name}: non-finite value at sample {bad[0]}")
    return array


def check_n_samples(n_samples) -> int:
    if isinstance(n_samples, bool) or int(n_samples) != n_samples or int(n_samples) <= 0:
        raise ILCInputError(f"n_samples must be a positive whole number, got {n_samples!r}")
    return int(n_samples)


def pad_series(series: np.ndarray, before: int, after: int, padding: str) -> np.ndarray:
    n_samples = series.shape[0]
    if padding in ("reflect", "reflect_odd") and max(before, after) >= n_samples:
        raise ILCInputError(
            f"a trial of {n_samples} samples is too short for {padding!r} padding of {max(before, after)} samples")
    widths = [(before, after)] + [(0, 0)] * (series.ndim - 1)
    return np.pad(series, widths, **_NP_PAD[padding])


def _pad_weights(index: int, n_samples: int, padding: str):
    """The padded value at out-of-record ``index`` as [(record index, weight), ...]."""
    last = n_samples - 1
    if padding == "zero":
        return []
    if padding == "constant":
        return [(0 if index < 0 else last, 1.0)]
    if padding == "periodic":
        return [(index % n_samples, 1.0)]
    mirrored = -index if index < 0 else 2 * last - index
    if padding == "reflect":
        return [(mirrored, 1.0)]
    edge = 0 if index < 0 else last
    return [(edge, 2.0), (mirrored, -1.0)]


class Filter:
    """Base of all off-line filters (see the module docstring for the contract)."""

    def apply(self, series, sample_period) -> np.ndarray:
        series = check_series(series)
        period = check_sample_period(sample_period)
        flat = series[:, None] if series.ndim == 1 else series
        out = self._apply(flat, period)
        return out[:, 0] if series.ndim == 1 else out

    def frequency_response(self, freqs_hz, sample_period) -> np.ndarray:
        return self._response(check_frequencies(freqs_hz), check_sample_period(sample_period))

    def lifted_matrix(self, n_samples, sample_period) -> np.ndarray:
        return self._lifted(check_n_samples(n_samples), check_sample_period(sample_period))

    def _lifted(self, n_samples, period):
        # Exact for any linear apply: the image of the identity's columns.
        return self._apply(np.eye(n_samples), period)

    def describe(self) -> dict:
        return {"type": type(self).__name__}

    def __mul__(self, other):
        if isinstance(other, numbers.Real):
            return Cascade(Gain(other), self)
        return Cascade(as_filter(other), self)

    def __rmul__(self, other):
        return Cascade(self, as_filter(other))

    def __add__(self, other):
        return ParallelSum(self, as_filter(other))

    __radd__ = __add__


class Gain(Filter):
    def __init__(self, value):
        if not isinstance(value, numbers.Real) or not np.isfinite(value):
            raise ILCInputError(f"gain must be a finite real number, got {value!r}")
        self.value = float(value)

    def _apply(self, series, period):
        return self.value * series

    def _response(self, freqs, period):
        return np.full(freqs.shape, self.value, dtype=complex)

    def _lifted(self, n_samples, period):
        return self.value * np.eye(n_samples)

    def describe(self):
        return {"type": "Gain", "value": self.value}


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
    ``sample_period`` None means taps are per sample whatever the rate.
    """

    def __init__(self, taps, origin: int = 0, padding: str = DEFAULT_PADDING, sample_period=None,
                 end: str = "pad"):
        if isinstance(taps, systems.FIRFilter):
            origin, sample_period, taps = taps.origin, taps.sample_period, taps.taps
        self.taps = systems._coefficients("taps", taps)
        if int(origin) != origin or not 0 <= origin < self.taps.size:
            raise ILCInputError(f"origin must be a tap index in [0, {self.taps.size - 1}], got {origin!r}")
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
                raise ILCInputError(f"a trial of {n_samples} samples is too short for an FIR reaching "
                                    f"{self.origin} samples ahead")
            out[n_samples - self.origin:] = out[n_samples - self.origin - 1]
        return out

    def _check(self, period):
        if self.sample_period is not None and not np.isclose(period, self.sample_period, rtol=1e-9, atol=0):
            raise ILCInputError(f"FIR designed for sample_period {self.sample_period} s, used at {period} s")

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
                f"a trial of {n_samples} samples is too short for {self.padding!r} padding of {reach} samples")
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
        return {"type": "FIR", "n_taps": int(self.taps.size), "origin": self.origin, "padding": self.padding,
                "end": self.end}


class TimeLead(Filter):
    """Shift data earlier by ``seconds`` (negative: later), the e^{s T_d} of De Luca-Ulivi eq. (20).

    A whole number of samples is an exact shift; otherwise ``interpolation='linear'`` blends
    the two neighbouring samples (a 2-tap FIR whose response is computed, not idealised) and
    the default ``'exact'`` refuses. Samples shifted in past the end come from ``padding``.
    """

    def __init__(self, seconds, padding: str = DEFAULT_PADDING, interpolation: str = "exact"):
        seconds = float(seconds)
        if not np.isfinite(seconds):
            raise ILCInputError(f"time lead must be finite, got {seconds!r}")
        if interpolation not in ("exact", "linear"):
            raise ILCInputError(f"interpolation must be 'exact' or 'linear', got {interpolation!r}")
        self.seconds, self.padding, self.interpolation = seconds, check_padding(padding), interpolation

    def fir(self, period) -> FIR:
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


def _default_pad_length(b, a) -> int:
    """Long enough for the slowest pole's transient to die out (5 time constants)."""
    length = 3 * max(len(a), len(b))
    poles = np.roots(a) if len(a) > 1 else np.zeros(0)
    radius = np.max(np.abs(poles)) if poles.size else 0.0
    if 0.0 < radius < 1.0:
        length = max(length, int(np.ceil(-5.0 / np.log(radius))))
    return length


class _Discretisable(Filter):
    """Holds a discrete (b, a) or a continuous TransferFunction discretised at the trial's rate."""

    def _init_model(self, model, method):
        self.continuous, self.method = None, None
        self._num = self._den = self._period = None
        if isinstance(model, systems.TransferFunction):
            if model.lead != 0.0:
                raise ILCInputError("use TimeLead for a lead/delay; give the rational part here")
            self.continuous, self.method = model, method
            return
        if isinstance(model, systems.FIRFilter):
            model = model.to_transfer_function()
        if isinstance(model, systems.DiscreteTransferFunction):
            if model.shift != 0:
                raise ILCInputError("use TimeLead for the shift; give the rational part here")
            self._num, self._den, self._period = model.num, model.den, model.sample_period
            return
        try:
            numerator, denominator = model
        except (TypeError, ValueError):
            raise ILCInputError(f"expected (b, a), a DiscreteTransferFunction or a TransferFunction, "
                                f"got {type(model).__name__}") from None
        checked = systems.DiscreteTransferFunction(numerator, denominator, 1.0)
        self._num, self._den = checked.num, checked.den

    def coefficients(self, period):
        """(b, a) normalised to a0 = 1 at ``period`` (cached per period)."""
        cache = self.__dict__.setdefault("_coefficient_cache", {})
        if period not in cache:
            cache.clear()
            cache[period] = self._coefficients(period)
        return cache[period]

    def sos(self, period):
        cache = self.__dict__.setdefault("_sos_cache", {})
        if period not in cache:
            cache.clear()
            cache[period] = scipy.signal.tf2sos(*self.coefficients(period))
        return cache[period]

    def _coefficients(self, period):
        if self.continuous is not None:
            model = self.continuous.discretize(period, self.method)
            num, den = model.num, model.den
        else:
            if self._period is not None and not np.isclose(self._period, period, rtol=1e-9, atol=0):
                raise ILCInputError(f"filter designed for sample_period {self._period} s, used at {period} s")
            num, den = self._num, self._den
        return num / den[0], den / den[0]

    def _causal_response(self, freqs, period):
        b, a = self.coefficients(period)
        return scipy.signal.freqz(b, a, worN=freqs, fs=1.0 / period)[1]


class ZeroPhaseIIR(_Discretisable):
    """Forward-backward IIR (sosfiltfilt) on a padded record: zero phase, |H|^2 magnitude.

    ``model`` is (b, a), a DiscreteTransferFunction, or a continuous TransferFunction
    discretised at the trial's rate by ``method``. The response returned is |H(e^{jwT})|^2,
    real and non-negative: the magnitude is squared because the filter runs twice.
    """

    def __init__(self, model, padding: str = DEFAULT_PADDING, pad_length=None, method: str = "bilinear"):
        self._init_model(model, method)
        self.padding = check_padding(padding)
        self.pad_length = None if pad_length is None else int(pad_length)

    def _apply(self, series, period):
        b, a = self.coefficients(period)
        pad = self.pad_length if self.pad_length is not None else _default_pad_length(b, a)
        if self.pad_length is None and self.padding in ("reflect", "reflect_odd"):
            pad = min(pad, series.shape[0] - 1)  # a reflection cannot reach past the other end
        padded = pad_series(series, pad, pad, self.padding)
        out = scipy.signal.sosfiltfilt(self.sos(period), padded, axis=0, padtype=None)
        return out[pad: pad + series.shape[0]]

    def _response(self, freqs, period):
        return np.abs(self._causal_response(freqs, period)) ** 2 + 0j

    def describe(self):
        return {"type": "ZeroPhaseIIR", "padding": self.padding, "pad_length": self.pad_length,
                "method": self.method}


class CausalIIR(_Discretisable):
    """One causal pass (lfilter), e.g. the 1989 beta = 1/(1 + 0.008 s) as implemented on line.

    ``initial='constant'`` starts in steady state at the first sample (the past held at
    u[0], as for an arm at rest); ``'zero'`` starts from rest at zero.
    """

    def __init__(self, model, initial: str = "constant", method: str = "bilinear"):
        self._init_model(model, method)
        if initial not in ("constant", "zero"):
            raise ILCInputError(f"initial must be 'constant' or 'zero', got {initial!r}")
        self.initial = initial

    def _apply(self, series, period):
        b, a = self.coefficients(period)
        if self.initial == "zero" or max(len(a), len(b)) == 1:
            return scipy.signal.lfilter(b, a, series, axis=0)
        zi = scipy.signal.lfilter_zi(b, a)[:, None] * series[0][None, :]
        return scipy.signal.lfilter(b, a, series, axis=0, zi=zi)[0]

    def _response(self, freqs, period):
        return self._causal_response(freqs, period)

    def _lifted(self, n_samples, period):
        b, a = self.coefficients(period)
        impulse = scipy.signal.lfilter(b, a, np.r_[1.0, np.zeros(n_samples - 1)])
        matrix = scipy.linalg.toeplitz(impulse, np.zeros(n_samples))
        if self.initial == "constant":
            # steady state at u[0]: the unrecorded past equals u[0], adding the impulse
            # response's tail beyond each sample to column 0.
            matrix[:, 0] += np.sum(b) / np.sum(a) - np.cumsum(impulse)
        return matrix

    def describe(self):
        return {"type": "CausalIIR", "initial": self.initial, "method": self.method}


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
            return np.where(freqs > 0, 0.5 * period * (1 + z_inverse) / (1 - z_inverse), np.inf + 0j)

    def _lifted(self, n_samples, period):
        matrix = np.tril(np.full((n_samples, n_samples), period))
        matrix[:, 0] = 0.5 * period
        np.fill_diagonal(matrix, 0.5 * period)
        matrix[0, 0] = 0.0
        return matrix


class Cascade(Filter):
    """Apply ``filters`` one after the other; responses multiply, lifted matrices too."""

    def __init__(self, *filters):
        if not filters:
            raise ILCInputError("Cascade needs at least one filter")
        self.filters = tuple(as_filter(item) for item in filters)

    def _apply(self, series, period):
        for item in self.filters:
            series = item._apply(series, period)
        return series

    def _response(self, freqs, period):
        response = np.ones(freqs.shape, dtype=complex)
        for item in self.filters:
            response = response * item._response(freqs, period)
        return response

    def _lifted(self, n_samples, period):
        matrix = self.filters[0]._lifted(n_samples, period)
        for item in self.filters[1:]:
            matrix = item._lifted(n_samples, period) @ matrix
        return matrix

    def describe(self):
        return {"type": "Cascade", "filters": [item.describe() for item in self.filters]}


class ParallelSum(Filter):
    def __init__(self, *filters):
        if not filters:
            raise ILCInputError("ParallelSum needs at least one filter")
        self.filters = tuple(as_filter(item) for item in filters)

    def _apply(self, series, period):
        return sum(item._apply(series, period) for item in self.filters)

    def _response(self, freqs, period):
        return sum(item._response(freqs, period) for item in self.filters)

    def _lifted(self, n_samples, period):
        return sum(item._lifted(n_samples, period) for item in self.filters)

    def describe(self):
        return {"type": "ParallelSum", "filters": [item.describe() for item in self.filters]}


def as_filter(obj) -> Filter:
    """A Filter for ``obj``: scalars become gains, FIRFilter a FIR with the default padding,
    DiscreteTransferFunction a causal IIR (plus its shift as a time lead), a continuous
    TransferFunction a causal discretised IIR (bilinear) plus its lead."""
    if isinstance(obj, Filter):
        return obj
    if isinstance(obj, numbers.Real) and not isinstance(obj, bool):
        return Gain(obj)
    if isinstance(obj, systems.FIRFilter):
        return FIR(obj)
    if isinstance(obj, systems.DiscreteTransferFunction):
        if obj.is_fir:
            return FIR(obj.to_fir()) if obj.shift >= 0 else Cascade(
                FIR(obj.num / obj.den[0], sample_period=obj.sample_period),
                TimeLead(obj.shift * obj.sample_period))
        rational = CausalIIR(systems.DiscreteTransferFunction(obj.num, obj.den, obj.sample_period))
        return rational if obj.shift == 0 else Cascade(rational, TimeLead(obj.shift * obj.sample_period))
    if isinstance(obj, systems.TransferFunction):
        rational = CausalIIR(systems.TransferFunction(obj.num, obj.den))
        return rational if obj.lead == 0.0 else Cascade(rational, TimeLead(obj.lead))
    raise ILCInputError(f"cannot use a {type(obj).__name__} as a filter")


def zero_phase(model, padding: str = DEFAULT_PADDING, pad_length=None, method: str = "bilinear") -> Filter:
    """Zero-phase application: an FIR with symmetric use of its taps' origin, or filtfilt for an IIR."""
    if isinstance(model, systems.FIRFilter):
        return FIR(model, padding=padding)
    return ZeroPhaseIIR(model, padding=padding, pad_length=pad_length, method=method)


def wcam(order: int = 1, repeats: int = 1, weights=None, padding: str = DEFAULT_PADDING) -> Filter:
    """Weighted Centred Arithmetic Mean, De Luca-Ulivi 1992 eq. (12), (21), applied ``repeats`` times.

    Order n averages u(k-n) .. u(k+n) with weights (a_n .. a_1, a_0, a_1 .. a_n)/(2n+1); the
    default a_i = 1 gives y(k) = (u(k-1) + u(k) + u(k+1))/3 for n = 1, response
    (1 + 2 cos wT)/3 per pass (real). Each pass pads the record again, as repeated
    application does.
    """
    if int(order) != order or order < 1 or int(repeats) != repeats or repeats < 1:
        raise ILCInputError(f"wcam: order and repeats must be positive whole numbers, got {order!r}, {repeats!r}")
    order, repeats = int(order), int(repeats)
    weights = np.ones(order + 1) if weights is None else systems._coefficients("weights", weights)
    if weights.size != order + 1:
        raise ILCInputError(f"wcam: weights must be a_0 .. a_{order} ({order + 1} values), got {weights.size}")
    taps = np.r_[weights[:0:-1], weights] / (2 * order + 1)
    one_pass = FIR(taps, origin=order, padding=padding)
    return one_pass if repeats == 1 else Cascade(*([one_pass] * repeats))


def time_lead(seconds, padding: str = DEFAULT_PADDING, interpolation: str = "exact") -> TimeLead:
    return TimeLead(seconds, padding=padding, interpolation=interpolation)


def window_values(window: str, n_taps: int, definition: str = "oppenheim_schafer") -> np.ndarray:
    """Window samples. 'oppenheim_schafer' Hann/Hamming/Blackman have no zero end points
    (numpy.hanning(n + 2)[1:-1] for Hann, as in Kavli's Table 2); 'scipy' is
    scipy.signal.get_window(window, n_taps, fftbins=False) (Hann with zero ends, like firwin)."""
    if definition == "scipy":
        return scipy.signal.get_window(window, n_taps, fftbins=False)
    if definition != "oppenheim_schafer":
        raise ILCInputError(f"window definition must be 'oppenheim_schafer' or 'scipy', got {definition!r}")
    shapes = {"hann": np.hanning, "hanning": np.hanning, "hamming": np.hamming, "blackman": np.blackman}
    if window == "rectangular" or window == "boxcar":
        return np.ones(n_taps)
    if window not in shapes:
        raise ILCInputError(f"window must be one of {sorted(shapes) + ['rectangular']}, got {window!r}")
    return shapes[window](n_taps + 2)[1:-1]


def windowed_sinc_design(cutoff_hz, n_taps, sample_period, window: str = "hann",
                         definition: str = "oppenheim_schafer") -> systems.FIRFilter:
    """Centred windowed-sinc low pass with unit DC gain, as a systems.FIRFilter."""
    period = check_sample_period(sample_period)
    if int(n_taps) != n_taps or n_taps < 1 or n_taps % 2 == 0:
        raise ILCInputError(f"n_taps must be an odd positive whole number (zero phase), got {n_taps!r}")
    n_taps = int(n_taps)
    nyquist = 0.5 / period
    if not np.isfinite(cutoff_hz) or not 0.0 < cutoff_hz < nyquist:
        raise ILCInputError(f"cutoff_hz must be in (0, {nyquist}) Hz, got {cutoff_hz!r}")
    relative = 2.0 * cutoff_hz * period  # cut-off as a fraction of Nyquist
    centre = (n_taps - 1) // 2
    ideal = relative * np.sinc(relative * (np.arange(n_taps) - centre))
    taps = ideal * window_values(window, n_taps, definition)
    return systems.FIRFilter(taps / np.sum(taps), period, origin=centre)


def windowed_sinc_lowpass(cutoff_hz, n_taps, sample_period, window: str = "hann",
                          definition: str = "oppenheim_schafer", padding: str = DEFAULT_PADDING) -> FIR:
    """Zero-phase FIR low pass, Kavli 1992 Table 2 style (27 taps, 5 Hz at 100 Hz by default window)."""
    return FIR(windowed_sinc_design(cutoff_hz, n_taps, sample_period, window, definition), padding=padding)
