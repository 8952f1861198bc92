"""IIR filters applied off-line: causal (as on line) or forward-backward (zero phase)."""

from __future__ import annotations

import numpy as np
import scipy.signal

from . import systems
from .filter_base import Filter
from .padding import DEFAULT_PADDING, check_padding, pad_series
from .trial import ILCInputError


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
            raise ILCInputError("expected (b, a), a DiscreteTransferFunction or a "
                                f"TransferFunction, got {type(model).__name__}") from None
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
            if self._period is not None and not np.isclose(self._period, period, rtol=1e-9,
                                                           atol=0):
                raise ILCInputError(f"filter designed for sample_period {self._period} s, used at "
                                    f"{period} s")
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

    Parameters
    ----------
    model : (b, a), systems.DiscreteTransferFunction, systems.FIRFilter or
            systems.TransferFunction
        The filter H, without a lead or shift (use TimeLead for those).
    padding : str, optional
        One of ``PADDINGS``.
    pad_length : int, optional
        Samples padded at each end; None (default): five time constants of the slowest pole.
    method : str, optional
        How a continuous model is discretised (default 'bilinear').
    """

    def __init__(self, model, padding: str = DEFAULT_PADDING, pad_length=None,
                 method: str = "bilinear"):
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

    Parameters
    ----------
    model : (b, a), systems.DiscreteTransferFunction, systems.FIRFilter or
            systems.TransferFunction
        The filter, without a lead or shift (use TimeLead for those).
    initial : {'constant', 'zero'}, optional
        'constant' (default) starts in steady state at the first sample (the past held at
        u[0], as for an arm at rest); 'zero' starts from rest at zero.
    method : str, optional
        How a continuous model is discretised (default 'bilinear').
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
