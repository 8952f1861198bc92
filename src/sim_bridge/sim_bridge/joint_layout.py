"""Which joint of a loaded arm is which, and how the published order maps to PyBullet's.

Two joint orders exist. The internal one is PyBullet's: the URDF's revolute and prismatic joints
in load order. The published one is what ``ArmSimulator`` reads and writes: for an arm with
elastic transmissions the link joints, then their motors, then every other joint; otherwise the
internal order. Coordinates differ too: a motor of an elastic transmission is a rotor angle
phi = n theta in the URDF but published (and commanded) link-referred as theta, so
q_bullet = scale * q with scale = n there and 1 elsewhere.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Dict, Mapping, Sequence, Tuple

import numpy as np

from .errors import SimulatorInputError
from .options import JointValues
from .robots import RobotSpec


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False  # part of a frozen description: nobody may edit it in place
    return array


@dataclasses.dataclass(frozen=True, eq=False)
class JointLayout:
    """The joints of one loaded arm: names, orders and coordinate scales. Arrays are read-only."""

    bullet_indices: Tuple[int, ...]         # PyBullet joint index of each internal joint
    internal_names: Tuple[str, ...]         # PyBullet order
    joint_names: Tuple[str, ...]            # published order
    actuated_joint_names: Tuple[str, ...]   # the joints that take effort commands
    link_joint_names: Tuple[str, ...]       # link side of elastic transmissions (else all joints)
    motor_joint_names: Tuple[str, ...]      # motor side of elastic transmissions
    order: np.ndarray                       # internal index of each published joint
    actuated: np.ndarray                    # internal index of each actuated joint
    elastic_links: np.ndarray               # internal index of each transmission's link joint
    elastic_motors: np.ndarray              # internal index of each transmission's motor joint
    stiffness: np.ndarray                   # N m/rad of each transmission
    scale: np.ndarray                       # q_bullet / q per internal joint
    unit_scale: bool                        # every scale is 1: no coordinate conversion needed
    # No elastic transmission, every joint actuated, published in PyBullet's order: the per-step
    # code can skip the reordering copies.
    rigid_in_order: bool

    def published(self, internal_values: np.ndarray) -> np.ndarray:
        """Internal-order values in published order (a new array)."""
        return internal_values[self.order]

    def internal(self, published_values: np.ndarray) -> np.ndarray:
        """Published-order values in internal order (a new array)."""
        values = np.empty_like(published_values)
        values[self.order] = published_values
        return values

    def joint_values(self, values: JointValues, what: str, allow_subset: bool) -> Dict[str, float]:
        """``values`` (mapping by name, or a sequence in published order) as finite floats by name.

        With ``allow_subset`` a mapping may name some joints only and, on an elastic arm, a
        sequence may give the link joints only; errors name ``what``.
        """
        names = self.joint_names
        if isinstance(values, Mapping):
            unknown = [name for name in values if name not in names]
            if unknown:
                raise SimulatorInputError(f"{what}: unknown joint(s) {unknown}; "
                                          f"joints are {list(names)}")
            result = {str(k): float(v) for k, v in values.items()}
        else:
            array = np.asarray(values, dtype=float).ravel()
            if array.size == len(names):
                result = dict(zip(names, array.tolist()))
            elif (allow_subset and self.motor_joint_names
                  and array.size == len(self.link_joint_names)):
                result = dict(zip(self.link_joint_names, array.tolist()))
            else:
                raise SimulatorInputError(f"{what}: expected {len(names)} values in the order "
                                          f"{list(names)}, got {array.size}")
        for name, value in result.items():
            if not math.isfinite(value):
                raise SimulatorInputError(f"{what}: non-finite value {value!r} for joint {name!r}")
        return result


def joint_layout(spec: RobotSpec, urdf_path: pathlib.Path, bullet_indices: Sequence[int],
                 internal_names: Sequence[str]) -> JointLayout:
    """The layout of ``spec``'s arm, whose URDF gave these movable joints (PyBullet order)."""
    internal = list(internal_names)
    transmissions = spec.elastic
    scale = np.ones(len(internal))
    for transmission in transmissions:
        for joint in (transmission.link_joint, transmission.motor_joint):
            if joint not in internal:
                raise SimulatorInputError(f"robot {spec.name}: URDF {urdf_path} "
                                          f"has no joint {joint!r}")
        scale[internal.index(transmission.motor_joint)] = transmission.gear_ratio
    links = [t.link_joint for t in transmissions]
    motors = [t.motor_joint for t in transmissions]
    if transmissions:
        others = [name for name in internal if name not in links + motors]
        published = links + motors + others
        actuated = motors + others
    else:
        published = list(internal)
        actuated = list(internal)
    unit_scale = bool(np.all(scale == 1.0))
    return JointLayout(
        bullet_indices=tuple(bullet_indices),
        internal_names=tuple(internal),
        joint_names=tuple(published),
        actuated_joint_names=tuple(actuated),
        link_joint_names=tuple(links) or tuple(published),
        motor_joint_names=tuple(motors),
        order=_read_only(np.array([internal.index(name) for name in published])),
        actuated=_read_only(np.array([internal.index(name) for name in actuated])),
        elastic_links=_read_only(np.array([internal.index(name) for name in links], dtype=int)),
        elastic_motors=_read_only(np.array([internal.index(name) for name in motors], dtype=int)),
        stiffness=_read_only(np.array([t.stiffness for t in transmissions], dtype=float)),
        scale=_read_only(scale),
        unit_scale=unit_scale,
        rigid_in_order=not transmissions and actuated == internal and unit_scale,
    )
