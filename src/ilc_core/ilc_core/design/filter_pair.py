"""Learning filters from an identified loop, with a margin over its whole uncertainty.

The filter-pair laws (De Luca-Paesano-Ulivi's alpha/beta, reference learning, Kavli's L/B) all
contract as |B - L w| per frequency. The design takes Kavli's structure, L = alpha0 e^{sT} B:

    B  = a zero-phase Butterworth of order n at cut-off f_c (forward and backward: |H|^2, real)
    L  = alpha0 x a time lead T (De Luca & Ulivi 1992) x B

so that |B - L w| = B |1 - alpha0 e^{jwT} w|: nothing is learned where B forgets, and the lead
cancels the loop's phase lag where it is known. Over the identified window (a disc of relative
radius r' around the model, r' the distance of the window's farthest corner, so the certificate's
amplitude/phase window lies inside it) the worst contraction is

    B (|1 - c| + |c| r'),   c = alpha0 e^{jwT} w_model,   and B (1 + alpha0 G |w_model|) where unknown.

Among (alpha0, T, f_c) with that worst contraction <= margin at every frequency, the design takes
the one that learns most in five trials: per frequency the model predicts |B (1 - c)|^5 + the
converged error |1 - B| / |1 - B + B c| of the error left (the learned signal and the tracking
error follow the same iteration per frequency), and weighted by the spectrum of the earliest
trial's tracking error (what there is to learn where) this is the RMS ratio predicted after five
trials. Its learning bandwidth, the highest frequency to which that error
stays below 1 %, is reported with it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict

import numpy as np

from ilc_core.identification.identified_loop import IdentifiedJointLoop, IdentifiedLoop
from ilc_core.trial import ILCInputError

CONVERGED_ERROR = 0.01       # the bandwidth is where the error left after LEARNING_TRIALS stays below 1 %
LEARNING_TRIALS = 5
MAX_LEAD = 0.2               # s: the leads tried, 0 .. MAX_LEAD


@dataclasses.dataclass(frozen=True)
class FilterPairDesign:
    joint: str
    gain: float                   # alpha0
    lead: float                   # T, s (a whole number of samples)
    cutoff_hz: float              # f_c of B (its -6 dB point: B = 1/2)
    order: int                    # Butterworth order n of the forward pass
    bandwidth_hz: float           # error left after LEARNING_TRIALS below 1 % up to here (on the model)
    predicted_ratio: float        # predicted RMS tracking error after LEARNING_TRIALS / trial 1
    worst_contraction: float      # over the window and all frequencies (<= margin)

    def butterworth_den(self) -> list:
        """The analog Butterworth denominator of the forward pass, powers of s descending."""
        # |H|^2 = 1 / (1 + (f / f_c)^2n): H's -3 dB point is B's -6 dB point
        omega = 2.0 * math.pi * self.cutoff_hz
        poles = omega * np.exp(1j * np.pi * (2 * np.arange(1, self.order + 1) + self.order - 1) / (2 * self.order))
        den = np.real(np.poly(poles)) / omega ** self.order
        return [float(value) for value in den]


def memory_filter_response(freqs_hz: np.ndarray, cutoff_hz: float, order: int, sample_period: float) -> np.ndarray:
    """B on the unit circle: the bilinear Butterworth's |H|^2 (frequencies pre-warped as it is)."""
    warped = np.tan(np.pi * freqs_hz * sample_period) / (np.pi * sample_period)
    return 1.0 / (1.0 + (warped / cutoff_hz) ** (2 * order))


def _corner_radius(radius: np.ndarray) -> np.ndarray:
    """The distance (relative) of the window's farthest corner, (1 + r) e^{j asin r}, from 1."""
    bounded = np.minimum(radius, 1.0)
    angle = np.arcsin(bounded)
    return np.abs(1.0 - (1.0 + bounded) * np.exp(1j * angle))


def design_grid(loop: IdentifiedJointLoop) -> np.ndarray:
    nyquist = 0.5 / loop.sample_period
    grid = np.r_[np.logspace(-2, np.log10(nyquist * 0.999), 600), loop.frequencies_hz]
    return np.unique(grid)


