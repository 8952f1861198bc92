"""References from parameters: one registry of reference builders keyed by ``reference.type``.

Each :class:`ReferenceType` names the ``reference.*`` keys it reads (as parameter entries, with
their defaults; ``REQUIRED`` when it has none) and builds the reference from them. The scenario
files (``plant_spec``) and the controller node read the same registry, so that a scenario and a
controller given the same keys play the same reference, and the controller declares only the
keys of its own reference type. ``scale`` and ``offset`` (:data:`COMMON_PARAMETERS`) apply to
every type: :func:`build_reference` maps a profile onto the joints as offset + scale x profile.

A new reference type is a builder and its keys, added with :func:`register`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Dict, Sequence, Tuple

import numpy as np

from ilc_core import trajectories
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_formats.parameter_table import REQUIRED, ParameterSpec, ParameterType

# (the ``reference`` section, the joint names, the sample period) -> the reference
Builder = Callable[[Parameters, Tuple[str, ...], float], trajectories.Reference]
UNITS = ("rad", "deg")


@dataclasses.dataclass(frozen=True)
class ReferenceType:
    """A ``reference.type``: what it is, the keys it reads besides type, scale and offset, and
    its builder."""

    name: str
    description: str
    build: Builder
    parameters: Tuple[ParameterSpec, ...] = ()

    @property
    def keys(self) -> Tuple[str, ...]:
        """The full names of the keys it reads (``reference.start``, ...)."""
        return tuple(spec.name for spec in self.parameters)


def _number(
    name: str, description: str, default=REQUIRED, per_joint: bool = False
) -> ParameterSpec:
    kind = ParameterType.NUMBER_OR_LIST if per_joint else ParameterType.DOUBLE
    suffix = " (one value for all joints, or one per joint)" if per_joint else ""
    return ParameterSpec(
        f"reference.{name}",
        default,
        description + suffix,
        type=kind,
        minimum=None if per_joint else 0.0,
    )


_UNIT = ParameterSpec(
    "reference.unit",
    "rad",
    "rad | deg, for start, travel, final, max_velocity, max_acceleration",
    choices=UNITS,
)
_START = _number("start", "unit", per_joint=True)
_FINAL_HOLD = _number("final_hold", "s held at the end", default=0.0)

COMMON_PARAMETERS = (
    ParameterSpec(
        "reference.scale",
        1.0,
        "position = offset + scale x profile (kavli_1992 is in resolver "
        "units); default 1 (one value for all joints, or one per joint)",
        type=ParameterType.NUMBER_OR_LIST,
    ),
    ParameterSpec(
        "reference.offset",
        0.0,
        "rad, added after scale; default 0 (one value for all joints, or one per joint)",
        type=ParameterType.NUMBER_OR_LIST,
    ),
)


def _unit_scale(section: Parameters) -> float:
    return math.pi / 180.0 if section.string("unit", "rad", choices=UNITS) == "deg" else 1.0


def _trapezoid(
    section: Parameters, joints: Tuple[str, ...], period: float
) -> trajectories.Reference:
    n, unit = len(joints), _unit_scale(section)
    return trajectories.back_and_forth_trapezoid(
        joints,
        start=np.multiply(section.per_joint("start", n), unit),
        travel=np.multiply(section.per_joint("travel", n), unit),
        max_velocity=np.multiply(section.per_joint("max_velocity", n), unit),
        max_acceleration=np.multiply(section.per_joint("max_acceleration", n), unit),
        sample_period=period,
        dwell=section.number("dwell", 0.0, minimum=0.0),
        final_hold=section.number("final_hold", 0.0, minimum=0.0),
    )


def _quintic(
    section: Parameters, joints: Tuple[str, ...], period: float
) -> trajectories.Reference:
    n, unit = len(joints), _unit_scale(section)
    return trajectories.quintic_point_to_point(
        joints,
        np.multiply(section.per_joint("start", n), unit),
        np.multiply(section.per_joint("final", n), unit),
        section.number("move_time", strictly_positive=True),
        section.number("duration", strictly_positive=True),
        period,
    )


def _path(section: Parameters, kind: str) -> str:
    path = section.string("path", "")
    if not path:
        raise ParameterError(
            f"{section.source}: parameter 'reference.path' is required with reference.type "
            f"{kind!r}"
        )
    return path


def _csv(section: Parameters, joints: Tuple[str, ...], period: float) -> trajectories.Reference:
    return trajectories.reference_from_csv(_path(section, "csv"), period, joints)


def _bag(section: Parameters, joints: Tuple[str, ...], period: float) -> trajectories.Reference:
    from ilc_core.trial_bag import (
        reference_from_bag,
    )  # rosbags: imported only for a bag's reference

    return reference_from_bag(
        _path(section, "bag"), period, joints, section.string("topic", "") or None
    )


def _kavli(section: Parameters, joints: Tuple[str, ...], period: float) -> trajectories.Reference:
    return trajectories.kavli_1992_reference(
        period,
        section.number("delay", 0.5, minimum=0.0),
        section.number("final_hold", 0.0, minimum=0.0),
    )


REFERENCES: Dict[str, ReferenceType] = {}


def register(reference_type: ReferenceType) -> ReferenceType:
    """Add ``reference_type`` to the registry (its name must be new)."""
    if reference_type.name in REFERENCES:
        raise ValueError(f"reference type {reference_type.name!r} is registered already")
    REFERENCES[reference_type.name] = reference_type
    return reference_type


for _type in (
    ReferenceType(
        "deluca_1989_fig5",
        "joints 2-3 +-80 deg, 9 s (De Luca, Paesano, Ulivi 1989 Fig. 5)",
        lambda section, joints, period: trajectories.deluca_1989_reference(period),
    ),
    ReferenceType(
        "back_and_forth_trapezoid",
        "a trapezoidal stroke there and back",
        _trapezoid,
        (
            _UNIT,
            _START,
            _number("travel", "unit", per_joint=True),
            _number("max_velocity", "unit/s", per_joint=True),
            _number("max_acceleration", "unit/s^2", per_joint=True),
            _number("dwell", "s between the strokes", default=0.0),
            _FINAL_HOLD,
        ),
    ),
    ReferenceType(
        "quintic",
        "a fifth-order point-to-point move, then held",
        _quintic,
        (
            _UNIT,
            _START,
            _number("final", "unit", per_joint=True),
            _number("move_time", "s"),
            _number("duration", "s"),
        ),
    ),
    ReferenceType(
        "kavli_1992",
        "Kavli's fifth-order polynomial, mirrored after a delay (Fig. 9), in resolver units",
        _kavli,
        (_number("delay", "s before the mirrored stroke", default=0.5), _FINAL_HOLD),
    ),
    ReferenceType(
        "oh_1988_eq28",
        "the cubic (28) of Oh, Bien, Suh 1988, two joints, 1 s",
        lambda section, joints, period: trajectories.oh_1988_two_link_reference(period),
    ),
    ReferenceType(
        "oh_1988_eq20",
        "the reference (20) of Oh, Bien, Suh 1988 Example 1",
        lambda section, joints, period: trajectories.oh_1988_example1_reference(period),
    ),
    ReferenceType(
        "csv",
        "a user's trajectory in a csv file (time, then one column per joint)",
        _csv,
        (ParameterSpec("reference.path", "", "the csv file"),),
    ),
    ReferenceType(
        "bag",
        "a trajectory_msgs/JointTrajectory in a rosbag2 bag",
        _bag,
        (
            ParameterSpec("reference.path", "", "the bag"),
            ParameterSpec("reference.topic", "", 'the JointTrajectory topic ("": the first one)'),
        ),
    ),
):
    register(_type)


def reference_type(name: str, source: str = "parameters") -> ReferenceType:
    """The registered type ``name``; ParameterError naming the registered ones otherwise."""
    if name not in REFERENCES:
        raise ParameterError(
            f"{source}: parameter 'reference.type' is {name!r}; expected one of "
            f"{sorted(REFERENCES)}"
        )
    return REFERENCES[name]


def build_reference(
    section: Parameters, joint_names: Sequence[str], sample_period: float
) -> trajectories.Reference:
    """The reference of ``reference.*``; ``scale`` and ``offset`` (per joint) map a profile onto
    the joints as offset + scale x profile (Kavli's one-axis profile in resolver units onto a
    robot's joints in radians, as the controller plays it)."""
    kind = reference_type(section.string("type"), section.source)
    names = tuple(joint_names)
    reference = kind.build(section, names, sample_period)
    n = len(names)
    scale, offset = (
        np.asarray(section.per_joint("scale", n, 1.0)),
        np.asarray(section.per_joint("offset", n, 0.0)),
    )
    # identity scale and no offset change nothing (and say nothing in the description)
    if (
        np.any(scale != 1.0)
        or np.any(offset != 0.0)
        or (reference.n_joints == 1 and reference.joint_names != names)
    ):
        try:
            return trajectories.scaled(
                reference, names, scale, offset, "rad" if np.any(scale != 1.0) else None
            )
        except ILCInputError as error:
            raise ParameterError(f"{section.source}: reference: {error}") from None
    if reference.joint_names != names:
        raise ParameterError(
            f"{section.source}: reference {kind.name} is for joints "
            f"{list(reference.joint_names)}, "
            f"the joints are {list(names)}"
        )
    return reference
