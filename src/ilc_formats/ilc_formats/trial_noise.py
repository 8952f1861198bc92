"""The non-repeating part of a trial on a real arm, seeded: sensor noise, quantisation, a
band-limited disturbance torque and a start-pose error (the ``noise.*`` keys).

Written once here, below every package, because the engine (``ilc_core``) and the PyBullet
simulator (``sim_bridge``, which does not depend on ilc_core) must draw the same realisation from
the same keys. numpy only.

Trial k draws everything from ``numpy.random.default_rng([seed, k])``, in a fixed order that does
not depend on which parts are on (a zero std still draws, multiplied by 0): first the start
offsets (one per joint), then the disturbance's frequency jitter and coefficients, then the
sensor noise, row by row in the order :meth:`TrialNoise.measure` is called, each row the
position noise of every joint then the velocity noise of every joint. So one call on n rows
equals n calls on one row each, and the engine's vectorised loop, its stepwise loop and the
simulator's per-step loop see the same noise.

The disturbance is a zero-mean Gaussian process with a flat spectrum in its band, the sum of
random-phase sinusoids: per joint d(t) = sum_i a_i cos(2 pi f_i t) + b_i sin(2 pi f_i t), a_i,
b_i ~ N(0, sigma^2 / N) (a Rayleigh amplitude and a uniform phase each), so d(t) is Gaussian with
variance sigma^2 at every t, and it is evaluable at any time (the engine's samples and the
simulator's physics steps alike). The frequencies f_i lie one in each bin of width
``COMPONENT_SPACING_HZ`` across the band, uniformly at random inside its bin. Why that spacing:
a sum on a grid of spacing df repeats after 1 / df, and a trial of duration T resolves
frequencies 1 / T apart; with df = 0.01 Hz the process does not repeat within 100 s (far longer
than any trial here), each 1 / T bin of a trial's spectrum holds many components (so the
trial-to-trial spectrum is close to that of a true Gaussian process, not a few lines), and the
random place inside each bin removes the exact period altogether. Narrow bands get at least
``MIN_COMPONENTS`` components, wide ones at most ``MAX_COMPONENTS`` (the cost of evaluation).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Dict, Mapping, Sequence, Tuple

import numpy as np

from ilc_formats.errors import ILCInputError

__all__ = ["NoiseSpec", "TrialNoise", "NOISE_KEYS", "COMPONENT_SPACING_HZ"]

COMPONENT_SPACING_HZ = 0.01
MIN_COMPONENTS = 64
MAX_COMPONENTS = 2048
# evaluate the disturbance this many times at once (bounds the (times x components) matrix)
_TIME_CHUNK = 2048

_PER_JOINT = ("position_std", "velocity_std", "disturbance_std", "start_std")
_SCALAR = ("position_resolution", "velocity_resolution")
NOISE_KEYS = ("seed",) + _PER_JOINT + _SCALAR + ("disturbance_band_hz",)


def _finite_non_negative(key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ILCInputError(f"{key} must be a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or number < 0.0:
        raise ILCInputError(f"{key} must be a finite number >= 0, got {value!r}")
    return number


def _per_joint_values(key: str, value: object) -> Tuple[float, ...]:
    values = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if len(values) == 0:
        raise ILCInputError(f"{key} must be one value or one per joint, got an empty list")
    return tuple(_finite_non_negative(key, item) for item in values)


def _band(key: str, value: object) -> Tuple[float, float]:
    if not isinstance(value, (list, tuple, np.ndarray)) or len(value) != 2:
        raise ILCInputError(f"{key} must be two frequencies [low, high] in Hz, got {value!r}")
    low, high = (_finite_non_negative(key, item) for item in value)
    if not low < high:
        raise ILCInputError(f"{key} must be [low, high] with low < high, got {list(value)}")
    return low, high


@dataclasses.dataclass(frozen=True)
class NoiseSpec:
    """The ``noise.*`` keys. Every part defaults to 0 (off); per-joint values are one value (every
    joint) or one per joint. Units: rad, rad/s, N m, Hz."""

    seed: int = 0
    position_std: Tuple[float, ...] = (0.0,)
    velocity_std: Tuple[float, ...] = (0.0,)
    position_resolution: float = 0.0
    velocity_resolution: float = 0.0
    disturbance_std: Tuple[float, ...] = (0.0,)
    disturbance_band_hz: Tuple[float, float] = (0.2, 5.0)
    start_std: Tuple[float, ...] = (0.0,)

    def __post_init__(self):
        # validated here too, so that a spec built in code is as safe as one parsed from keys
        if isinstance(self.seed, bool) or int(self.seed) != self.seed or self.seed < 0:
            raise ILCInputError(f"noise.seed must be a whole number >= 0, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        for name in _PER_JOINT:
            object.__setattr__(self, name, _per_joint_values(f"noise.{name}",
                                                             getattr(self, name)))
        for name in _SCALAR:
            object.__setattr__(self, name, _finite_non_negative(f"noise.{name}",
                                                                getattr(self, name)))
        object.__setattr__(self, "disturbance_band_hz",
                           _band("noise.disturbance_band_hz", self.disturbance_band_hz))

    @property
    def enabled(self) -> bool:
        """Any part non-zero."""
        return (any(any(getattr(self, name)) for name in _PER_JOINT)
                or self.position_resolution > 0.0 or self.velocity_resolution > 0.0)

    @property
    def quantised(self) -> bool:
        """A measurement is rounded (not only noise added): the measurement is not linear."""
        return self.position_resolution > 0.0 or self.velocity_resolution > 0.0

    @property
    def sensor_noise(self) -> bool:
        return any(self.position_std) or any(self.velocity_std)

    @property
    def disturbed(self) -> bool:
        return any(self.disturbance_std)

    @classmethod
    def from_flat(cls, flat: Mapping[str, object], prefix: str = "noise.") -> "NoiseSpec":
        """From flat ROS-style keys (``{"noise.position_std": [1e-4, 1e-4], ...}``); keys outside
        ``prefix`` are ignored, an unknown key inside it or a bad value is refused naming it."""
        values: Dict[str, object] = {}
        for key, value in flat.items():
            if not key.startswith(prefix):
                continue
            name = key[len(prefix):]
            if name not in NOISE_KEYS:
                raise ILCInputError(f"unknown parameter '{key}'; the noise keys are "
                                    f"{[prefix + known for known in NOISE_KEYS]}")
            if name == "seed":
                if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
                        or value < 0:
                    raise ILCInputError(f"{key} must be a whole number >= 0, got {value!r}")
                values[name] = int(value)
            elif name in _PER_JOINT:
                values[name] = _per_joint_values(key, value)
            elif name in _SCALAR:
                values[name] = _finite_non_negative(key, value)
            else:
                values[name] = _band(key, value)
        return cls(**values)

    def to_flat(self, prefix: str = "noise.") -> Dict[str, object]:
        """The keys as ROS parameters take them (lists of doubles, an integer seed)."""
        flat: Dict[str, object] = {prefix + "seed": self.seed}
        for name in _PER_JOINT + ("disturbance_band_hz",):
            flat[prefix + name] = [float(item) for item in getattr(self, name)]
        for name in _SCALAR:
            flat[prefix + name] = float(getattr(self, name))
        return flat

    def per_joint(self, name: str, n_joints: int) -> np.ndarray:
        """``name``'s values for ``n_joints`` joints (one value broadcast), refused otherwise."""
        values = getattr(self, name)
        if len(values) == 1:
            return np.full(n_joints, values[0])
        if len(values) != n_joints:
            raise ILCInputError(f"noise.{name} has {len(values)} values, the robot {n_joints} "
                                "joints (give one value or one per joint)")
        return np.asarray(values, dtype=float)

    def component_count(self) -> int:
        low, high = self.disturbance_band_hz
        count = int(math.ceil((high - low) / COMPONENT_SPACING_HZ - 1e-9))
        return min(max(count, MIN_COMPONENTS), MAX_COMPONENTS)

    def for_trial(self, trial_index: int, joint_names: Sequence[str]) -> "TrialNoise":
        """Trial ``trial_index``'s realisation for these joints."""
        if isinstance(trial_index, bool) or int(trial_index) != trial_index or trial_index < 0:
            raise ILCInputError(f"trial_index must be a whole number >= 0, got {trial_index!r}")
        return TrialNoise(self, int(trial_index), tuple(joint_names))