def design_joint(loop: IdentifiedJointLoop, margin: float, unknown_gain_factor: float, order: int = 2,
                 lead: bool = True) -> FilterPairDesign:
    freqs = design_grid(loop)
    model = loop.model().frequency_response(freqs)
    radius = loop.radius_at(freqs)
    known = np.isfinite(radius)
    spread = np.where(known, _corner_radius(np.where(known, radius, 0.0)), 0.0)
    dc = abs(model[0])
    if not np.isfinite(dc) or dc <= 0:
        raise ILCInputError(f"design: the identified loop of {loop.joint} has no gain at low frequencies")
    gains = np.linspace(0.1, 1.5, 29) / dc
    leads = np.unique(np.round(np.linspace(0.0, MAX_LEAD, 26 if lead else 1) / loop.sample_period)) * loop.sample_period
    cutoffs = np.logspace(-1, np.log10(0.4 / loop.sample_period), 120)
    omega = 2.0 * np.pi * freqs
    weight = _weight(loop, freqs)
    best, best_key = None, None   # best_key: the predicted ratio
    for period_lead in leads:
        rotated = model * np.exp(1j * omega * period_lead)
        for gain in gains:
            c = gain * rotated
            # the worst |1 - alpha0 e^{jwT} w| over the window, per frequency
            worst_inner = np.where(known, np.abs(1.0 - c) + np.abs(c) * spread, 1.0 + gain * unknown_gain_factor *
                                   np.abs(model))
            memory = memory_filter_response(freqs[None, :], cutoffs[:, None], order, loop.sample_period)
            worst = memory * worst_inner[None, :]
            feasible = worst.max(axis=1) <= margin
            if not feasible.any():
                continue
            converged = np.abs(1.0 - memory) / np.abs(1.0 - memory + memory * c[None, :])
            # what is left after LEARNING_TRIALS trials, per frequency, on the model
            left = np.abs(memory * (1.0 - c[None, :])) ** LEARNING_TRIALS + converged
            predicted = np.sqrt((left ** 2 * weight[None, :]).sum(axis=1) / weight.sum())
            for index in np.flatnonzero(feasible):
                if best_key is None or predicted[index] < best_key:
                    best_key = predicted[index]
                    best = FilterPairDesign(loop.joint, float(gain), float(period_lead), float(cutoffs[index]), order,
                                            _band_from_zero(freqs, left[index] < CONVERGED_ERROR),
                                            float(predicted[index]), float(worst[index].max()))
    if best is None:
        raise ILCInputError(f"design: no gain, lead and cut-off keep |B - L w| <= {margin:g} over the identified "
                            f"window of {loop.joint}: the loop is too uncertain (identify with more or longer trials)")
    return best


def _weight(loop: IdentifiedJointLoop, freqs: np.ndarray) -> np.ndarray:
    """Per design frequency, the share of the earliest trial's tracking error it stands for (its
    spectral density times the grid's spacing); flat when the identification recorded none."""
    spacing = np.gradient(freqs)
    if not loop.error_psd.size:
        return spacing
    return np.interp(freqs, loop.error_frequencies_hz, loop.error_psd, left=loop.error_psd[0], right=0.0) * spacing


def _band_from_zero(freqs: np.ndarray, holds: np.ndarray) -> float:
    """The highest frequency up to which ``holds`` is true from the lowest one (0 if it is not there)."""
    if not holds[0]:
        return 0.0
    failing = np.flatnonzero(~holds)
    return float(freqs[failing[0] - 1] if failing.size else freqs[-1])


def design_filter_pairs(identified: IdentifiedLoop, margin: float, order: int = 2,
                        lead: bool = True) -> Dict[str, FilterPairDesign]:
    if not 0.0 < margin <= 1.0:
        raise ILCInputError(f"design: the margin must lie in (0, 1], got {margin}")
    return {joint: design_joint(loop, margin, identified.unknown_gain_factor, order, lead)
            for joint, loop in identified.joints.items()}
