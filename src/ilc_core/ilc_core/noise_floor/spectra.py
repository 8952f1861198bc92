"""The spectral arithmetic of the floor estimate: Welch densities, frequency bands, and the
degrees of freedom a band's power has in one trial.

Why these choices:

* Welch (``scipy.signal.welch``, Hann, 50 % overlap, no detrending: the mean of a trial's error is
  part of what does not repeat when the start pose varies) with segments of half the trial, so 3
  segments. The estimate averages over trial pairs as well, so the variance of few segments
  matters less than resolution: a Welch bin is a Hann kernel 4 bins wide, and a band whose edge
  is a few bins from a steep part of the spectrum takes in (or loses) a share of its neighbour's
  power (measured: +7 % in the octave above a 2nd-order noise's corner with octaves 4 bins wide,
  under 1.5 % at 16).
* Octave bands from the Nyquist frequency down, the lowest band from 0 Hz: a loop's sensitivity
  and a learning filter change by decades, so equal-ratio bands see where the non-repeating power
  sits with a few numbers. The octaves stop where an octave would be narrower than 16 bins (32 / T
  Hz: 3.6 Hz on the 9 s 1989 trial, whose lowest band is then 0 to 4.9 Hz).
* One trial's degrees of freedom in a bin: a stationary Gaussian signal of duration T observed
  through a bandwidth B has 2 B T of them (the time-bandwidth product; B T at 0 Hz). A band's,
  over bins of unequal power, by Satterthwaite: (sum P)^2 / sum(P^2 / nu). Welch's estimate of a
  band has fewer, as its windows weight the trial's samples unequally (g(t), the sum of the
  segments' squared windows): the efficiency (mean g)^2 / mean(g^2) times that (0.73 with 3
  segments); the time-domain mean square, which weights every sample alike, has them all.
  Welch's windows also weight the trial's first and last samples less, so a start-pose transient
  shows less in the bands than in the total.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence, Tuple

import numpy as np
from scipy import signal

from ilc_core.trial import ILCInputError

MIN_SAMPLES = 16          # fewer samples than this in a trial give no spectrum worth a band
SEGMENTS_PER_TRIAL = 2    # Welch segment = n_samples / this
MIN_OCTAVE_BINS = 16      # an octave band is at least this many Welch bins wide
MAX_OCTAVES = 12


def segment_length(n_samples: int) -> int:
    return max(MIN_SAMPLES // 2, int(n_samples) // SEGMENTS_PER_TRIAL)


@dataclasses.dataclass(frozen=True)
class SpectralGrid:
    """The Welch frequency grid of a trial length and the bins of each band."""

    sample_period: float
    n_samples: int
    frequencies: np.ndarray           # (n_freq,) Hz
    bin_width: float                  # Hz
    bin_dof: np.ndarray               # (n_freq,) one trial's degrees of freedom per bin
    welch_efficiency: float           # the share of them Welch's estimate of a band keeps
    bands_hz: Tuple[Tuple[float, float], ...]
    band_of_bin: np.ndarray           # (n_freq,) int: the band each bin belongs to

    @classmethod
    def build(cls, sample_period: float, n_samples: int,
              bands_hz: Sequence[Sequence[float]] = ()) -> "SpectralGrid":
        if n_samples < MIN_SAMPLES:
            raise ILCInputError(f"a trial of {n_samples} samples is too short for a noise floor "
                                f"estimate (at least {MIN_SAMPLES})")
        nperseg = segment_length(n_samples)
        frequencies = np.fft.rfftfreq(nperseg, sample_period)
        bin_width = 1.0 / (nperseg * sample_period)
        duration = n_samples * sample_period
        bin_dof = np.full(frequencies.shape, 2.0 * bin_width * duration)
        bin_dof[0] = bin_width * duration   # a real signal's 0 Hz bin has half the freedom
        nyquist = 0.5 / sample_period
        bands = (tuple((float(lo), float(hi)) for lo, hi in bands_hz) if len(bands_hz)
                 else default_bands_hz(nyquist, bin_width))
        band_of_bin = np.full(frequencies.shape, -1)
        for index, (lo, hi) in enumerate(bands):
            last = index == len(bands) - 1
            inside = (frequencies >= lo) & ((frequencies <= hi) if last else (frequencies < hi))
            band_of_bin[inside & (band_of_bin < 0)] = index
        empty = [bands[b] for b in range(len(bands)) if not np.any(band_of_bin == b)]
        if empty:
            raise ILCInputError(f"noise floor bands {empty} Hz hold no frequency of the "
                                f"{bin_width:.4g} Hz grid of a {n_samples}-sample trial")
        return cls(sample_period, int(n_samples), frequencies, bin_width, bin_dof,
                   welch_efficiency(n_samples, nperseg), bands, band_of_bin)

    def density(self, series: np.ndarray) -> np.ndarray:
        """One-sided power spectral density (unit^2/Hz) of ``series`` (..., n_samples, n_joints)
        along the samples: shape (..., n_freq, n_joints)."""
        nperseg = segment_length(self.n_samples)
        _, psd = signal.welch(series, fs=1.0 / self.sample_period, window="hann",
                              nperseg=nperseg, noverlap=nperseg // 2, detrend=False,
                              scaling="density", axis=-2)
        return psd

    def band_sums(self, per_bin: np.ndarray) -> np.ndarray:
        """(..., n_freq, n_joints) summed over each band's bins: (..., n_bands, n_joints)."""
        out = np.zeros(per_bin.shape[:-2] + (len(self.bands_hz), per_bin.shape[-1]))
        for index in range(len(self.bands_hz)):
            out[..., index, :] = per_bin[..., self.band_of_bin == index, :].sum(axis=-2)
        return out

    def band_dof(self, bin_power: np.ndarray) -> np.ndarray:
        """Satterthwaite's degrees of freedom in one trial, from the power in each bin
        (n_freq, n_joints): of each band's Welch power (n_bands rows), and of the trial's
        time-domain mean square (the last row): (n_bands + 1, n_joints)."""
        weight = np.square(bin_power) / self.bin_dof[:, None]
        power = np.vstack([self.band_sums(bin_power), bin_power.sum(axis=0, keepdims=True)])
        spread = np.vstack([self.band_sums(weight), weight.sum(axis=0, keepdims=True)])
        tiny = np.finfo(float).tiny
        # no power at all: as many degrees of freedom as the bins have (nothing to be unsure of)
        all_bins = np.broadcast_to(self.bin_dof[:, None], bin_power.shape)
        fallback = np.vstack([self.band_sums(all_bins), all_bins.sum(axis=0, keepdims=True)])
        dof = np.where(spread > tiny, np.square(power) / np.maximum(spread, tiny), fallback)
        dof[:-1] *= self.welch_efficiency
        return np.maximum(dof, 1.0)


