"""An identified loop with its uncertainty: the ARX model, and per frequency the relative radius of
a disc around it that holds the true loop (``ilc identify --out``, read back as
``plant.identified``).

The radius where the data inform the loop is

    r(f) = |G - G_model| / |G_model| + 3 standard errors of it

both estimated from the model's simulation error on the trials (the residuals seen per frequency,
``from_trials.model_error``): the model's miss of the data, and the noise's share of that
estimate (the random error, as Bendat & Piersol eq. 9.90 gives it for H1). Where the data do
not inform the loop the loop is unknown: a design must then hold for any phase and a gain up to
``unknown_gain_factor`` times the model's (a resonance the data never saw).
Below the lowest informed line the radius of that line holds: the loop is smooth there and the
lines are as low as the excitation's period allows.
"""

from __future__ import annotations

import dataclasses
from typing import Dict, List, Tuple

import numpy as np
import scipy.ndimage

from .. import systems
from ..amplitude_phase_window import AmplitudePhaseWindow
from ..trial import ILCInputError
from .from_trials import LearnedSignal, TrialsIdentification

STANDARD_ERRORS = 3.0
NEIGHBOUR_LINES = 2
ERROR_POINTS = 120
# No loop is known better than this, however clean the data: it drifts with temperature, payload
# and pose, and a design keeps this much room even on a noise-free simulation.
MINIMUM_RADIUS = 0.01
UNKNOWN_GAIN_FACTOR = 10.0     # 20 dB: a resonance up to 10x the model where the data are silent


@dataclasses.dataclass(frozen=True)
class IdentifiedJointLoop:
    joint: str
    a: Tuple[float, ...]                  # ARX denominator [1, a1, ...]
    b: Tuple[float, ...]                  # ARX numerator from lag ``delay``
    delay: int
    sample_period: float
    frequencies_hz: np.ndarray            # where the data inform the loop (ascending, > 0)
    relative_radius: np.ndarray           # r there
    # the earliest trial's tracking error: spectral density on log-spaced frequencies (the design's
    # weight: what there is to learn where)
    error_frequencies_hz: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    error_psd: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))

    def model(self) -> systems.DiscreteTransferFunction:
        return systems.DiscreteTransferFunction(np.r_[np.zeros(self.delay), self.b], self.a,
                                                self.sample_period)

    def informed_bands(self) -> List[tuple]:
        """Runs of informed lines (a gap wider than twice the line spacing ends a band)."""
        f = self.frequencies_hz
        if not f.size:
            return []
        spacing = np.min(np.diff(f)) if f.size > 1 else f[0]
        breaks = np.flatnonzero(np.diff(f) > 2.0 * spacing + 1e-12)
        starts, stops = np.r_[0, breaks + 1], np.r_[breaks, f.size - 1]
        return [(float(f[start]), float(f[stop])) for start, stop in zip(starts, stops)]

    def radius_at(self, freqs_hz) -> np.ndarray:
        """r at any frequencies: interpolated inside an informed band, that of the lowest line
        below it, inf (unknown) elsewhere."""
        freqs = np.asarray(freqs_hz, dtype=float)
        radius = np.full(freqs.shape, np.inf)
        for low, high in self.informed_bands():
            inside = (freqs >= low - 1e-12) & (freqs <= high + 1e-12)
            radius[inside] = np.interp(freqs[inside], self.frequencies_hz, self.relative_radius)
        if self.frequencies_hz.size:
            below = freqs < self.frequencies_hz[0]
            radius[below] = self.relative_radius[0]
        return radius

    def gain_and_phase_limits(self, freqs_hz, unknown_gain_factor: float = UNKNOWN_GAIN_FACTOR):
        """The window around the model: gain factors [1 - r, 1 + r], phase +- asin(r) degrees, and
        [0, unknown_gain_factor] with any phase where the loop is unknown."""
        radius = self.radius_at(freqs_hz)
        known = np.isfinite(radius) & (radius < 1.0)
        gain_low = np.where(known, 1.0 - np.minimum(radius, 1.0), 0.0)
        gain_high = np.where(np.isfinite(radius),
                             1.0 + np.minimum(radius, unknown_gain_factor - 1.0),
                             unknown_gain_factor)
        phase = np.where(known, np.degrees(np.arcsin(np.minimum(radius, 1.0))), 180.0)
        return gain_low, gain_high, phase

    def window(self, freqs_hz,
               unknown_gain_factor: float = UNKNOWN_GAIN_FACTOR) -> AmplitudePhaseWindow:
        freqs = systems.check_frequencies(freqs_hz)
        gain_low, gain_high, phase = self.gain_and_phase_limits(freqs, unknown_gain_factor)
        return AmplitudePhaseWindow.around(self.model(), freqs, (gain_low, gain_high),
                                           (-phase, phase))


