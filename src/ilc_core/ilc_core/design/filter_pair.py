"""Learning filters from an identified loop, with a margin over its whole uncertainty.

The filter-pair laws (De Luca-Paesano-Ulivi's alpha/beta, reference learning, Kavli's L/B) all
contract as |B - L w| per frequency. The design keeps Kavli's structure, L = (something) x B,
so that nothing is learned where B forgets:

    B  = a zero-phase Butterworth of order n at cut-off f_c (forward and backward: |H|^2, real)
    L  = gain x a time lead T x B         (form LEAD: De Luca & Ulivi's lead on the 1989 gain)
    L  = gain x B x P^-1                  (form INVERSE: Kavli's L = B P^-1, P^-1 the stable
                                           non-causal inverse of the identified ARX model)

and |B - L w| = B |1 - c w / w_model| with c = gain e^{jwT} w_model (LEAD) or c = gain (INVERSE).
Over the identified window (a disc of relative radius r' around the model, r' the distance of
the window's farthest corner, so the certificate's amplitude/phase window lies inside it) the
worst contraction is B (|1 - c| + |c| r'), and B (1 + |c| G) where the loop is unknown (gain up
to G times the model's, any phase).

Among all (form, gain, T, f_c) with that worst contraction <= margin at every frequency, the
design takes the one that learns most in five trials: per frequency the model predicts
|B (1 - c)|^5 + the converged error |1 - B| / |1 - B + B c| of the error left (the learned signal
and the tracking error follow the same iteration per frequency), and weighted by the spectrum of
the earliest trial's tracking error (what there is to learn where) this is the RMS ratio
predicted after five trials. Its learning bandwidth, the highest frequency to which that error
stays below 1 %, is reported with it.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Dict, Optional, Sequence

import numpy as np

from ilc_core.identification.identified_loop import IdentifiedJointLoop, IdentifiedLoop
from ilc_core.inverse_filter import StableInverse
from ilc_core.trial import ILCInputError

# the bandwidth is where the error left after LEARNING_TRIALS stays below 1 %
CONVERGED_ERROR = 0.01
LEARNING_TRIALS = 5
MAX_LEAD = 0.2               # s: the leads tried, 0 .. MAX_LEAD
MAX_INVERSE_GAIN = 1.2


class LearningForm(enum.Enum):
    LEAD = "lead"            # L = gain x time lead x B
    INVERSE = "inverse"      # L = gain x B x P^-1


@dataclasses.dataclass(frozen=True)
class FilterPairDesign:
    joint: str
    form: LearningForm
    gain: float
    lead: float                   # T, s (a whole number of samples; 0 for INVERSE)
    cutoff_hz: float              # f_c of B (its -6 dB point: B = 1/2)
    order: int                    # Butterworth order n of the forward pass
    # error left after LEARNING_TRIALS below 1 % up to here (on the model)
    bandwidth_hz: float
    predicted_ratio: float        # predicted RMS tracking error after LEARNING_TRIALS / trial 1
    worst_contraction: float      # over the window and all frequencies (<= margin)
    inverse: Optional[tuple] = None   # (a, b, delay) of the model P^-1 inverts (INVERSE)

    def butterworth_den(self) -> list:
        """The analog Butterworth denominator of the forward pass, powers of s descending."""
        # |H|^2 = 1 / (1 + (f / f_c)^2n): H's -3 dB point is B's -6 dB point
        omega = 2.0 * math.pi * self.cutoff_hz
        poles = omega * np.exp(1j * np.pi * (2 * np.arange(1, self.order + 1) + self.order - 1)
                               / (2 * self.order))
        den = np.real(np.poly(poles)) / omega ** self.order
        return [float(value) for value in den]


@dataclasses.dataclass(frozen=True)
class DesignCurves:
    """A design per frequency, for the plot: the nominal and worst contraction, B, the error left
    after 1..LEARNING_TRIALS trials and when converged, and the weight of each frequency."""

    freqs_hz: np.ndarray
    contraction: np.ndarray       # complex B (1 - c), on the model
    worst: np.ndarray             # over the window
    memory: np.ndarray            # B
    # (LEARNING_TRIALS, n): the error left after k trials, on the model
    left: np.ndarray
    converged: np.ndarray
    weight: np.ndarray
    known: np.ndarray             # where the data inform the loop


def memory_filter_response(freqs_hz: np.ndarray, cutoff_hz, order: int,
                           sample_period: float) -> np.ndarray:
    """B on the unit circle: the bilinear Butterworth's |H|^2 (frequencies pre-warped as it is)."""
    warped = np.tan(np.pi * freqs_hz * sample_period) / (np.pi * sample_period)
    return 1.0 / (1.0 + (warped / cutoff_hz) ** (2 * order))


