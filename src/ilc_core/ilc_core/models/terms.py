"""Model terms a feedback law compensates with, in one registry keyed by name.

A feedback controller stays generic: it names a model term (the controller's
``controller.gravity_compensation``) and the term, built from its own parameters, gives what the
law adds to its PD: the gravity g(q) in the controller's joint order and, for an elastic-joint
arm, the joint stiffness K_E that the motor-side PD needs. Each :class:`ModelTerm` declares the
parameters it reads (full dotted names, as parameter-table entries with their defaults), so a
controller declares exactly the parameters of the term it is configured with.

The papers' terms are registered here, next to their models:

* ``two_link_1988``: G(q) of eq. (27) of Oh, Bien, Suh 1988 (``controller.gravity_model.*``);
* ``elastic_arm_1992``: e1(q) and K_E of De Luca & Ulivi 1992, eqs. (13), (16), (17) (``plant.a``,
  ``plant.stiffness``, ``plant.gravity_scale``: the scenario files' keys of the same numbers).

A new robot's model is a module in this package and one :func:`register` call.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ilc_core.models.elastic_1992 import ElasticArm1992, ElasticArm1992Parameters
from ilc_core.models.two_link_1988 import TwoLink1988Parameters, TwoLinkArm1988
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError
from ilc_formats.parameter_table import REQUIRED, ParameterSpec, ParameterTable, ParameterType

Gravity = Callable[[np.ndarray], np.ndarray]
NO_MODEL = "none"


@dataclasses.dataclass(frozen=True)
class ModelTerms:
    """What a model gives a feedback law, in the controller's joint order."""

    gravity: Gravity  # q -> g(q), N m per joint
    stiffness: Optional[np.ndarray] = None  # K_E per joint, N m/rad (elastic joints); None: rigid


# (checked parameter values by full name, the controller's joint names) -> the terms
TermBuilder = Callable[[Mapping[str, Any], Tuple[str, ...]], ModelTerms]


@dataclasses.dataclass(frozen=True)
class ModelTerm:
    """A registered model: its name, what it is, the parameters it reads and how it is built."""

    name: str
    description: str
    parameters: Tuple[ParameterSpec, ...]
    build_terms: TermBuilder
    gives_stiffness: bool = False  # an elastic-joint model (for the motor-side PD)

    @property
    def keys(self) -> Tuple[str, ...]:
        return tuple(spec.name for spec in self.parameters)

    def build(
        self, given: Mapping[str, Any], joint_names: Sequence[str], source: str = "parameters"
    ) -> ModelTerms:
        """The terms for ``joint_names`` from ``given`` (flat dotted names; its own keys are
        checked, defaults filled in). ParameterError naming the model and the problem."""
        values = ParameterTable(self.name, self.parameters).values(given, source)
        try:
            return self.build_terms(values, tuple(joint_names))
        except ILCInputError as error:
            raise ParameterError(
                f"{source}: model {self.name} ({', '.join(self.keys)}): {error}"
            ) from None


MODEL_TERMS: Dict[str, ModelTerm] = {}


def register(term: ModelTerm) -> ModelTerm:
    """Add ``term`` to the registry (its name must be new, and not ``none``)."""
    if term.name in MODEL_TERMS or term.name == NO_MODEL:
        raise ValueError(f"model term {term.name!r} is registered already (or reserved)")
    MODEL_TERMS[term.name] = term
    return term


def model_term(name: str, source: str = "parameters") -> ModelTerm:
    """The registered term ``name``; ParameterError naming the registered ones otherwise."""
    if name not in MODEL_TERMS:
        raise ParameterError(
            f"{source}: no model term {name!r}; registered: {sorted(MODEL_TERMS)}"
        )
    return MODEL_TERMS[name]


