"""Nonparametric frequency response from repeated trials: the H1 estimate with its coherence.

Between two trials of the same reference that played different memories, the reference and every
disturbance that repeats cancel in the differences: Δy = G Δu + (noise of both trials). Averaging
the cross and auto spectra over trial pairs and Welch segments (scipy.signal.csd / welch) gives
H1 = S_uy / S_uu and the coherence γ² = |S_uy|² / (S_uu S_yy). Where γ² is small the data do not
inform G; the random error of |H1| is about sqrt((1 - γ²) / (2 n γ²)) relative, for n averages
(Bendat & Piersol, Random Data, 4th ed., eq. 9.90).
"""

from __future__ import annotations

import dataclasses
from typing import Optional

import numpy as np
import scipy.signal

from .. import systems
from ..trial import ILCInputError
from .arx import paired_records

INPUT_FLOOR_DB = -40.0


@dataclasses.dataclass(frozen=True)
class FrequencyResponseEstimate:
    frequencies: np.ndarray      # Hz, 0 .. Nyquist
    response: np.ndarray         # complex H1
    coherence: np.ndarray        # 0 .. 1
    n_averages: int              # Welch segments over all records
    sample_period: float
    # the input's spectral density S_uu (summed over records)
    input_power: Optional[np.ndarray] = None

    def relative_error(self) -> np.ndarray:
        """The standard random error of |H1| relative to |H1| (inf where the coherence is 0)."""
        coherence = np.clip(self.coherence, 0.0, 1.0)
        with np.errstate(divide="ignore"):
            return np.sqrt((1.0 - coherence) / (2.0 * self.n_averages * coherence))

    def informed(self, minimum_coherence: float = 0.9,
                 input_floor_db: float = INPUT_FLOOR_DB) -> np.ndarray:
        """Where the data inform the response: the coherence at least ``minimum_coherence``, and
        the input within ``input_floor_db`` of its strongest line. The second matters on quiet data
        (a simulation without noise is coherent everywhere): a frequency the excitation reaches
        only by leakage is not one the design should rely on."""
        informed = self.coherence >= minimum_coherence
        if self.input_power is not None and np.any(self.input_power > 0):
            informed &= (self.input_power
                         >= np.max(self.input_power) * 10.0 ** (input_floor_db / 10.0))
        return informed


def estimate_frequency_response(inputs, outputs, sample_period: float,
                                segment_length: Optional[int] = None,
                                window: str = "hann") -> FrequencyResponseEstimate:
    """H1 and coherence of ``outputs`` against ``inputs`` (one series or a list, e.g. trial
    differences).

    ``segment_length`` (default: the shortest record) sets the frequency resolution, 1 / (segment
    length x sample period); shorter segments average more and resolve less. ``window`` is
    scipy.signal's: "boxcar" for an excitation periodic in the segment (no leakage at its lines).
    """
    period = systems.check_sample_period(sample_period)
    records = paired_records(inputs, outputs)
    shortest = min(u.size for u, _ in records)
    length = shortest if segment_length is None else int(segment_length)
    if length < 8 or length > shortest:
        raise ILCInputError(f"identification: segment length {length} must lie in 8 .. {shortest} "
                            "(the shortest record)")
    options = dict(fs=1.0 / period, nperseg=length, noverlap=length // 2, window=window,
                   detrend=False)
    cross = auto_u = auto_y = 0.0
    averages = 0
    for u, y in records:
        if not np.any(u != u[0]):
            raise ILCInputError("identification: an input record never changes (no memory change "
                                "between the trials?): nothing to identify")
        frequencies, s_uy = scipy.signal.csd(u, y, **options)
        cross = cross + s_uy
        auto_u = auto_u + scipy.signal.welch(u, **options)[1]
        auto_y = auto_y + scipy.signal.welch(y, **options)[1]
        averages += 1 + max(0, (u.size - length) // (length - length // 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        response = np.where(auto_u > 0, cross / auto_u, np.nan)
        coherence = np.where((auto_u > 0) & (auto_y > 0), np.abs(cross) ** 2 / (auto_u * auto_y),
                             0.0)
    return FrequencyResponseEstimate(frequencies, response, np.clip(coherence, 0.0, 1.0), averages,
                                     period, np.asarray(auto_u))