def _corner_radius(radius: np.ndarray) -> np.ndarray:
    """The distance (relative) of the window's farthest corner, (1 + r) e^{j asin r}, from 1."""
    bounded = np.minimum(radius, 1.0)
    return np.abs(1.0 - (1.0 + bounded) * np.exp(1j * np.arcsin(bounded)))


class _Loop:
    """One joint's identified loop on the design grid."""

    def __init__(self, loop: IdentifiedJointLoop, unknown_gain_factor: float):
        nyquist = 0.5 / loop.sample_period
        self.loop = loop
        self.freqs = np.unique(np.r_[np.logspace(-2, np.log10(nyquist * 0.999), 600),
                                     loop.frequencies_hz])
        self.model = loop.model().frequency_response(self.freqs)
        radius = loop.radius_at(self.freqs)
        self.known = np.isfinite(radius)
        self.spread = np.where(self.known, _corner_radius(np.where(self.known, radius, 0.0)), 0.0)
        self.unknown_gain_factor = unknown_gain_factor
        self.weight = _weight(loop, self.freqs)

    def learning_terms(self, form: LearningForm, gain: float, lead: float) -> np.ndarray:
        """c = L w_model / B per frequency."""
        if form is LearningForm.INVERSE:
            return np.full(self.freqs.shape, gain, dtype=complex)
        return gain * self.model * np.exp(2j * np.pi * self.freqs * lead)

    def worst_inner(self, c: np.ndarray) -> np.ndarray:
        """The worst |1 - c w / w_model| over the window, per frequency."""
        return np.where(self.known, np.abs(1.0 - c) + np.abs(c) * self.spread,
                        1.0 + np.abs(c) * self.unknown_gain_factor)

    def curves(self, c: np.ndarray, memory: np.ndarray) -> tuple:
        converged = np.abs(1.0 - memory) / np.abs(1.0 - memory + memory * c)
        nominal = memory * (1.0 - c)
        return nominal, converged


def _weight(loop: IdentifiedJointLoop, freqs: np.ndarray) -> np.ndarray:
    """Per design frequency, the share of the earliest trial's tracking error it stands for (its
    spectral density times the grid's spacing); flat when the identification recorded none."""
    spacing = np.gradient(freqs)
    if not loop.error_psd.size:
        return spacing
    return np.interp(freqs, loop.error_frequencies_hz, loop.error_psd, left=loop.error_psd[0],
                     right=0.0) * spacing


def _band_from_zero(freqs: np.ndarray, holds: np.ndarray) -> float:
    """The highest frequency up to which ``holds`` is true from the lowest one (0 if it is not
    there)."""
    if not holds[0]:
        return 0.0
    failing = np.flatnonzero(~holds)
    return float(freqs[failing[0] - 1] if failing.size else freqs[-1])


def _invertible(loop: IdentifiedJointLoop) -> bool:
    try:
        StableInverse(loop.a, loop.b, loop.delay)
    except ILCInputError:
        return False
    return True