class TrialNoise:
    """One trial's realisation, reproducible from (seed, trial_index)."""

    def __init__(self, spec: NoiseSpec, trial_index: int, joint_names: Tuple[str, ...]):
        if not joint_names:
            raise ILCInputError("noise needs at least one joint")
        n = len(joint_names)
        self.spec, self.trial_index, self.joint_names = spec, trial_index, joint_names
        self._position_std = spec.per_joint("position_std", n)
        self._velocity_std = spec.per_joint("velocity_std", n)
        disturbance_std = spec.per_joint("disturbance_std", n)
        start_std = spec.per_joint("start_std", n)
        self._rng = np.random.default_rng([spec.seed, trial_index])
        # the fixed draw order of the module docstring
        self.start_offset: np.ndarray = self._rng.standard_normal(n) * start_std
        count = spec.component_count()
        low, high = spec.disturbance_band_hz
        width = (high - low) / count
        self.frequencies_hz = low + (np.arange(count) + self._rng.random(count)) * width
        coefficients = self._rng.standard_normal((2, count, n)) * (disturbance_std
                                                                   / math.sqrt(count))
        self._cosine, self._sine = coefficients[0], coefficients[1]
        self._disturbed = bool(np.any(disturbance_std))

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def disturbance(self, times: np.ndarray) -> np.ndarray:
        """The disturbance torque at ``times`` (s): (len(times), n_joints) N m; a scalar time gives
        (n_joints,)."""
        times = np.asarray(times, dtype=float)
        scalar = times.ndim == 0
        flat = times.reshape(-1)
        out = np.zeros((flat.size, self.n_joints))
        if self._disturbed:
            angular = 2.0 * math.pi * self.frequencies_hz
            for start in range(0, flat.size, _TIME_CHUNK):
                phase = np.outer(flat[start:start + _TIME_CHUNK], angular)
                out[start:start + _TIME_CHUNK] = (np.cos(phase) @ self._cosine
                                                  + np.sin(phase) @ self._sine)
        return out[0] if scalar else out

    def draw_sensor_noise(self, n_rows: int) -> Tuple[np.ndarray, np.ndarray]:
        """The next ``n_rows`` rows of white sensor noise, (position, velocity), each
        (n_rows, n_joints): what :meth:`measure` adds, for a loop that applies it linearly."""
        standard = self._rng.standard_normal((n_rows, 2, self.n_joints))
        return standard[:, 0] * self._position_std, standard[:, 1] * self._velocity_std

    def quantise(self, position: np.ndarray, velocity: np.ndarray
                 ) -> Tuple[np.ndarray, np.ndarray]:
        """Round to the resolutions (none when 0)."""
        spec = self.spec
        # rint: round half to even, as np.round, without its Python-level wrapper (per step)
        if spec.position_resolution > 0.0:
            position = np.rint(position / spec.position_resolution) * spec.position_resolution
        if spec.velocity_resolution > 0.0:
            velocity = np.rint(velocity / spec.velocity_resolution) * spec.velocity_resolution
        return position, velocity

    def measure(self, position: np.ndarray, velocity: np.ndarray
                ) -> Tuple[np.ndarray, np.ndarray]:
        """What the sensors read of the true (position, velocity): white noise added (this
        trial's next rows), then quantised. One row (n_joints,) or many (n, n_joints)."""
        position = np.asarray(position, dtype=float)
        velocity = np.asarray(velocity, dtype=float)
        if position.shape != velocity.shape or position.shape[-1:] != (self.n_joints,) \
                or position.ndim > 2:
            raise ILCInputError(f"measure takes position and velocity of shape (n_joints,) or "
                                f"(n, n_joints) with n_joints {self.n_joints}, got "
                                f"{position.shape} and {velocity.shape}")
        rows = 1 if position.ndim == 1 else position.shape[0]
        position_noise, velocity_noise = self.draw_sensor_noise(rows)
        if position.ndim == 1:
            position_noise, velocity_noise = position_noise[0], velocity_noise[0]
        return self.quantise(position + position_noise, velocity + velocity_noise)
