"""Two-link elastic-joint arm of De Luca & Ulivi 1992: from a1..a8 to rigid bodies.

Eq. (13) of the paper gives the arm only as lumped coefficients a1..a8, k1, k2.
PyBullet needs bodies, so this module finds masses, lengths, centres of mass and
inertias that reproduce every coefficient exactly, with the motor rotors as
bodies of their own:

* rotor 2 sits on link 1 at the elbow and spins at phi_2 = n * theta_2 relative
  to link 1. Its kinetic energy 1/2 I_r2 (q1' + n theta2')^2 yields M3[1,1] =
  I_r2 n^2 = a5 and M2[0,1] = I_r2 n = a6, so n = a5 / a6 = 160 and
  I_r2 = a6 / n; its I_r2 q1'^2 / 2 and its mass at the elbow belong to M1.
* rotor 1 sits on the fixed base, so it only gives M3[0,0] = I_r1 n^2 = a4.
* M1(q) = [[a1 + 2 a2 c2, a3 + a2 c2], [a3 + a2 c2, a3]] and
  e1(q) = [a7 c1 + a8 c12, a8 c12] (q from the horizontal, counter-clockwise
  against gravity) give, with link 2 taken as a uniform rod and the centre of
  mass of link 1 at mid-length:
      m2 d2 = a8 / g,  l1 = a2 / (m2 d2),  a3 = I2 + m2 d2^2 = m2 l2^2 / 3,
      m1 d1 = a7 / g - (m2 + m_r2) l1,
      I1 + m1 d1^2 = a1 - a3 - I_r2 - (m2 + m_r2) l1^2.
The two free choices (uniform link 2, d1 = l1/2) and the rotor masses change
nothing in eq. (13): only the products above enter the dynamics.

The end of the module holds the other compliance the simulator knows: transmission modes of a
drive (``CompliantDrives``), the torque reaching a joint through w^2/(s^2 + 2 zeta w s + w^2).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence, Tuple

import numpy as np


@dataclasses.dataclass(frozen=True)
class ElasticArmCoefficients:
    """The lumped model (13), (16), (17) of De Luca & Ulivi 1992 (SI units)."""

    a1: float = 11.743
    a2: float = 2.7
    a3: float = 2.4817
    a4: float = 70.656
    a5: float = 23.296
    a6: float = 0.1456
    a7: float = 189.17
    a8: float = 52.928
    k1: float = 29800.0
    k2: float = 14210.0
    gravity: float = 9.81

    @property
    def gear_ratio(self) -> float:
        """n = a5 / a6: the reduction implied by M2 and M3 (160 for the paper's numbers)."""
        return self.a5 / self.a6

    @property
    def stiffness(self) -> Tuple[float, float]:
        return (self.k1, self.k2)


@dataclasses.dataclass(frozen=True)
class BodyInertia:
    """A planar body: mass, centre-of-mass distance along the link, inertia about
    the axis through the centre of mass parallel to the joint axis, and the
    distance to the next joint (0 for rotors and the last link)."""

    mass: float
    com_distance: float
    inertia: float
    length: float


@dataclasses.dataclass(frozen=True)
class ElasticArmBodies:
    link1: BodyInertia
    link2: BodyInertia
    rotor1: BodyInertia
    rotor2: BodyInertia
    gear_ratio: float
    stiffness: Tuple[float, float]
    gravity: float


def derive_bodies(coefficients: ElasticArmCoefficients = ElasticArmCoefficients(),
                  rotor_mass: float = 1.0) -> ElasticArmBodies:
    """Bodies that reproduce ``coefficients`` exactly (see the module docstring)."""
    c = coefficients
    g = c.gravity
    n = c.gear_ratio
    rotor2_inertia = c.a6 / n
    rotor1_inertia = c.a4 / n ** 2

    mass_times_com2 = c.a8 / g
    length1 = c.a2 / mass_times_com2
    length2 = 1.5 * c.a3 / mass_times_com2  # uniform rod: a3 / (m2 d2) = 2 l2 / 3
    mass2 = 2.0 * mass_times_com2 / length2
    com2 = length2 / 2.0
    inertia2 = mass2 * length2 ** 2 / 12.0

    carried_by_link1 = mass2 + rotor_mass
    mass_times_com1 = c.a7 / g - carried_by_link1 * length1
    inertia_about_joint1 = c.a1 - c.a3 - rotor2_inertia - carried_by_link1 * length1 ** 2
    com1 = length1 / 2.0
    mass1 = mass_times_com1 / com1
    inertia1 = inertia_about_joint1 - mass1 * com1 ** 2
    if mass1 <= 0.0 or inertia1 <= 0.0:
        raise ValueError(
            f"elastic arm coefficients need a link 1 with mass {mass1:.4g} kg and "
            f"inertia {inertia1:.4g} kg m^2: not physical; lower rotor_mass ({rotor_mass})")
    # A solid disc of the rotor's mass has I = m r^2 / 2: the radius only shapes the visual.
    return ElasticArmBodies(
        link1=BodyInertia(mass1, com1, inertia1, length1),
        link2=BodyInertia(mass2, com2, inertia2, length2),
        rotor1=BodyInertia(rotor_mass, 0.0, rotor1_inertia, 0.0),
        rotor2=BodyInertia(rotor_mass, 0.0, rotor2_inertia, 0.0),
        gear_ratio=n,
        stiffness=c.stiffness,
        gravity=g,
    )


def rotor_radius(body: BodyInertia) -> float:
    """Radius of a solid disc with the body's mass and axial inertia (visual only)."""
    return math.sqrt(2.0 * body.inertia / body.mass)


# --- compliant drives: transmission modes between commanded and acting torque -------------
#
# A drive whose transmission is compliant delivers to its joint not the commanded torque u but
# tau(s) = H(s) u(s), H = w^2 / (s^2 + 2 zeta w s + w^2) per mode (modes in series): the model the
# engine's certificate puts in its model set (ilc_core.models.transmission). The simulator holds u
# over each physics step, so the modes' state is advanced exactly over the step (zero-order hold)
# and the joint gets the mode's torque averaged over the step (PyBullet holds a torque over its
# step; the average passes the same impulse). numpy only: sim_bridge needs no scipy, hence the
# small matrix exponential below.


@dataclasses.dataclass(frozen=True)
class TransmissionMode:
    """One mode of one joint's drive."""

    joint: str
    frequency_hz: float
    damping: float

    def __post_init__(self):
        if not (math.isfinite(self.frequency_hz) and self.frequency_hz > 0.0):
            raise ValueError(f"transmission mode of {self.joint}: frequency_hz must be positive, "
                             f"got {self.frequency_hz!r}")
        if not (math.isfinite(self.damping) and self.damping > 0.0):
            raise ValueError(f"transmission mode of {self.joint}: damping must be positive, "
                             f"got {self.damping!r}")


def transmission_modes(joints, frequencies_hz, dampings) -> Tuple[TransmissionMode, ...]:
    """Modes from flat lists (parameter files hold no nested lists): every pair of
    ``frequencies_hz`` and ``dampings`` is one mode in series in the drive of each of
    ``joints``."""
    if len(frequencies_hz) != len(dampings):
        raise ValueError(f"transmission modes: {len(frequencies_hz)} frequencies "
                         f"but {len(dampings)} dampings")
    return tuple(TransmissionMode(str(joint), float(f), float(z)) for joint in joints
                 for f, z in zip(frequencies_hz, dampings))


def _matrix_exponential(matrix: np.ndarray) -> np.ndarray:
    """e^M by scaling and squaring with a Taylor series (M small: a few modes' states). After
    scaling ||M|| <= 1/2, 20 terms leave a truncation error below 1e-24."""
    norm = float(np.abs(matrix).sum(axis=1).max()) if matrix.size else 0.0
    squarings = max(0, int(math.ceil(math.log2(norm))) + 1) if norm > 0.5 else 0
    scaled = matrix / 2.0 ** squarings
    result = term = np.eye(matrix.shape[0])
    for order in range(1, 21):
        term = term @ scaled / order
        result = result + term
    for _ in range(squarings):
        result = result @ result
    return result


class CompliantDrives:
    """The transmission modes of some joints, advanced one physics step at a time.

    ``joints``: the order of the torque vectors ``advance`` takes and returns (the simulator's
    internal joint order); joints without a mode pass their torque through unchanged."""

    def __init__(self, modes: Sequence[TransmissionMode], joints: Sequence[str], step: float):
        joints = list(joints)
        unknown = sorted({mode.joint for mode in modes} - set(joints))
        if unknown:
            raise ValueError(f"transmission modes for joint(s) {unknown}, "
                             "which take no effort commands "
                             f"(actuated joints: {joints})")
        self.modes = tuple(modes)
        self._step = float(step)
        self._columns = np.array([index for index, joint in enumerate(joints)
                                  if any(mode.joint == joint for mode in modes)], dtype=int)
        chains = [[mode for mode in modes if mode.joint == joints[index]]
                  for index in self._columns]
        self._blocks = [self._discretised(chain) for chain in chains]
        self.reset()

    def _discretised(self, chain):
        """(phi, gamma, output, mean_state, mean_input) of one joint's chain over one step:
        x+ = phi x + gamma u; acting torque output @ x; its mean over the step
        output @ (mean_state x + mean_input u)."""
        size = 2 * len(chain)
        a, b, output = np.zeros((size, size)), np.zeros(size), np.zeros(size)
        for index, mode in enumerate(chain):
            row, w = 2 * index, 2.0 * math.pi * mode.frequency_hz
            a[row, row + 1] = 1.0
            a[row + 1, row], a[row + 1, row + 1] = -w * w, -2.0 * mode.damping * w
            if index:
                a[row + 1, row - 2] = w * w    # driven by the previous mode's torque
            else:
                b[row + 1] = w * w             # the first mode by the commanded torque
        output[size - 2] = 1.0
        # [x; u; integral of x]' = [[A, B, 0], [0, 0, 0], [I, 0, 0]] [x; u; integral]: one
        # exponential gives the state after the step and its integral over it (Van Loan)
        augmented = np.zeros((2 * size + 1, 2 * size + 1))
        augmented[:size, :size], augmented[:size, size] = a, b
        augmented[size + 1:, :size] = np.eye(size)
        exponential = _matrix_exponential(augmented * self._step)
        return (exponential[:size, :size], exponential[:size, size], output,
                exponential[size + 1:, :size] / self._step,
                exponential[size + 1:, size] / self._step)

    def reset(self) -> None:
        """Every mode at rest, no torque (the simulator's reset: no command)."""
        self._states = [np.zeros(block[0].shape[0]) for block in self._blocks]

    def advance(self, commanded: np.ndarray) -> np.ndarray:
        """Torques acting over the next physics step (each joint's mean) for ``commanded`` held
        over it."""
        acting = np.array(commanded, dtype=float)
        for column, (phi, gamma, output, mean_state, mean_input), state in zip(
                self._columns, self._blocks, self._states):
            u = commanded[column]
            acting[column] = output @ (mean_state @ state + mean_input * u)
            state[:] = phi @ state + gamma * u
        return acting

    def acting(self, commanded: np.ndarray) -> np.ndarray:
        """The torque each joint receives now (end of the last step); others: ``commanded``."""
        acting = np.array(commanded, dtype=float)
        for column, block, state in zip(self._columns, self._blocks, self._states):
            acting[column] = block[2] @ state
        return acting