def design_joint(loop: IdentifiedJointLoop, margin: float, unknown_gain_factor: float,
                 order: int = 2, forms: Sequence[LearningForm] = tuple(LearningForm),
                 max_inverse_gain: float = MAX_INVERSE_GAIN) -> FilterPairDesign:
    grid = _Loop(loop, unknown_gain_factor)
    dc = abs(grid.model[0])
    if not np.isfinite(dc) or dc <= 0:
        raise ILCInputError(f"design: the identified loop of {loop.joint} has no gain at low "
                            "frequencies")
    cutoffs = np.logspace(-1, np.log10(0.4 / loop.sample_period), 120)
    memory = memory_filter_response(grid.freqs[None, :], cutoffs[:, None], order,
                                    loop.sample_period)
    candidates = []
    if LearningForm.LEAD in forms:
        leads = (np.unique(np.round(np.linspace(0.0, MAX_LEAD, 26) / loop.sample_period))
                 * loop.sample_period)
        candidates += [(LearningForm.LEAD, gain / dc, lead) for lead in leads
                       for gain in np.linspace(0.1, 1.5, 29)]
    if LearningForm.INVERSE in forms and _invertible(loop):
        candidates += [(LearningForm.INVERSE, gain, 0.0) for gain in np.linspace(0.1, 1.2, 23)
                       if gain <= max_inverse_gain + 1e-12]
    best, best_ratio = None, np.inf
    for form, gain, lead in candidates:
        c = grid.learning_terms(form, gain, lead)
        worst = memory * grid.worst_inner(c)[None, :]
        feasible = worst.max(axis=1) <= margin
        if not feasible.any():
            continue
        nominal, converged = grid.curves(c[None, :], memory)
        left = np.abs(nominal) ** LEARNING_TRIALS + converged
        predicted = np.sqrt((left ** 2 * grid.weight[None, :]).sum(axis=1) / grid.weight.sum())
        predicted = np.where(feasible, predicted, np.inf)
        index = int(np.argmin(predicted))
        if predicted[index] < best_ratio:
            best_ratio = predicted[index]
            best = FilterPairDesign(loop.joint, form, float(gain), float(lead),
                                    float(cutoffs[index]), order,
                                    _band_from_zero(grid.freqs, left[index] < CONVERGED_ERROR),
                                    float(predicted[index]), float(worst[index].max()),
                                    (loop.a, loop.b, loop.delay)
                                    if form is LearningForm.INVERSE else None)
    if best is None:
        raise ILCInputError(f"design: no gain, lead and cut-off keep |B - L w| <= {margin:g} over "
                            f"the identified window of {loop.joint}: the loop is too uncertain "
                            "(identify with more or longer trials)")
    return best


def design_curves(loop: IdentifiedJointLoop, design: FilterPairDesign,
                  unknown_gain_factor: float) -> DesignCurves:
    grid = _Loop(loop, unknown_gain_factor)
    c = grid.learning_terms(design.form, design.gain, design.lead)
    memory = memory_filter_response(grid.freqs, design.cutoff_hz, design.order, loop.sample_period)
    nominal, converged = grid.curves(c, memory)
    left = np.array([np.abs(nominal) ** k + converged for k in range(1, LEARNING_TRIALS + 1)])
    return DesignCurves(grid.freqs, nominal, memory * grid.worst_inner(c), memory, left, converged,
                        grid.weight, grid.known)


def design_filter_pairs(identified: IdentifiedLoop, margin: float, order: int = 2,
                        forms: Sequence[LearningForm] = tuple(LearningForm),
                        max_inverse_gain: Optional[Dict[str, float]] = None
                        ) -> Dict[str, FilterPairDesign]:
    """One design per joint; ``max_inverse_gain`` caps the inverse form's gain per joint (a retry
    after the lifted test found the trial's edges growing at a higher one)."""
    if not 0.0 < margin <= 1.0:
        raise ILCInputError(f"design: the margin must lie in (0, 1], got {margin}")
    caps = max_inverse_gain or {}
    return {joint: design_joint(loop, margin, identified.unknown_gain_factor, order, forms,
                                caps.get(joint, MAX_INVERSE_GAIN))
            for joint, loop in identified.joints.items()}
