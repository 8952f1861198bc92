"""Disturbances switched on by options: sensor noise, quantisation, external torque, friction.

Every per-joint value may be a scalar (all joints), a sequence in the simulator's
``joint_names`` order, or a mapping joint name -> value (missing joints get 0).
Units are the published ones: rad, rad/s, N m (for an elastic arm's motors:
link-referred, i.e. after the gear).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping, Optional, Sequence, Union

import numpy as np

from .errors import SimulatorInputError

PerJoint = Union[float, Sequence[float], Mapping[str, float]]

FRICTION_MODELS = ("smooth", "stick_slip")


def per_joint(value: PerJoint, joint_names: Sequence[str], what: str,
              non_negative: bool = False) -> np.ndarray:
    """``value`` as one finite float per joint in ``joint_names`` order."""
    names = list(joint_names)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise SimulatorInputError(f"{what}: unknown joint(s) {unknown}; joints are {names}")
        array = np.array([float(value.get(name, 0.0)) for name in names])
    else:
        array = np.asarray(value, dtype=float)
        if array.ndim == 0:
            array = np.full(len(names), float(array))
        elif array.shape != (len(names),):
            raise SimulatorInputError(
                f"{what}: expected a scalar or {len(names)} values for joints {names}, "
                f"got shape {array.shape}")
    for name, item in zip(names, array):
        if not math.isfinite(item):
            raise SimulatorInputError(f"{what}: non-finite value {item!r} for joint {name!r}")
        if non_negative and item < 0.0:
            raise SimulatorInputError(f"{what}: negative value {item!r} for joint {name!r}")
    return array.astype(float)


@dataclasses.dataclass(frozen=True)
class MeasurementNoise:
    """Zero-mean Gaussian noise added to measured positions and velocities."""

    enabled: bool = False
    position_std: PerJoint = 0.0   # rad
    velocity_std: PerJoint = 0.0   # rad/s
    seed: int = 0                  # numpy Generator seed; reset() re-seeds with it


@dataclasses.dataclass(frozen=True)
class Quantisation:
    """Converter resolution of the De Luca 1989 arm: 16 bit per 2 pi rad resolver,
    11 bit per rad/s tachometer.

    "11-bit/(rad/sec)" is read as 2^11 counts spanning ``velocity_full_scale``
    = 1 rad/s, i.e. a 1/2048 rad/s step, with readings clipped at +-1 rad/s (a
    signed 12-bit converter). The paper's peak speed, 50 deg/s = 0.87 rad/s, fits
    inside that range, which supports the reading. Positions are not wrapped:
    the quantised value is the multi-turn angle rounded to 2 pi / 2^16 rad.
    """

    enabled: bool = False
    position_bits: int = 16              # counts per revolution = 2**position_bits
    velocity_bits: int = 11              # counts per velocity_full_scale
    velocity_full_scale: float = 1.0     # rad/s; <= 0 means no clipping and a 1/2**bits rad/s step

    @property
    def position_step(self) -> float:
        return 2.0 * math.pi / 2 ** int(self.position_bits)

    @property
    def velocity_step(self) -> float:
        scale = self.velocity_full_scale if self.velocity_full_scale > 0 else 1.0
        return scale / 2 ** int(self.velocity_bits)


@dataclasses.dataclass(frozen=True)
class ExternalTorque:
    """A repeatable joint torque: offset + amplitude sin(2 pi f t + phase), t = simulation time.

    ``function`` (Python API only) replaces the sinusoid: t -> per-joint torques.
    It is evaluated at the start of every physics step, so it must be a pure
    function of t for trials to repeat.
    """

    enabled: bool = False
    offset: PerJoint = 0.0         # N m
    amplitude: PerJoint = 0.0      # N m
    frequency: PerJoint = 0.0      # Hz
    phase: PerJoint = 0.0          # rad
    function: Optional[Callable[[float], PerJoint]] = None


@dataclasses.dataclass(frozen=True)
class JointFriction:
    """Viscous + Coulomb (+ static) joint friction.

    ``smooth``: tau = -(b v + (Fc + (Fs - Fc) exp(-(v/v_s)^2)) tanh(v / v_eps));
    cheap and smooth, but it never holds a joint exactly still (it creeps at
    v ~ v_eps * tau / Fc under a torque tau < Fc).
    ``stick_slip``: time-stepping Coulomb friction. Each physics step the torque
    that would bring the joint exactly to rest at the end of the step is computed
    from the joint-space dynamics; it is applied when it lies inside the static
    (|v| < stick_velocity) or Coulomb (otherwise) band, else the band edge is.
    A joint then sticks exactly until the other torques exceed Fs, without
    chatter. Viscous b v is added in both models. Viscous and smooth parts are
    integrated linearly implicitly (see ``torque_and_slope``).
    """

    enabled: bool = False
    model: str = "smooth"
    viscous: PerJoint = 0.0           # N m / (rad/s)
    coulomb: PerJoint = 0.0           # N m
    static: Optional[PerJoint] = None  # N m, >= coulomb; None = coulomb
    smoothing_velocity: float = 1e-2  # rad/s (smooth model)
    stribeck_velocity: float = 5e-2   # rad/s (smooth model)
    stick_velocity: float = 1e-4      # rad/s (stick_slip model)


@dataclasses.dataclass(frozen=True)
class Disturbances:
    measurement_noise: MeasurementNoise = MeasurementNoise()
    quantisation: Quantisation = Quantisation()
    external_torque: ExternalTorque = ExternalTorque()
    friction: JointFriction = JointFriction()


class SensorModel:
    """Turns true joint states into what the resolver and tachometer report."""

    def __init__(self, noise: MeasurementNoise, quantisation: Quantisation,
                 joint_names: Sequence[str]):
        self.noise = noise
        self.quantisation = quantisation
        self.exact = not (noise.enabled or quantisation.enabled)  # measure() would change nothing
        self.position_std = per_joint(noise.position_std, joint_names,
                                      "measurement_noise.position_std", non_negative=True)
        self.velocity_std = per_joint(noise.velocity_std, joint_names,
                                      "measurement_noise.velocity_std", non_negative=True)
        if quantisation.enabled and (quantisation.position_bits < 1
                                     or quantisation.velocity_bits < 1):
            raise SimulatorInputError("quantisation: position_bits and velocity_bits must be >= 1")
        self.reseed(noise.seed)

    def reseed(self, seed: Optional[int] = None) -> None:
        self.rng = np.random.default_rng(self.noise.seed if seed is None else seed)

    def measure(self, positions: np.ndarray, velocities: np.ndarray):
        positions = positions.copy()
        velocities = velocities.copy()
        if self.noise.enabled:
            # Always draw both, so switching one std to zero leaves the other's sequence unchanged.
            positions += self.position_std * self.rng.standard_normal(positions.shape)
            velocities += self.velocity_std * self.rng.standard_normal(velocities.shape)
        if self.quantisation.enabled:
            q_step = self.quantisation.position_step
            v_step = self.quantisation.velocity_step
            positions = q_step * np.round(positions / q_step)
            velocities = v_step * np.round(velocities / v_step)
            if self.quantisation.velocity_full_scale > 0:
                limit = self.quantisation.velocity_full_scale
                velocities = np.clip(velocities, -limit, limit)
        return positions, velocities


class ExternalTorqueProfile:
    def __init__(self, config: ExternalTorque, joint_names: Sequence[str]):
        self.config = config
        self.joint_names = list(joint_names)
        self.offset = per_joint(config.offset, joint_names, "external_torque.offset")
        self.amplitude = per_joint(config.amplitude, joint_names, "external_torque.amplitude")
        self.frequency = per_joint(config.frequency, joint_names, "external_torque.frequency")
        self.phase = per_joint(config.phase, joint_names, "external_torque.phase")
        if config.function is not None and not callable(config.function):
            raise SimulatorInputError("external_torque.function must be callable: t -> torques")

    def __call__(self, time: float) -> np.ndarray:
        if self.config.function is not None:
            return per_joint(self.config.function(time), self.joint_names,
                             f"external_torque.function({time})")
        return self.offset + self.amplitude * np.sin(2.0 * math.pi * self.frequency * time
                                                     + self.phase)


class FrictionModel:
    def __init__(self, config: JointFriction, joint_names: Sequence[str]):
        if config.model not in FRICTION_MODELS:
            raise SimulatorInputError(f"friction.model must be one of {FRICTION_MODELS}, "
                                      f"got {config.model!r}")
        self.config = config
        self.viscous = per_joint(config.viscous, joint_names, "friction.viscous",
                                 non_negative=True)
        self.coulomb = per_joint(config.coulomb, joint_names, "friction.coulomb",
                                 non_negative=True)
        static = config.coulomb if config.static is None else config.static
        self.static = per_joint(static, joint_names, "friction.static", non_negative=True)
        weaker = [name for name, fs, fc in zip(joint_names, self.static, self.coulomb) if fs < fc]
        if weaker:
            raise SimulatorInputError(
                f"friction.static must be >= friction.coulomb (joints {weaker})")
        for key in ("smoothing_velocity", "stribeck_velocity", "stick_velocity"):
            if not getattr(config, key) > 0:
                raise SimulatorInputError(f"friction.{key} must be > 0, "
                                          f"got {getattr(config, key)!r}")
        self.stick_slip = config.model == "stick_slip"
        self.has_dry_friction = bool(np.any(self.static > 0.0))

    def torque_and_slope(self, velocities: np.ndarray):
        """Viscous (+ smooth dry) friction torque at ``velocities`` and its slope
        -d tau / d v (>= 0), which the simulator integrates implicitly so that a
        steep tanh or a large viscous coefficient cannot destabilise the step."""
        torque = -self.viscous * velocities
        slope = self.viscous.copy()
        if not self.stick_slip:
            c = self.config
            bump = np.exp(-(velocities / c.stribeck_velocity) ** 2)
            level = self.coulomb + (self.static - self.coulomb) * bump
            shape = np.tanh(velocities / c.smoothing_velocity)
            torque -= level * shape
            level_slope = ((self.static - self.coulomb) * bump
                           * (-2.0 * velocities / c.stribeck_velocity ** 2))
            dry_slope = level_slope * shape + level * (1.0 - shape ** 2) / c.smoothing_velocity
            # the Stribeck dip must not enter as negative damping
            slope += np.maximum(dry_slope, 0.0)
        return torque, slope

    def stick_slip_torque(self, velocities: np.ndarray, inverse_inertia: np.ndarray,
                          free_acceleration: np.ndarray, physics_step: float) -> np.ndarray:
        """Dry friction torques that stop joints within the step when the band allows.

        ``free_acceleration`` is the joint acceleration without dry friction; the
        coupling between joints is resolved by a few Gauss-Seidel sweeps.
        """
        friction = np.zeros_like(velocities)
        band = np.where(np.abs(velocities) < self.config.stick_velocity, self.static, self.coulomb)
        active = np.flatnonzero(band > 0.0)
        for _sweep in range(3 if len(active) > 1 else 1):
            for i in active:
                others = inverse_inertia[i] @ friction - inverse_inertia[i, i] * friction[i]
                needed = (-(velocities[i] / physics_step + free_acceleration[i] + others)
                          / inverse_inertia[i, i])
                friction[i] = min(max(needed, -band[i]), band[i])
        return friction
