"""The controller's checked parameter values (``node_parameters.PARAMETERS``) turned into its
settings, its feedback law and its reference, and the values in force of its FROM_NODE entries.

``build_controller(given)`` does all of it from a flat {dotted name: value} mapping (a parameter
file read with ``ilc_formats.parameter_files``, or a node's declared parameters), without ROS;
the node runs the same function on what it declared. No rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ilc_core import trajectories
from ilc_core.control import amp_gains_to_torque
from ilc_core.models.elastic_1992 import ElasticArm1992, ElasticArm1992Parameters
from ilc_core.models.two_link_1988 import TwoLink1988Parameters, TwoLinkArm1988
from ilc_core.identification.excitation import ExcitationSchedule
from ilc_core.scenario.plant_spec import build_reference
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters

from .excitation_settings import excitation_schedule, trial_indices, trials_in_force
from .feedback_law import FeedbackLaw
from .node_parameters import DEFAULT_TRIAL_DIRECTORY, PARAMETERS

_PER_JOINT_REFERENCE = ("start", "travel", "max_velocity", "max_acceleration", "final")
_SCALAR_REFERENCE = ("dwell", "final_hold", "move_time", "duration", "delay")
# reference.type -> the reference.* numbers it uses, with their defaults (None: required)
REFERENCE_KEYS = {
    "back_and_forth_trapezoid": {"start": None, "travel": None, "max_velocity": None, "max_acceleration": None,
                                 "dwell": 0.0, "final_hold": 0.0},
    "quintic": {"start": None, "final": None, "move_time": None, "duration": None},
    "kavli_1992": {"delay": 0.5, "final_hold": 0.0},
}
PLACEHOLDER = 0.0


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    joints: Tuple[str, ...]
    actuated_joints: Tuple[str, ...]
    fed_back_joints: Tuple[str, ...]
    sample_period: float
    injection: str
    controller_type: str
    kp: Tuple[float, ...]                 # N m/rad, per joint
    kd: Tuple[float, ...]                 # N m s/rad, per joint
    effort_limit: Tuple[float, ...]       # N m per joint, inf: no limit
    trial_count: int
    first_index: int
    start_delay: float
    directory: str                        # absolute
    storage: str
    compression: str                      # none | zstd (ilc_core.trial_bag.COMPRESSIONS)
    publish_signals: bool
    reset_mode: str
    reset_service: str
    reset_timeout: float
    move_duration: float
    settle_time: float
    learner_service: str
    learner_timeout: float
    learner_fallback: str
    state_timeout: float
    max_position_error: Optional[np.ndarray]  # rad per joint; None: no bound
    excitation: Optional[ExcitationSchedule] = None   # the identification trials; None: excitation.kind none
    between_trials: str = "hold"          # between_trials.mode (between_trials.py)

    @property
    def effort_limit_or_none(self) -> Optional[Tuple[float, ...]]:
        return None if all(math.isinf(limit) for limit in self.effort_limit) else self.effort_limit


@dataclasses.dataclass(frozen=True)
class Controller:
    """What a controller node is made of, and the values in force of its FROM_NODE entries."""

    settings: ControllerSettings
    law: FeedbackLaw
    reference: trajectories.Reference
    in_force: Dict[str, Any]
    values: Dict[str, Any]                # every checked value it was built from


def _names(p: Parameters, key: str, default) -> Tuple[str, ...]:
    names = tuple(p.strings(key)) if p.has(key) else tuple(default)
    if not names or len(set(names)) != len(names):
        raise ParameterError(f"{p.source}: parameter {key!r} must be distinct joint names, got {list(names)}")
    return names


def per_joint(value, n: int, key: str, source: str, positive: bool = False) -> Tuple[float, ...]:
    """One number for all joints, or a list of n: n floats; ParameterError naming ``key`` otherwise."""
    values = [float(value)] * n if isinstance(value, (int, float)) and not isinstance(value, bool) else \
        [float(item) for item in value]
    if len(values) != n:
        raise ParameterError(f"{source}: parameter {key!r} needs one value, or one per joint ({n}), got {len(values)}")
    if positive and any(not item > 0.0 for item in values):
        raise ParameterError(f"{source}: parameter {key!r} must be positive (.inf: no limit), got {values}")
    return tuple(values)


def gains(values: Mapping[str, Any], n: int, source: str = "parameters") -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """(kp, kd) in N m/rad and N m s/rad: given, or the amplifier gains times the torque constants."""
    has_kp, has_kd = "controller.kp" in values, "controller.kd" in values
    if has_kp or has_kd:
        if not (has_kp and has_kd):
            missing, given = ("controller.kd", "controller.kp") if has_kp else ("controller.kp", "controller.kd")
            raise ParameterError(f"{source}: parameter {missing!r} is required with {given!r}")
        return (per_joint(values["controller.kp"], n, "controller.kp", source),
                per_joint(values["controller.kd"], n, "controller.kd", source))
    amps = {key: per_joint(values.get(f"controller.{key}", PLACEHOLDER), n, f"controller.{key}", source)
            for key in ("kp_amp", "kd_amp", "torque_constant")}
    if not any(amps["kp_amp"]) or not all(amps["torque_constant"]):
        raise ParameterError(f"{source}: no gains: give controller.kp and controller.kd (N m/rad, N m s/rad), or "
                             "controller.kp_amp, controller.kd_amp (A/rad, A s/rad) and controller.torque_constant "
                             "(N m/A, positive)")
    constant = amps["torque_constant"]
    return (tuple(amp_gains_to_torque(amps["kp_amp"], constant).tolist()),
            tuple(amp_gains_to_torque(amps["kd_amp"], constant).tolist()))


def bound(value, n: int, key: str, source: str) -> Optional[np.ndarray]:
    """A per-joint bound, or None when every joint is unbounded (.inf)."""
    limits = per_joint(value, n, key, source, positive=True)
    return None if all(math.isinf(limit) for limit in limits) else np.asarray(limits, dtype=float)


def settings_from_parameters(values: Mapping[str, Any], source: str = "parameters") -> ControllerSettings:
    """The settings from checked values (``PARAMETERS.values(...)``: defaults filled in)."""
    p = Parameters(values, source)
    joints = _names(p, "joints", ())
    actuated = _names(p, "actuated_joints", joints)
    fed_back = _names(p, "controller.fed_back_joints", actuated)
    for key, names in (("actuated_joints", actuated), ("controller.fed_back_joints", fed_back)):
        if len(names) != len(joints):
            raise ParameterError(f"{source}: parameter {key!r} has {len(names)} names for {len(joints)} joints")
    n = len(joints)
    kp, kd = gains(values, n, source)
    directory = pathlib.Path(values.get("trial.directory") or DEFAULT_TRIAL_DIRECTORY).expanduser().resolve()
    settings = ControllerSettings(
        joints=joints, actuated_joints=actuated, fed_back_joints=fed_back,
        sample_period=p.number("sample_period", strictly_positive=True),
        injection=p.string("controller.injection"), controller_type=p.string("controller.type"),
        kp=kp, kd=kd, effort_limit=per_joint(values["controller.effort_limit"], n, "controller.effort_limit", source,
                                             positive=True),
        trial_count=p.integer("trial.count", minimum=0), first_index=p.integer("trial.first_index", minimum=1),
        start_delay=p.number("trial.start_delay", minimum=0.0), directory=str(directory),
        storage=p.string("trial.storage"), compression=p.string("trial.compression"),
        publish_signals=p.boolean("trial.publish_signals"),
        reset_mode=p.string("reset.mode"), reset_service=p.string("reset.service"),
        reset_timeout=p.number("reset.timeout", strictly_positive=True),
        move_duration=p.number("reset.move_duration", strictly_positive=True),
        settle_time=p.number("reset.settle_time", minimum=0.0),
        learner_service=p.string("learner.service"), learner_timeout=p.number("learner.timeout", minimum=0.0),
        learner_fallback=p.string("learner.fallback"),
        state_timeout=p.number("watchdog.state_timeout", strictly_positive=True),
        between_trials=p.string("between_trials.mode"),
        max_position_error=bound(values["watchdog.max_position_error"], n, "watchdog.max_position_error", source))
    return with_excitation(settings, values, source)


def with_excitation(settings: ControllerSettings, values: Mapping[str, Any], source: str) -> ControllerSettings:
    """``settings`` with the excitation of ``values`` (its safe amplitude from their gains and limit)."""
    return dataclasses.replace(settings, excitation=excitation_schedule(
        values, settings.injection, settings.sample_period, settings.kp, settings.effort_limit_or_none, source))


def _in_joint_order(model_function, model_joints, joints):
    """A model's q -> g(q) for the controller's joint order: by name when the controller names the
    model's joints in another order, by position when it names them differently."""
    if tuple(joints) == tuple(model_joints) or sorted(joints) != sorted(model_joints):
        return model_function
    to_model = np.array([list(joints).index(name) for name in model_joints])
    to_controller = np.argsort(to_model)
    return lambda q: model_function(np.asarray(q)[to_model])[to_controller]


