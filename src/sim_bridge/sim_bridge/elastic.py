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
"""

from __future__ import annotations

import dataclasses
import math
from typing import Tuple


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
