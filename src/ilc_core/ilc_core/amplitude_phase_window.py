"""Kavli's amplitude/phase windows (section 4.2, Fig. 4): bounds on a plant per frequency.

A window holds, per frequency of a grid, the gain in [gain_low, gain_high] and the phase in
degrees in [phase_low_deg, phase_high_deg]; its extreme combinations are the four corners. A
window built from models (``around``, ``envelope``) can also be evaluated between its grid
points (``corners_at``, ``interior_at``), so the certificate can refine a corner's peak as it
refines a model's: the models are evaluated there, each phase taken on the branch the grid's
unwrapped phase passes through.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Mapping, Optional, Tuple

import numpy as np

from . import systems
from .trial import ILCInputError

# freqs -> (gain_low, gain_high, phase_low_deg, phase_high_deg), each an array over freqs
LimitsAt = Callable[[np.ndarray], Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]


def _limits(name, limits, freqs):
    low, high = limits
    arrays = []
    for value in (low, high):
        array = value(freqs) if callable(value) else value
        array = np.broadcast_to(np.asarray(array, dtype=float), freqs.shape).copy()
        if not np.all(np.isfinite(array)):
            raise ILCInputError(f"{name}: window limits contain NaN or infinite values")
        arrays.append(array)
    if np.any(arrays[0] > arrays[1]):
        raise ILCInputError(f"{name}: lower limit above upper limit")
    return arrays


def _off_grid_limits(name, limits, grid, grid_values):
    """A limit as a function of frequency: a callable as given, an array over the grid
    interpolated, a scalar constant."""
    def at(freqs):
        low, high = limits
        values = []
        for value, on_grid in zip((low, high), grid_values):
            if callable(value):
                values.append(np.broadcast_to(np.asarray(value(freqs), dtype=float), freqs.shape))
            else:
                values.append(np.interp(freqs, grid, on_grid))
        return values
    return at


def _phase_on_branch(response: np.ndarray, freqs: np.ndarray, grid: np.ndarray,
                     grid_phase_deg: np.ndarray):
    """Phase (degrees) of ``response`` at ``freqs`` on the branch the grid's unwrapped phase
    takes."""
    guide = np.interp(freqs, grid, grid_phase_deg)
    phase = np.degrees(np.angle(response))
    return phase + 360.0 * np.round((guide - phase) / 360.0)


@dataclasses.dataclass
class AmplitudePhaseWindow:
    """Per-frequency bounds on a plant: gain in [gain_low, gain_high], phase in degrees in
    [phase_low_deg, phase_high_deg] (Kavli Fig. 4). Extreme combinations are the four corners.
    ``limits_at`` (optional) evaluates the same limits at any frequency."""

    freqs_hz: np.ndarray
    gain_low: np.ndarray
    gain_high: np.ndarray
    phase_low_deg: np.ndarray
    phase_high_deg: np.ndarray
    limits_at: Optional[LimitsAt] = dataclasses.field(default=None, repr=False, compare=False)

    @classmethod
    def around(cls, nominal, freqs_hz, gain_factor=(1.0, 1.0), phase_deg=(0.0, 0.0),
               sample_period=None):
        """Window around a nominal model: gain times [lo, hi], phase plus [lo, hi] degrees;
        limits are scalars, arrays over ``freqs_hz`` or callables of frequency."""
        freqs = systems.check_frequencies(freqs_hz)
        response = systems.frequency_response(nominal, freqs, sample_period)
        gain_lo, gain_hi = _limits("gain_factor", gain_factor, freqs)
        if np.any(gain_lo < 0):
            raise ILCInputError("gain_factor: must be >= 0")
        phase_lo, phase_hi = _limits("phase_deg", phase_deg, freqs)
        phase = np.degrees(np.unwrap(np.angle(response)))
        # an evaluated response exists on the grid only
        if not isinstance(nominal, (np.ndarray, list)):
            gains_at = _off_grid_limits("gain_factor", gain_factor, freqs, (gain_lo, gain_hi))
            phases_at = _off_grid_limits("phase_deg", phase_deg, freqs, (phase_lo, phase_hi))

            def limits_at(at):
                value = systems.frequency_response(nominal, at, sample_period)
                low, high = gains_at(at)
                phase_low, phase_high = phases_at(at)
                centre = _phase_on_branch(value, at, freqs, phase)
                return (np.abs(value) * low, np.abs(value) * high,
                        centre + phase_low, centre + phase_high)
        else:
            limits_at = None
        return cls(freqs, np.abs(response) * gain_lo, np.abs(response) * gain_hi, phase + phase_lo,
                   phase + phase_hi, limits_at)

    @classmethod
    def envelope(cls, models: Mapping, freqs_hz, sample_period=None):
        """Smallest window containing every model of ``models`` (unwrapped phases)."""
        freqs = systems.check_frequencies(freqs_hz)
        if not models:
            raise ILCInputError("envelope: no models given")
        responses = np.array([systems.frequency_response(model, freqs, sample_period)
                              for model in models.values()])
        gains = np.abs(responses)
        phases = np.degrees(np.unwrap(np.angle(responses), axis=1))
        # keep every model on the same branch as the first at the lowest frequency
        phases -= 360.0 * np.round((phases[:, :1] - phases[:1, :1]) / 360.0)
        if not any(isinstance(model, (np.ndarray, list)) for model in models.values()):
            def limits_at(at):
                values = [systems.frequency_response(model, at, sample_period)
                          for model in models.values()]
                off_gains = np.abs(np.array(values))
                off_phases = np.array([_phase_on_branch(value, at, freqs, grid_phase)
                                       for value, grid_phase in zip(values, phases)])
                return off_gains.min(0), off_gains.max(0), off_phases.min(0), off_phases.max(0)
        else:
            limits_at = None
        return cls(freqs, gains.min(0), gains.max(0), phases.min(0), phases.max(0), limits_at)

    def widened(self, gain_factor: float = 1.0, phase_deg: float = 0.0) -> "AmplitudePhaseWindow":
        """The window with gains divided/multiplied by ``gain_factor`` and phases -/+
        ``phase_deg``."""
        if gain_factor < 1.0 or phase_deg < 0.0:
            raise ILCInputError("widen by a gain factor >= 1 and a phase >= 0, got "
                                f"{gain_factor!r}, {phase_deg!r}")
        if self.limits_at is not None:
            inner = self.limits_at

            def limits_at(at):
                gain_low, gain_high, phase_low, phase_high = inner(at)
                return (gain_low / gain_factor, gain_high * gain_factor,
                        phase_low - phase_deg, phase_high + phase_deg)
        else:
            limits_at = None
        return AmplitudePhaseWindow(self.freqs_hz, self.gain_low / gain_factor,
                                    self.gain_high * gain_factor, self.phase_low_deg - phase_deg,
                                    self.phase_high_deg + phase_deg, limits_at)

    @staticmethod
    def _corners(gain_low, gain_high, phase_low, phase_high) -> dict:
        result = {}
        for gain_name, gain in (("max gain", gain_high), ("min gain", gain_low)):
            for phase_name, phase in (("max phase", phase_high), ("min phase", phase_low)):
                result[f"window corner ({gain_name}, {phase_name})"] = (
                    gain * np.exp(1j * np.radians(phase)))
        return result

    def corners(self) -> dict:
        return self._corners(self.gain_low, self.gain_high, self.phase_low_deg,
                             self.phase_high_deg)

    def corners_at(self, freqs_hz) -> Optional[dict]:
        """The corners at any frequencies, or None when the window exists on its grid only."""
        if self.limits_at is None:
            return None
        return self._corners(*self.limits_at(systems.check_frequencies(freqs_hz)))

    @staticmethod
    def _interior(gain_low, gain_high, phase_low, phase_high, n_gain, n_phase):
        gain_fraction = np.linspace(0.0, 1.0, n_gain)[:, None, None]
        phase_fraction = np.linspace(0.0, 1.0, n_phase)[None, :, None]
        gains = gain_low + gain_fraction * (gain_high - gain_low)
        phases = phase_low + phase_fraction * (phase_high - phase_low)
        return (gains * np.exp(1j * np.radians(phases))).reshape(-1, np.size(gain_low))

    def interior(self, n_gain: int = 5, n_phase: int = 13) -> np.ndarray:
        """Responses on an n_gain x n_phase grid spanning the window, shape
        (n_gain*n_phase, n_freqs)."""
        return self._interior(self.gain_low, self.gain_high, self.phase_low_deg,
                              self.phase_high_deg, n_gain, n_phase)

    def interior_at(self, freqs_hz, n_gain: int = 5, n_phase: int = 13) -> Optional[np.ndarray]:
        if self.limits_at is None:
            return None
        return self._interior(*self.limits_at(systems.check_frequencies(freqs_hz)), n_gain,
                              n_phase)
