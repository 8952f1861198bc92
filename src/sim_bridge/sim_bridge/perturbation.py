"""A true arm that differs from its nominal description: scaled joint inertia and damping.

Identification and ILC design tools are given the nominal numbers (Table 1 of the 1989 paper in
the scenario files); the simulator is the true arm. ``Perturbation`` makes the two differ on
purpose, per joint: the joint's effective inertia about its axis J_i becomes s_J,i J_i and its
viscous damping D_i becomes s_D,i D_i, so that in the per-joint model J q'' + D q' = u of the
1989 paper the simulated joint is J' q'' + D' q' = u.

How the physics core realises it (physics.py):
  * damping: the robot's intrinsic viscous damping (URDF <dynamics damping>, applied by the
    simulator and integrated implicitly) is multiplied by s_D.
  * inertia: only for joints whose J_i the robot states (``RobotSpec.joint_inertia``, realised
    as link inertia M_ii(0) plus reflected rotor inertia, the armature). The target becomes
    s_J J_i, so the armature is s_J J_i - M_ii(0): the rotor/gear side differs, the link bodies
    (their gravity, their coupling M_ij(q) and its change with q) stay those of the nominal
    robot. For the 1989 arm the links are ~2 % of J, which is what the paper's decoupled model
    neglects too. Scaling link masses instead would also scale gravity and could not give
    independent per-joint factors (a joint's inertia includes every link beyond it).
    On robots without a stated J_i a factor other than 1 is refused rather than approximated.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Mapping, Sequence, Tuple, Union

import numpy as np

from .errors import SimulatorInputError

PerJointScale = Union[float, Sequence[float], Mapping[str, float]]

INERTIA_SCALE = "perturbation.inertia_scale"
DAMPING_SCALE = "perturbation.damping_scale"


@dataclasses.dataclass(frozen=True)
class Perturbation:
    """Factors on the true joint inertia and damping; one for all joints, one per joint
    (``joint_names`` order) or a mapping joint -> factor (joints left out: 1). 1 = nominal."""

    inertia_scale: PerJointScale = 1.0
    damping_scale: PerJointScale = 1.0


@dataclasses.dataclass(frozen=True)
class JointScales:
    """A ``Perturbation`` checked against a robot's joints: one factor per joint, published
    order."""

    joint_names: Tuple[str, ...]
    inertia: np.ndarray
    damping: np.ndarray

    @property
    def active(self) -> bool:
        return bool(np.any(self.inertia != 1.0) or np.any(self.damping != 1.0))

    def as_dict(self) -> dict:
        return {"inertia_scale": dict(zip(self.joint_names, self.inertia.tolist())),
                "damping_scale": dict(zip(self.joint_names, self.damping.tolist()))}


def scale_factors(value: PerJointScale, joint_names: Sequence[str], what: str) -> np.ndarray:
    """``value`` as one finite factor > 0 per joint; errors name ``what`` (the parameter)."""
    names = list(joint_names)
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(names))
        if unknown:
            raise SimulatorInputError(f"{what}: unknown joint(s) {unknown}; joints are {names}")
        items = [value.get(name, 1.0) for name in names]
    elif isinstance(value, (str, bytes)):
        raise SimulatorInputError(f"{what} must be a number or {len(names)} numbers, "
                                  f"got {value!r}")
    elif np.ndim(value) == 0:
        items = [value] * len(names)
    else:
        items = list(value)
        if len(items) != len(names):
            raise SimulatorInputError(f"{what}: expected one number or {len(names)} numbers "
                                      f"(one per joint of {names}), got {len(items)}")
    factors = []
    for name, item in zip(names, items):
        # bool is an int to Python, but True is no factor anyone means
        if isinstance(item, bool) or not isinstance(item, (int, float, np.integer, np.floating)):
            raise SimulatorInputError(f"{what}: joint {name!r} has {item!r}, not a number")
        if not (math.isfinite(item) and item > 0.0):
            raise SimulatorInputError(f"{what} must be > 0 and finite; "
                                      f"joint {name!r} has {item!r}")
        factors.append(float(item))
    return np.array(factors)


def resolve(perturbation: Perturbation, joint_names: Sequence[str]) -> JointScales:
    if not isinstance(perturbation, Perturbation):
        raise SimulatorInputError(f"perturbation must be a sim_bridge.perturbation.Perturbation, "
                                  f"got {type(perturbation).__name__}")
    return JointScales(tuple(joint_names),
                       scale_factors(perturbation.inertia_scale, joint_names, INERTIA_SCALE),
                       scale_factors(perturbation.damping_scale, joint_names, DAMPING_SCALE))


def perturbed_inertia_targets(robot: str, targets: Mapping[str, float],
                              scales: JointScales) -> dict:
    """The J_i the simulated joints must show at the reference configuration: s_J,i J_i.

    A joint with a factor != 1 but no stated J_i is refused: its inertia is the links' own,
    configuration dependent, and cannot be scaled by the armature alone (not below 1 at all)."""
    unscalable = [name for name, factor in zip(scales.joint_names, scales.inertia)
                  if factor != 1.0 and name not in targets]
    if unscalable:
        supported = sorted(targets) or "none"
        raise SimulatorInputError(
            f"{INERTIA_SCALE}: robot {robot} states no joint inertia J_i "
            f"for joint(s) {unscalable}, so it "
            f"cannot be scaled (joints with a stated J_i: {supported}); "
            "leave the factor at 1.0 there")
    factor = dict(zip(scales.joint_names, scales.inertia.tolist()))
    return {name: inertia * factor.get(name, 1.0) for name, inertia in targets.items()}


def describe(scales: JointScales, inertia: Mapping[str, float],
             damping: Mapping[str, float]) -> str:
    """One line for the node's start-up log: the factors and the true values they give."""
    def joined(values: Mapping[str, float], unit: str) -> str:
        return ", ".join(f"{name} {value:.6g}" for name, value in values.items()) + f" {unit}"

    return (f"perturbation active (the true arm differs from its nominal description): inertia x "
            f"{scales.inertia.tolist()}, damping x {scales.damping.tolist()} "
            f"for joints {list(scales.joint_names)}"
            " -> true J at q = 0: "
            f"{joined(inertia, 'kg m^2') if inertia else 'links only (not scaled)'}; "
            f"true D: {joined(damping, 'N m s/rad')}")