def _count(values, key: str, count: int, source: str, what: str) -> Tuple[float, ...]:
    numbers = [values] if isinstance(values, (int, float)) else list(values)
    if len(numbers) != count or not any(numbers):
        raise ParameterError(f"{source}: parameter {key!r} needs {count} values ({what}), got {numbers}")
    return tuple(float(number) for number in numbers)


def feedback_law_from_parameters(values: Mapping[str, Any], settings: ControllerSettings,
                                 source: str = "parameters") -> FeedbackLaw:
    """The feedback law with the gains and the effort limit of ``settings``."""
    p = Parameters(values, source)
    c = p.section("controller")
    n = len(settings.joints)
    gravity, stiffness = None, None
    if settings.controller_type == "motor_pd":
        if n != 2:
            raise ParameterError(f"{source}: motor_pd is the two-link elastic arm's law; joints are "
                                 f"{list(settings.joints)}")
        arm = ElasticArm1992(ElasticArm1992Parameters(
            a=_count(values["plant.a"], "plant.a", 8, source, "a1..a8 of (16)"),
            stiffness=_count(values["plant.stiffness"], "plant.stiffness", 2, source, "K_E per joint"),
            gravity_scale=p.number("plant.gravity_scale", minimum=0.0), joint_names=settings.joints))
        gravity, stiffness = arm.gravity, arm.stiffness
    elif c.string("gravity_compensation") == "two_link_1988":
        if n != 2:
            raise ParameterError(f"{source}: two_link_1988 gravity needs two joints, got {list(settings.joints)}")
        g = c.section("gravity_model")
        arm = TwoLinkArm1988(TwoLink1988Parameters(
            mass1=g.number("mass1", strictly_positive=True), mass2=g.number("mass2", strictly_positive=True),
            length=g.number("length", strictly_positive=True), gravity=g.number("gravity", minimum=0.0)))
        gravity = _in_joint_order(arm.gravity, arm.joint_names, settings.joints)
    try:
        return FeedbackLaw(settings.controller_type, settings.joints, settings.actuated_joints,
                           settings.fed_back_joints, list(settings.kp), list(settings.kd), settings.injection,
                           settings.effort_limit_or_none, gravity, stiffness)
    except ILCInputError as error:
        raise ParameterError(f"{source}: {error}") from None