@dataclasses.dataclass(frozen=True)
class IdentifiedLoop:
    signal: LearnedSignal
    joints: Dict[str, IdentifiedJointLoop]
    unknown_gain_factor: float = UNKNOWN_GAIN_FACTOR
    source: str = ""                      # the bags it came from, for the record

    def to_parameters(self) -> dict:
        """The ``plant.identified`` section (flat-list values only: ROS parameters hold no nested
        lists)."""
        section = {"signal": self.signal.value, "joints": list(self.joints), "unknown_gain_factor":
                   float(self.unknown_gain_factor), "source": self.source}
        for joint, loop in self.joints.items():
            section[joint] = {"a": [float(value) for value in loop.a],
                              "b": [float(value) for value in loop.b], "delay": int(loop.delay),
                              "sample_period": float(loop.sample_period),
                              "frequency_hz": [float(value) for value in loop.frequencies_hz],
                              "relative_radius": [float(value) for value in loop.relative_radius],
                              "error_frequency_hz": [float(value)
                                                     for value in loop.error_frequencies_hz],
                              "error_psd": [float(value) for value in loop.error_psd]}
        return section


def identified_loop(result: TrialsIdentification, unknown_gain_factor: float = UNKNOWN_GAIN_FACTOR,
                    source: str = "") -> IdentifiedLoop:
    """The loop of ``result`` with its uncertainty radius, per joint; refused for a joint whose
    data determine no model or inform no band."""
    joints = {}
    for name, joint in result.joints.items():
        if joint.model is None or not joint.informed_bands:
            raise ILCInputError(f"identification: the data inform no model of {name}'s loop (no "
                                f"band where the coherence reaches {result.minimum_coherence:g}): "
                                "nothing to design from")
        estimate = joint.estimate
        informed = estimate.informed(result.minimum_coherence) & (estimate.frequencies > 0)
        frequencies = estimate.frequencies[informed]
        radius = joint.model_miss + STANDARD_ERRORS * joint.model_miss_error
        # the hann window spreads each line's estimate over its neighbours: so is each line's bound
        radius = scipy.ndimage.maximum_filter1d(np.where(informed & np.isfinite(radius), radius,
                                                         0.0),
                                                2 * NEIGHBOUR_LINES + 1)
        radius = np.maximum(radius[informed], MINIMUM_RADIUS)
        model = joint.model
        positive = estimate.frequencies > 0
        error_frequencies = np.unique(np.round(np.geomspace(estimate.frequencies[positive][0],
                                                            estimate.frequencies[-1],
                                                            ERROR_POINTS), 9))
        error_psd = np.interp(error_frequencies, estimate.frequencies, joint.first_error_psd)
        joints[name] = IdentifiedJointLoop(name, tuple(model.a.tolist()), tuple(model.b.tolist()),
                                           model.delay, model.sample_period, frequencies, radius,
                                           error_frequencies, error_psd)
    return IdentifiedLoop(result.signal, joints, unknown_gain_factor, source)