def welch_efficiency(n_samples: int, nperseg: int) -> float:
    """(mean g)^2 / mean(g^2), g(t) the weight Welch's segments give sample t (the sum of their
    squared windows): the share of a broad band's degrees of freedom its estimate keeps."""
    window = signal.get_window("hann", nperseg)
    weight = np.zeros(int(n_samples))
    step = nperseg - nperseg // 2
    for start in range(0, int(n_samples) - nperseg + 1, step):
        weight[start:start + nperseg] += np.square(window)
    return float(np.mean(weight) ** 2 / np.mean(np.square(weight)))


def default_bands_hz(nyquist: float, bin_width: float) -> Tuple[Tuple[float, float], ...]:
    """Octaves down from ``nyquist`` while an octave is at least four bins wide, then one band
    from 0 Hz to the last octave's lower edge."""
    bands = []
    high = nyquist
    while len(bands) < MAX_OCTAVES and high / 2.0 >= MIN_OCTAVE_BINS * bin_width:
        bands.append((high / 2.0, high))
        high /= 2.0
    bands.append((0.0, high))
    return tuple(reversed(bands))


def effective_pairs(n_pairs: int) -> float:
    """How many independent trial pairs ``n_pairs`` consecutive differences are worth for a
    mean-square estimate: d_k = (n_k - n_{k-1}) / sqrt 2 and d_{k+1} share n_k (correlation -1/2),
    so their squares correlate by 1/4 (Gaussian), and the mean of N of them has the variance of
    N / (1 + 2 * 1/4 * (N - 1) / N) independent ones."""
    n = float(n_pairs)
    return n / (1.0 + 0.5 * (n - 1.0) / n) if n >= 1 else 0.0
