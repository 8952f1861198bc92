"""The excitation of an identification trial: a seeded random-phase multisine added to the memory.

A multisine of period T has lines at every multiple of 1/T inside its band, each of the same
amplitude and a random phase from the seed. It repeats every T, so Welch segments of length T
(``ilc identify --segment T``) see whole periods, and its crest factor (peak / RMS) is lowered by
iterated clipping with the spectrum restored (Van der Ouderaa, Schoukens, Renneboog, IEEE Trans.
Instrum. Meas. 37(2), 1988): for the same peak, more power at every line. The signal is then
scaled to the requested peak and faded in and out over ``ramp`` seconds, so that the arm never
sees a step. ``Excitation.signal`` regenerates it exactly from the few numbers a bag records.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import math
from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

from ..trial import INJECTION_EFFORT, ILCInputError

CLIPPING_ITERATIONS = 30
EFFORT_FRACTION = 0.02        # default peak: 2 % of each joint's effort limit
CUSTOM_DATA_KEY = "ilc.excitation"


class ExcitationKind(enum.Enum):
    NONE = "none"
    MULTISINE = "multisine"


@dataclasses.dataclass(frozen=True)
class Excitation:
    """A multisine per joint: peak ``amplitude`` (the memory's unit), lines in ``band_hz`` at every
    multiple of 1 / ``period``; joint j draws its phases from seed ``seed + j``."""

    kind: ExcitationKind
    # peak per joint, N m (effort memory) or rad (reference memory)
    amplitude: Tuple[float, ...]
    band_hz: Tuple[float, float] = (0.5, 20.0)
    period: float = 2.0               # s: the frequency resolution is 1 / period
    seed: int = 1
    ramp: float = 0.25                # s of raised-cosine fade in and out

    def __post_init__(self):
        if not isinstance(self.kind, ExcitationKind):
            object.__setattr__(self, "kind", ExcitationKind(self.kind))
        amplitude = tuple(float(value) for value in self.amplitude)
        if not all(np.isfinite(amplitude)) or any(value < 0.0 for value in amplitude):
            raise ILCInputError("excitation amplitude must be finite and >= 0 per joint, got "
                                f"{list(amplitude)}")
        low, high = (float(value) for value in self.band_hz)
        if not 0.0 <= low < high:
            raise ILCInputError(f"excitation band must be 0 <= low < high Hz, got [{low:g}, "
                                f"{high:g}]")
        if not self.period > 0.0 or self.ramp < 0.0:
            raise ILCInputError("excitation period must be > 0 s and ramp >= 0 s, got "
                                f"{self.period!r}, {self.ramp!r}")
        if int(self.seed) < 0:
            raise ILCInputError(f"excitation seed must be >= 0, got {self.seed}")
        object.__setattr__(self, "amplitude", amplitude)
        object.__setattr__(self, "band_hz", (low, high))
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def enabled(self) -> bool:
        return (self.kind is not ExcitationKind.NONE
                and any(value > 0.0 for value in self.amplitude))

    def lines_hz(self, sample_period: float) -> np.ndarray:
        """The excited frequencies: multiples of 1 / period in the band, below Nyquist."""
        low, high = self.band_hz
        nyquist = 0.5 / sample_period
        first, last = (int(np.ceil(low * self.period - 1e-9)),
                       int(np.floor(min(high, nyquist) * self.period + 1e-9)))
        lines = np.arange(max(first, 1), last + 1) / self.period
        return lines[lines < nyquist]

    def check_sampling(self, sample_period: float) -> None:
        """Refuse a band or a period that ``sample_period`` cannot play, naming the parameter."""
        low, high = self.band_hz
        nyquist = 0.5 / sample_period
        if high > nyquist:
            raise ILCInputError(f"parameter 'excitation.band_hz' [{low:g}, {high:g}] Hz reaches "
                                f"above the Nyquist frequency {nyquist:g} Hz of the "
                                f"{sample_period:g} s control period")
        samples = self.period / sample_period
        if abs(samples - round(samples)) > 1e-9 * samples or round(samples) < 4:
            raise ILCInputError(f"parameter 'excitation.period' {self.period:g} s is not a whole "
                                f"number (>= 4) of {sample_period:g} s control periods")
        if not self.lines_hz(sample_period).size:
            raise ILCInputError(f"parameter 'excitation.band_hz' [{low:g}, {high:g}] Hz holds no "
                                f"multiple of 1 / excitation.period = {1.0 / self.period:g} Hz")

    def signal(self, n_samples: int, sample_period: float,
               n_joints: Optional[int] = None) -> np.ndarray:
        """The excitation, shape (n_samples, n_joints); zeros when it is disabled."""
        n_joints = len(self.amplitude) if n_joints is None else int(n_joints)
        if n_joints != len(self.amplitude):
            raise ILCInputError(f"excitation has {len(self.amplitude)} amplitudes for {n_joints} "
                                "joints")
        values = np.zeros((int(n_samples), n_joints))
        if not self.enabled:
            return values
        self.check_sampling(sample_period)
        period_samples = int(round(self.period / sample_period))
        lines = self.lines_hz(sample_period)
        bins = np.rint(lines * self.period).astype(int)
        envelope = _fade(int(n_samples), sample_period, self.ramp)
        for joint, peak in enumerate(self.amplitude):
            if peak > 0.0:
                one_period = low_crest_multisine(period_samples, bins, self.seed + joint)
                repeated = np.resize(one_period, int(n_samples))
                values[:, joint] = peak * envelope * repeated
        return values

    def to_json(self) -> str:
        return json.dumps({"kind": self.kind.value, "amplitude": list(self.amplitude),
                           "band_hz": list(self.band_hz), "period": self.period, "seed": self.seed,
                           "ramp": self.ramp})

    @classmethod
    def from_json(cls, text: str) -> "Excitation":
        try:
            data = json.loads(text)
            return cls(ExcitationKind(data["kind"]), tuple(data["amplitude"]),
                       tuple(data["band_hz"]), float(data["period"]), int(data["seed"]),
                       float(data.get("ramp", 0.25)))
        except (ValueError, KeyError, TypeError) as error:
            raise ILCInputError(f"excitation record {text!r} cannot be read: {error}") from None


@dataclasses.dataclass(frozen=True)
class ExcitationSchedule:
    """Which trials carry the excitation: those in ``trials``, or every trial when it is empty."""

    excitation: Excitation
    trials: Tuple[int, ...] = ()

    def applies_to(self, trial_index: int) -> bool:
        return self.excitation.enabled and (not self.trials or int(trial_index) in self.trials)


def low_crest_multisine(n_samples: int, bins: Sequence[int], seed: int) -> np.ndarray:
    """One period (n_samples) of equal-amplitude lines at DFT ``bins``, random phases from
    ``seed``, crest factor lowered by clipping; peak 1."""
    rng = np.random.default_rng(seed)
    spectrum = np.zeros(n_samples // 2 + 1, dtype=complex)
    spectrum[bins] = np.exp(1j * rng.uniform(0.0, 2.0 * np.pi, len(bins)))
    wanted = np.abs(spectrum)
    signal = np.fft.irfft(spectrum, n_samples)
    for _ in range(CLIPPING_ITERATIONS):
        level = 0.9 * np.max(np.abs(signal))
        clipped = np.clip(signal, -level, level)
        phases = np.angle(np.fft.rfft(clipped))
        signal = np.fft.irfft(wanted * np.exp(1j * phases), n_samples)
    return signal / np.max(np.abs(signal))


def crest_factor(signal: np.ndarray) -> float:
    return float(np.max(np.abs(signal)) / np.sqrt(np.mean(np.square(signal))))


def _fade(n_samples: int, sample_period: float, ramp: float) -> np.ndarray:
    envelope = np.ones(n_samples)
    width = min(int(round(ramp / sample_period)), n_samples // 2)
    if width > 0:
        rise = 0.5 - 0.5 * np.cos(np.pi * np.arange(width) / width)
        envelope[:width], envelope[n_samples - width:] = rise, rise[::-1]
    return envelope


def safe_amplitude(injection: str, effort_limit: Optional[Sequence[float]],
                   kp: Optional[Sequence[float]], n_joints: int,
                   fraction: float = EFFORT_FRACTION) -> Tuple[float, ...]:
    """The default peak per joint when ``excitation.amplitude`` is not given: ``fraction`` of the
    effort limit, as an effort (effort memories) or as the reference offset whose P action it is
    (position-reference memories: over kp). Refused, asking for excitation.amplitude, when there is
    no finite limit for every joint or, for a reference memory, no positive P gain."""
    unit = "N m" if injection == INJECTION_EFFORT else "rad"
    limits = None if effort_limit is None else tuple(float(value) for value in effort_limit)
    if limits is None or len(limits) != n_joints or any(math.isinf(limit) for limit in limits):
        raise ILCInputError("parameter 'excitation.amplitude' is not given (0.0) and "
                            "controller.effort_limit does not bound every joint, so no safe "
                            "default can be derived from it: give excitation.amplitude (the peak "
                            f"per joint, {unit})")
    effort = tuple(fraction * limit for limit in limits)
    if injection == INJECTION_EFFORT:
        return effort
    gains = () if kp is None else tuple(float(gain) for gain in kp)
    if len(gains) != n_joints or any(not gain > 0.0 for gain in gains):
        raise ILCInputError("parameter 'excitation.amplitude' is not given (0.0) and "
                            f"controller.kp {list(gains)} holds no positive gain per joint to "
                            "turn the effort limit into a reference offset: give "
                            "excitation.amplitude (rad per joint)")
    return tuple(peak / gain for peak, gain in zip(effort, gains))


def excitation_of_recording(custom_data: Mapping[str, str]) -> Optional[Excitation]:
    """The excitation a bag's metadata records, or None for a trial without one."""
    text = custom_data.get(CUSTOM_DATA_KEY, "")
    if not text:
        return None
    excitation = Excitation.from_json(text)
    return excitation if excitation.enabled else None
