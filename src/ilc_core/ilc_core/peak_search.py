"""Peaks and bands of a frequency response between the points of its grid.

The grid (``frequency_grid``) puts points where the models change quickly; here every local
maximum the grid shows is refined to the true maximum by a bounded 1-D search between its two
neighbours (``scipy.optimize.minimize_scalar``, bounded Brent), and the edges of the bands where
the magnitude exceeds a threshold are the roots of magnitude - threshold between grid points
(``scipy.optimize.brentq``), not the grid cells around them. A refined peak that rises above
the threshold between two grid points below it opens a band of its own.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, List, Optional

import numpy as np
import scipy.optimize
import scipy.signal

# Frequencies are refined to this fraction of the frequency (at least _MIN_TOLERANCE_HZ). The
# location of a smooth maximum is not defined much better than sqrt(machine epsilon) ~ 1.5e-8
# relative (the value is flat there), so 1e-7 is what it deserves; the value itself is then
# exact to rounding (its error is second order in the location's).
RELATIVE_TOLERANCE = 1e-7
_MIN_TOLERANCE_HZ = 1e-12
# A local maximum below this magnitude decides nothing (the unit circle and the margin are
# ~1): rounding noise on a contraction of 1e-13 would otherwise yield thousands of "peaks".
PEAK_FLOOR = 1e-3
MAX_REFINED_PEAKS = 200

Magnitude = Callable[[np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class RefinedPeak:
    """A local maximum of the magnitude: where, how high, and to what tolerance in frequency."""

    frequency_hz: float
    value: float
    tolerance_hz: float
    refined: bool = True  # False: the grid point itself (no response to search between points)

    def to_dict(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "value": self.value,
                "tolerance_hz": self.tolerance_hz}


def _tolerance(frequency: float) -> float:
    return max(RELATIVE_TOLERANCE * abs(frequency), _MIN_TOLERANCE_HZ)


def _scalar(magnitude: Magnitude, frequency: float) -> float:
    value = float(np.asarray(magnitude(np.array([frequency])))[0])
    return value if np.isfinite(value) else np.inf


def local_maxima(values: np.ndarray, floor: float = PEAK_FLOOR) -> np.ndarray:
    """Indices of the grid's local maxima at or above ``floor`` (plateaus once, both ends
    included when they are maxima), the global maximum always among them."""
    values = np.asarray(values, dtype=float)
    finite = np.where(np.isfinite(values), values, np.finfo(float).max)
    if finite.size == 1:
        return np.zeros(1, dtype=int)
    interior, _ = scipy.signal.find_peaks(finite)
    ends = [index for index, neighbour in ((0, 1), (finite.size - 1, finite.size - 2))
            if finite[index] >= finite[neighbour]]
    candidates = np.unique(np.r_[interior, ends, int(np.argmax(finite))]).astype(int)
    keep = candidates[(finite[candidates] >= floor) | (candidates == int(np.argmax(finite)))]
    if keep.size > MAX_REFINED_PEAKS:  # keep the highest: the others decide nothing
        keep = np.sort(keep[np.argsort(finite[keep])[-MAX_REFINED_PEAKS:]])
    return keep


def refine_peaks(magnitude: Optional[Magnitude], freqs_hz: np.ndarray, values: np.ndarray,
                 floor: float = PEAK_FLOOR) -> List[RefinedPeak]:
    """Every local maximum of ``values`` on ``freqs_hz`` at or above ``floor``, refined between
    its grid neighbours when ``magnitude`` (frequencies -> |response|) is given."""
    freqs = np.asarray(freqs_hz, dtype=float)
    values = np.asarray(values, dtype=float)
    peaks = []
    for index in local_maxima(values, floor):
        grid_value = float(values[index]) if np.isfinite(values[index]) else np.inf
        if magnitude is None or freqs.size == 1 or not np.isfinite(grid_value):
            peaks.append(RefinedPeak(float(freqs[index]), grid_value, 0.0, refined=False))
            continue
        low, high = freqs[max(index - 1, 0)], freqs[min(index + 1, freqs.size - 1)]
        tolerance = _tolerance(freqs[index])
        result = scipy.optimize.minimize_scalar(lambda f: -_scalar(magnitude, f),
                                                bounds=(low, high), method="bounded",
                                                options={"xatol": tolerance})
        # bounded Brent never evaluates the bounds themselves: a maximum at an end of the
        # range (0 Hz, Nyquist) is the grid point
        if np.isfinite(result.fun) and -result.fun > grid_value:
            peaks.append(RefinedPeak(float(result.x), float(-result.fun), tolerance))
        else:
            peaks.append(RefinedPeak(float(freqs[index]), grid_value, tolerance))
    return peaks


def _crossing(magnitude: Optional[Magnitude], threshold: float, f_low, v_low, f_high,
              v_high) -> float:
    if magnitude is None or not (np.isfinite(v_low) and np.isfinite(v_high)):
        if not (np.isfinite(v_low) and np.isfinite(v_high)) or v_high == v_low:
            return float(f_low if np.isfinite(v_low) else f_high)
        return float(f_low + (threshold - v_low) / (v_high - v_low) * (f_high - f_low))
    try:
        # a crossing is well conditioned (unlike a maximum's location): find it to rounding
        return float(scipy.optimize.brentq(lambda f: _scalar(magnitude, f) - threshold, f_low,
                                           f_high, xtol=_MIN_TOLERANCE_HZ,
                                           rtol=4 * np.finfo(float).eps))
    except ValueError:  # the grid value and the response evaluated alone differ in the last bit
        return _crossing(None, threshold, f_low, v_low, f_high, v_high)


def bands_above(magnitude: Optional[Magnitude], freqs_hz: np.ndarray, values: np.ndarray,
                threshold: float, peaks=()) -> list:
    """[[low_hz, high_hz], ...] where the magnitude exceeds ``threshold``: edges by root finding
    on ``magnitude`` (linear interpolation without one), refined ``peaks`` taken as points."""
    freqs = np.asarray(freqs_hz, dtype=float)
    values = np.asarray(values, dtype=float)
    if len(peaks):
        freqs = np.r_[freqs, [peak.frequency_hz for peak in peaks]]
        values = np.r_[values, [peak.value for peak in peaks]]
        order = np.argsort(freqs, kind="stable")
        freqs, values = freqs[order], values[order]
    above = values > threshold
    bands = []
    start = None
    for index in range(freqs.size):
        if above[index] and start is None:
            start = freqs[0] if index == 0 else _crossing(magnitude, threshold, freqs[index - 1],
                                                          values[index - 1], freqs[index],
                                                          values[index])
        if start is not None and (index == freqs.size - 1 or not above[index + 1]):
            end = freqs[index] if index == freqs.size - 1 else _crossing(
                magnitude, threshold, freqs[index], values[index], freqs[index + 1],
                values[index + 1])
            bands.append([float(start), float(end)])
            start = None
    return bands