def in_joint_order(
    model_gravity: Gravity, model_joints: Sequence[str], joints: Sequence[str]
) -> Gravity:
    """A model's q -> g(q) for the controller's joint order: by name when the controller names the
    model's joints in another order, by position when it names them differently."""
    if tuple(joints) == tuple(model_joints) or sorted(joints) != sorted(model_joints):
        return model_gravity
    to_model = np.array([list(joints).index(name) for name in model_joints])
    to_controller = np.argsort(to_model)
    return lambda q: model_gravity(np.asarray(q)[to_model])[to_controller]


def _two_joints(name: str, joints: Tuple[str, ...]) -> None:
    if len(joints) != 2:
        raise ILCInputError(f"{name} is a two-link arm; the joints are {list(joints)}")


def _count(values: Mapping[str, Any], key: str, count: int, what: str) -> Tuple[float, ...]:
    numbers = list(values[key])
    if len(numbers) != count or not any(numbers):
        raise ILCInputError(f"parameter {key!r} needs {count} values ({what}), got {numbers}")
    return tuple(float(number) for number in numbers)


def _two_link_1988(values: Mapping[str, Any], joints: Tuple[str, ...]) -> ModelTerms:
    _two_joints("two_link_1988", joints)
    g = "controller.gravity_model."
    arm = TwoLinkArm1988(
        TwoLink1988Parameters(
            mass1=values[g + "mass1"],
            mass2=values[g + "mass2"],
            length=values[g + "length"],
            gravity=values[g + "gravity"],
        )
    )
    return ModelTerms(in_joint_order(arm.gravity, arm.joint_names, joints))


def _elastic_arm_1992(values: Mapping[str, Any], joints: Tuple[str, ...]) -> ModelTerms:
    _two_joints("elastic_arm_1992", joints)
    arm = ElasticArm1992(
        ElasticArm1992Parameters(
            a=_count(values, "plant.a", 8, "a1..a8 of (16)"),
            stiffness=_count(values, "plant.stiffness", 2, "K_E per joint"),
            gravity_scale=values["plant.gravity_scale"],
            joint_names=joints,
        )
    )
    return ModelTerms(arm.gravity, arm.stiffness)


def _kg_m(name: str, description: str) -> ParameterSpec:
    return ParameterSpec(
        f"controller.gravity_model.{name}",
        REQUIRED,
        description,
        type=ParameterType.DOUBLE,
        minimum=0.0,
    )


register(
    ModelTerm(
        "two_link_1988",
        "G(q) of eq. (27) of Oh, Bien, Suh 1988 (Table I's modelled values in "
        "params/controller_oh_1988.yaml)",
        (
            _kg_m("mass1", "kg, link 1 (two_link_1988)"),
            _kg_m("mass2", "kg, link 2 (two_link_1988)"),
            _kg_m("length", "m, both links (two_link_1988)"),
            ParameterSpec(
                "controller.gravity_model.gravity", 9.81, "m/s^2 (two_link_1988)", minimum=0.0
            ),
        ),
        _two_link_1988,
    )
)
register(
    ModelTerm(
        "elastic_arm_1992",
        "e1(q) and K_E of De Luca & Ulivi 1992 (the motor-side PD of eqs. (2)/(15))",
        (
            ParameterSpec(
                "plant.a",
                REQUIRED,
                "a1..a8 of (16) of De Luca & Ulivi 1992, the link gravity e1 uses a7, "
                "a8 (elastic_arm_1992)",
                type=ParameterType.DOUBLE_ARRAY,
            ),
            ParameterSpec(
                "plant.stiffness",
                REQUIRED,
                "joint stiffness K_E per joint, N m/rad (elastic_arm_1992)",
                type=ParameterType.DOUBLE_ARRAY,
                minimum=0.0,
            ),
            ParameterSpec(
                "plant.gravity_scale", 1.0, "scale of e1(q) (elastic_arm_1992)", minimum=0.0
            ),
        ),
        _elastic_arm_1992,
        gives_stiffness=True,
    )
)