def reference_from_parameters(values: Mapping[str, Any], settings: ControllerSettings,
                              source: str = "parameters") -> trajectories.Reference:
    """The reference of every trial, on the control period's grid, for the tracked joints."""
    joints, period = settings.joints, settings.sample_period
    kind = values["reference.type"]
    if kind in ("csv", "bag") and not values.get("reference.path"):
        raise ParameterError(f"{source}: parameter 'reference.path' is required with reference.type {kind!r}")
    try:
        if kind == "bag":
            from ilc_core.trial_bag import reference_from_bag
            reference = reference_from_bag(values["reference.path"], period, joints, values.get("reference.topic") or None)
        elif kind == "deluca_1989_fig5":
            reference = trajectories.deluca_1989_reference(period)
            if reference.joint_names != tuple(joints):
                raise ParameterError(f"{source}: reference deluca_1989_fig5 is for joints "
                                     f"{list(reference.joint_names)}, the controller's are {list(joints)}")
        else:
            # The scenario files' reference.* keys, read by the core's builder (the learner's too, so
            # that both build the same reference, scale and offset included).
            used = {"type", "unit", "path", "scale", "offset", *REFERENCE_KEYS.get(kind, ())}
            keys = {key: value for key, value in values.items()
                    if key.startswith("reference.") and key.split(".", 1)[1] in used}
            reference = build_reference(Parameters(keys, source).section("reference"), joints, period)
    except ParameterError:
        raise
    except ILCInputError as error:
        raise ParameterError(f"{source}: reference: {error}") from None
    if not math.isclose(reference.sample_period, period, rel_tol=1e-12):
        raise ParameterError(f"{source}: reference sampled at {reference.sample_period} s, control period {period} s")
    return reference


