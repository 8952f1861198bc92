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
first; ``a + b`` adds outputs. Their operands are filters or numbers: ``as_filter`` makes a
filter of a model (a TransferFunction, DiscreteTransferFunction or FIRFilter) first.
"""

from __future__ import annotations

import numbers

import numpy as np
import scipy.signal

from . import systems
from .filter_base import Cascade, Filter, Gain, ParallelSum
from .fir_filters import END_POLICIES, FIR, CumulativeIntegral, Derivative, TimeLead
from .iir_filters import CausalIIR, ZeroPhaseIIR, _default_pad_length  # noqa: F401 (bench uses it)
from .padding import (DEFAULT_PADDING, PADDINGS, check_n_samples, check_padding, check_series,
                      pad_series)
from .systems import check_sample_period
from .trial import ILCInputError

__all__ = ["PADDINGS", "DEFAULT_PADDING", "END_POLICIES", "Filter", "Gain", "FIR", "TimeLead",
           "ZeroPhaseIIR", "CausalIIR", "Derivative", "CumulativeIntegral", "Cascade",
           "ParallelSum", "as_filter", "zero_phase", "wcam", "time_lead", "window_values",
           "windowed_sinc_design", "windowed_sinc_lowpass", "pad_series", "check_padding",
           "check_series", "check_n_samples"]


def as_filter(obj) -> Filter:
    """A Filter for ``obj``, as a law applies it.

    Parameters
    ----------
    obj : Filter, float, systems.FIRFilter, systems.DiscreteTransferFunction or
          systems.TransferFunction
        A Filter is returned as it is; a number becomes a Gain, an FIRFilter a FIR with the
        default padding, a DiscreteTransferFunction a causal IIR (plus its shift as a time
        lead), a continuous TransferFunction a causal discretised IIR (bilinear) plus its lead.

    Returns
    -------
    Filter

    Raises
    ------
    ILCInputError
        Anything else.
    """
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
        return (rational if obj.shift == 0
                else Cascade(rational, TimeLead(obj.shift * obj.sample_period)))
    if isinstance(obj, systems.TransferFunction):
        rational = CausalIIR(systems.TransferFunction(obj.num, obj.den))
        return rational if obj.lead == 0.0 else Cascade(rational, TimeLead(obj.lead))
    raise ILCInputError(f"cannot use a {type(obj).__name__} as a filter")


def zero_phase(model, padding: str = DEFAULT_PADDING, pad_length=None,
               method: str = "bilinear") -> Filter:
    """Zero-phase application of ``model``.

    Parameters
    ----------
    model : systems.FIRFilter or transfer function
        An FIR (applied about its taps' origin) or an IIR (applied forward and backward,
        filtfilt: response |H|^2).
    padding : str, optional
        One of ``PADDINGS``; default ``DEFAULT_PADDING``.
    pad_length : int, optional
        Samples padded at each end of an IIR (default: from its slowest pole).
    method : str, optional
        How a continuous IIR is discretised (default 'bilinear').

    Returns
    -------
    Filter
        A FIR or a ZeroPhaseIIR.
    """
    if isinstance(model, systems.FIRFilter):
        return FIR(model, padding=padding)
    return ZeroPhaseIIR(model, padding=padding, pad_length=pad_length, method=method)


def wcam(order: int = 1, repeats: int = 1, weights=None, padding: str = DEFAULT_PADDING) -> Filter:
    """Weighted Centred Arithmetic Mean, De Luca-Ulivi 1992 eq. (12), (21), applied ``repeats``
    times.

    Order n averages u(k-n) .. u(k+n) with weights (a_n .. a_1, a_0, a_1 .. a_n)/(2n+1); the
    default a_i = 1 gives y(k) = (u(k-1) + u(k) + u(k+1))/3 for n = 1, response
    (1 + 2 cos wT)/3 per pass (real). Each pass pads the record again, as repeated
    application does.

    Parameters
    ----------
    order : int, optional
        n >= 1 (default 1).
    repeats : int, optional
        Passes >= 1 (default 1).
    weights : array_like, optional
        a_0 .. a_n (n + 1 values); default all 1.
    padding : str, optional
        One of ``PADDINGS``.

    Returns
    -------
    Filter
        One FIR pass, or a Cascade of ``repeats`` of them.
    """
    if int(order) != order or order < 1 or int(repeats) != repeats or repeats < 1:
        raise ILCInputError("wcam: order and repeats must be positive whole numbers, got "
                            f"{order!r}, {repeats!r}")
    order, repeats = int(order), int(repeats)
    weights = np.ones(order + 1) if weights is None else systems._coefficients("weights", weights)
    if weights.size != order + 1:
        raise ILCInputError(f"wcam: weights must be a_0 .. a_{order} ({order + 1} values), got "
                            f"{weights.size}")
    taps = np.r_[weights[:0:-1], weights] / (2 * order + 1)
    one_pass = FIR(taps, origin=order, padding=padding)
    return one_pass if repeats == 1 else Cascade(*([one_pass] * repeats))


def time_lead(seconds, padding: str = DEFAULT_PADDING, interpolation: str = "exact") -> TimeLead:
    """y(t) = u(t + seconds), the end of the trial padded; a ``TimeLead``.

    Parameters
    ----------
    seconds : float
        The lead (negative: a delay).
    padding : str, optional
        One of ``PADDINGS``.
    interpolation : str, optional
        'exact' (default) or how a lead between samples is interpolated (``TimeLead``).

    Returns
    -------
    TimeLead
    """
    return TimeLead(seconds, padding=padding, interpolation=interpolation)


def window_values(window: str, n_taps: int, definition: str = "oppenheim_schafer") -> np.ndarray:
    """Window samples.

    Parameters
    ----------
    window : str
        'hann' ('hanning'), 'hamming', 'blackman' or 'rectangular' ('boxcar'); with
        definition 'scipy', any ``scipy.signal.get_window`` name.
    n_taps : int
        Number of samples.
    definition : {'oppenheim_schafer', 'scipy'}, optional
        'oppenheim_schafer' (default) windows have no zero end points (numpy.hanning(n +
        2)[1:-1] for Hann, as in Kavli's Table 2); 'scipy' is scipy.signal.get_window(window,
        n_taps, fftbins=False) (Hann with zero ends, like firwin).

    Returns
    -------
    numpy.ndarray, shape (n_taps,)
    """
    if definition == "scipy":
        return scipy.signal.get_window(window, n_taps, fftbins=False)
    if definition != "oppenheim_schafer":
        raise ILCInputError("window definition must be 'oppenheim_schafer' or 'scipy', got "
                            f"{definition!r}")
    shapes = {"hann": np.hanning, "hanning": np.hanning, "hamming": np.hamming,
              "blackman": np.blackman}
    if window == "rectangular" or window == "boxcar":
        return np.ones(n_taps)
    if window not in shapes:
        raise ILCInputError(f"window must be one of {sorted(shapes) + ['rectangular']}, got "
                            f"{window!r}")
    return shapes[window](n_taps + 2)[1:-1]


def windowed_sinc_design(cutoff_hz, n_taps, sample_period, window: str = "hann",
                         definition: str = "oppenheim_schafer") -> systems.FIRFilter:
    """Centred windowed-sinc low pass with unit DC gain.

    Parameters
    ----------
    cutoff_hz : float
        In (0, Nyquist).
    n_taps : int
        Odd (zero phase).
    sample_period : float
        s.
    window, definition : str, optional
        As ``window_values`` takes them (default Hann, 'oppenheim_schafer').

    Returns
    -------
    systems.FIRFilter
        Taps centred on the origin, summing to 1.
    """
    period = check_sample_period(sample_period)
    if int(n_taps) != n_taps or n_taps < 1 or n_taps % 2 == 0:
        raise ILCInputError("n_taps must be an odd positive whole number (zero phase), got "
                            f"{n_taps!r}")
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
                          definition: str = "oppenheim_schafer",
                          padding: str = DEFAULT_PADDING) -> FIR:
    """Zero-phase FIR low pass, Kavli 1992 Table 2 style (27 taps, 5 Hz at 100 Hz there).

    Parameters
    ----------
    cutoff_hz, n_taps, sample_period, window, definition
        As ``windowed_sinc_design`` takes them.
    padding : str, optional
        One of ``PADDINGS``.

    Returns
    -------
    FIR
        The designed low pass as a filter.
    """
    return FIR(windowed_sinc_design(cutoff_hz, n_taps, sample_period, window, definition),
               padding=padding)