def values_in_force(values: Mapping[str, Any], settings: ControllerSettings, source: str = "parameters") -> Dict[str, Any]:
    """The FROM_NODE entries as the node uses them (for ``show_values_in_force``)."""
    n = len(settings.joints)
    in_force: Dict[str, Any] = {
        "actuated_joints": list(settings.actuated_joints),
        "controller.fed_back_joints": list(settings.fed_back_joints),
        "controller.kp": list(settings.kp), "controller.kd": list(settings.kd),
        "trial.directory": settings.directory,
        "excitation.trials": trials_in_force(trial_indices(values.get("excitation.trials", ()), source)),
    }
    used = REFERENCE_KEYS.get(values["reference.type"], {})
    for key in _PER_JOINT_REFERENCE + _SCALAR_REFERENCE:
        name = f"reference.{key}"
        if key in used:
            value = values.get(name, used[key])
            in_force[name] = list(per_joint(value, n, name, source)) if key in _PER_JOINT_REFERENCE else float(value)
        else:
            in_force[name] = values.get(name, PLACEHOLDER)
    for key, default in (("scale", 1.0), ("offset", 0.0)):  # as the core's builder applies them
        name = f"reference.{key}"
        in_force[name] = list(per_joint(values.get(name, default), n, name, source))
    return in_force


def build_controller(given: Mapping[str, Any], source: str = "parameters", checked: bool = False) -> Controller:
    """Settings, law, reference and values in force from the parameters ``given`` (flat dotted
    names; checked against the table unless ``checked``, which declare_table's values are)."""
    values = dict(given) if checked else PARAMETERS.values(given, source)
    settings = settings_from_parameters(values, source)
    law = feedback_law_from_parameters(values, settings, source)
    reference = reference_from_parameters(values, settings, source)
    return Controller(settings, law, reference, values_in_force(values, settings, source), values)


def with_runtime_values(controller: Controller, changed: Mapping[str, Any], source: str = "parameters") -> Controller:
    """``controller`` with settable parameters changed (``node_parameters.RUNTIME_SETTABLE``,
    checked by the table already): the law and the excitation rebuilt; ParameterError naming a
    value that does not fit."""
    values = dict(controller.values, **changed)
    settings, n = controller.settings, len(controller.settings.joints)
    kp = per_joint(values["controller.kp"], n, "controller.kp", source) if "controller.kp" in values else settings.kp
    kd = per_joint(values["controller.kd"], n, "controller.kd", source) if "controller.kd" in values else settings.kd
    settings = dataclasses.replace(
        settings, kp=kp, kd=kd,
        effort_limit=per_joint(values["controller.effort_limit"], n, "controller.effort_limit", source, positive=True),
        max_position_error=bound(values["watchdog.max_position_error"], n, "watchdog.max_position_error", source))
    settings = with_excitation(settings, values, source)
    law = feedback_law_from_parameters(values, settings, source)
    in_force = dict(controller.in_force, **{
        "controller.kp": list(kp), "controller.kd": list(kd),
        "excitation.trials": trials_in_force(trial_indices(values.get("excitation.trials", ()), source))})
    return Controller(settings, law, controller.reference, in_force, values)
