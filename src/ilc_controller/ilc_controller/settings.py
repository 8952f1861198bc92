"""The controller's checked parameter values (``node_parameters.PARAMETERS``) turned into its
settings, its feedback law and its reference, and the values in force of its FROM_NODE entries.

``build_controller(given)`` does all of it from a flat {dotted name: value} mapping (a parameter
file read with ``ilc_formats.parameter_files``, or a node's declared parameters), without ROS;
the node runs the same function on what it declared. No rclpy here.

No robot is known here: the feedback law is one of ``feedback_law.LAWS`` (``controller.type``),
the model it compensates with a term of ``ilc_core.models.terms`` named by
``controller.gravity_compensation``, and the reference one of ``ilc_core.scenario.reference_spec``
(``reference.type``); each declares its own parameters (``node_parameters.configuration_table``).
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

from ilc_core import trajectories
from ilc_core.control import amp_gains_to_torque
from ilc_core.identification.excitation import ExcitationSchedule
from ilc_core.models.terms import MODEL_TERMS, NO_MODEL, ModelTerms, model_term
from ilc_core.scenario.reference_spec import build_reference, reference_type
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_formats.parameter_table import ParameterTable, ParameterType

from .between_trials import BetweenTrialsMode
from .command_output import CommandInterface, command_order
from .excitation_settings import excitation_schedule, trial_indices, trials_in_force
from .feedback_law import LAWS, ControllerType, FeedbackLaw
from .node_parameters import (DEFAULT_TRIAL_DIRECTORY, PARAMETERS, LearnerFallback, ResetMode,
                              configuration_table)

UNUSED_GAIN = 0.0   # kp_amp, kd_amp, torque_constant when controller.kp / kd are given


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    joints: Tuple[str, ...]
    actuated_joints: Tuple[str, ...]
    fed_back_joints: Tuple[str, ...]
    sample_period: float
    injection: str
    controller_type: ControllerType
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
    reset_mode: ResetMode
    reset_service: str
    reset_timeout: float
    move_duration: float
    settle_time: float
    learner_service: str
    learner_timeout: float
    learner_fallback: LearnerFallback
    state_timeout: float
    max_position_error: Optional[np.ndarray]  # rad per joint; None: no bound
    # the identification trials; None: excitation.kind none
    excitation: Optional[ExcitationSchedule] = None
    between_trials: BetweenTrialsMode = BetweenTrialsMode.HOLD  # between_trials.mode
    # command.*: where the commands go (command_output.py); command_joints: the forward
    # controller's joints, a permutation of actuated_joints
    command_interface: CommandInterface = CommandInterface.EFFORT_COMMANDS
    command_controller: str = "effort_controller"
    command_joints: Tuple[str, ...] = ()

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
    table: ParameterTable = PARAMETERS    # its parameters: PARAMETERS and its configuration's


def _names(p: Parameters, key: str, default) -> Tuple[str, ...]:
    names = tuple(p.strings(key)) if p.has(key) else tuple(default)
    if not names or len(set(names)) != len(names):
        raise ParameterError(f"{p.source}: parameter {key!r} must be distinct joint names, "
                             f"got {list(names)}")
    return names


def per_joint(value, n: int, key: str, source: str, positive: bool = False) -> Tuple[float, ...]:
    """One number for all joints, or a list of n: n floats; ParameterError naming ``key``
    otherwise."""
    values = [float(value)] * n if isinstance(value, (int, float)) and \
        not isinstance(value, bool) else [float(item) for item in value]
    if len(values) != n:
        raise ParameterError(f"{source}: parameter {key!r} needs one value, or one per joint "
                             f"({n}), got {len(values)}")
    if positive and any(not item > 0.0 for item in values):
        raise ParameterError(f"{source}: parameter {key!r} must be positive (.inf: no limit), "
                             f"got {values}")
    return tuple(values)


def gains(values: Mapping[str, Any], n: int,
          source: str = "parameters") -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
    """(kp, kd) in N m/rad and N m s/rad: given, or the amplifier gains times the torque
    constants."""
    has_kp, has_kd = "controller.kp" in values, "controller.kd" in values
    if has_kp or has_kd:
        if not (has_kp and has_kd):
            missing, given = (("controller.kd", "controller.kp") if has_kp
                              else ("controller.kp", "controller.kd"))
            raise ParameterError(f"{source}: parameter {missing!r} is required with {given!r}")
        return (per_joint(values["controller.kp"], n, "controller.kp", source),
                per_joint(values["controller.kd"], n, "controller.kd", source))
    amps = {key: per_joint(values.get(f"controller.{key}", UNUSED_GAIN), n, f"controller.{key}",
                           source)
            for key in ("kp_amp", "kd_amp", "torque_constant")}
    if not any(amps["kp_amp"]) or not all(amps["torque_constant"]):
        raise ParameterError(f"{source}: no gains: give controller.kp and controller.kd "
                             "(N m/rad, N m s/rad), or controller.kp_amp, controller.kd_amp "
                             "(A/rad, A s/rad) and controller.torque_constant "
                             "(N m/A, positive)")
    constant = amps["torque_constant"]
    return (tuple(amp_gains_to_torque(amps["kp_amp"], constant).tolist()),
            tuple(amp_gains_to_torque(amps["kd_amp"], constant).tolist()))


def bound(value, n: int, key: str, source: str) -> Optional[np.ndarray]:
    """A per-joint bound, or None when every joint is unbounded (.inf)."""
    limits = per_joint(value, n, key, source, positive=True)
    return None if all(math.isinf(limit) for limit in limits) else np.asarray(limits, dtype=float)


def _controller_name(name: str, source: str) -> str:
    """``command.controller``: a ros2_control controller's name (a topic name's part)."""
    stripped = name.strip("/")
    if not stripped or any(not (c.isalnum() or c in "_/") for c in stripped) \
            or stripped[0].isdigit() or "//" in stripped:
        raise ParameterError(f"{source}: parameter 'command.controller' {name!r} is not a "
                             "controller name (letters, digits, _ and /, not starting with a "
                             "digit)")
    return stripped


def settings_from_parameters(values: Mapping[str, Any],
                             source: str = "parameters") -> ControllerSettings:
    """The settings from checked values (``PARAMETERS.values(...)``: defaults filled in)."""
    p = Parameters(values, source)
    joints = _names(p, "joints", ())
    actuated = _names(p, "actuated_joints", joints)
    fed_back = _names(p, "controller.fed_back_joints", actuated)
    for key, names in (("actuated_joints", actuated), ("controller.fed_back_joints", fed_back)):
        if len(names) != len(joints):
            raise ParameterError(f"{source}: parameter {key!r} has {len(names)} names for "
                                 f"{len(joints)} joints")
    command_joints = _names(p, "command.joints", actuated)
    command_order(actuated, command_joints, source)  # each actuated joint once, or refused
    n = len(joints)
    kp, kd = gains(values, n, source)
    directory = pathlib.Path(values.get("trial.directory")
                             or DEFAULT_TRIAL_DIRECTORY).expanduser().resolve()
    settings = ControllerSettings(
        joints=joints, actuated_joints=actuated, fed_back_joints=fed_back,
        sample_period=p.number("sample_period", strictly_positive=True),
        injection=p.string("controller.injection"),
        controller_type=ControllerType(p.string("controller.type")),
        kp=kp, kd=kd, effort_limit=per_joint(values["controller.effort_limit"], n,
                                             "controller.effort_limit", source, positive=True),
        trial_count=p.integer("trial.count", minimum=0),
        first_index=p.integer("trial.first_index", minimum=1),
        start_delay=p.number("trial.start_delay", minimum=0.0), directory=str(directory),
        storage=p.string("trial.storage"), compression=p.string("trial.compression"),
        publish_signals=p.boolean("trial.publish_signals"),
        reset_mode=ResetMode(p.string("reset.mode")), reset_service=p.string("reset.service"),
        reset_timeout=p.number("reset.timeout", strictly_positive=True),
        move_duration=p.number("reset.move_duration", strictly_positive=True),
        settle_time=p.number("reset.settle_time", minimum=0.0),
        learner_service=p.string("learner.service"),
        learner_timeout=p.number("learner.timeout", minimum=0.0),
        learner_fallback=LearnerFallback(p.string("learner.fallback")),
        state_timeout=p.number("watchdog.state_timeout", strictly_positive=True),
        between_trials=BetweenTrialsMode(p.string("between_trials.mode")),
        command_interface=CommandInterface(p.string("command.interface")),
        command_controller=_controller_name(p.string("command.controller"), source),
        command_joints=command_joints,
        max_position_error=bound(values["watchdog.max_position_error"], n,
                                 "watchdog.max_position_error", source))
    return with_excitation(settings, values, source)


def with_excitation(settings: ControllerSettings, values: Mapping[str, Any],
                    source: str) -> ControllerSettings:
    """``settings`` with the excitation of ``values`` (its safe amplitude from their gains and
    limit)."""
    return dataclasses.replace(settings, excitation=excitation_schedule(
        values, settings.injection, settings.sample_period, settings.kp,
        settings.effort_limit_or_none, source))


def model_terms(
    values: Mapping[str, Any], settings: ControllerSettings, source: str = "parameters"
) -> Optional[ModelTerms]:
    """The terms of the model ``controller.gravity_compensation`` names (None: none), refused when
    the law needs what the model does not give (the motor-side PD: the joint stiffness)."""
    law = LAWS[settings.controller_type]
    name = values.get("controller.gravity_compensation", NO_MODEL)
    if law.needs_stiffness and (name == NO_MODEL or not model_term(name, source).gives_stiffness):
        elastic = [
            f"{term.name} ({', '.join(term.keys)})"
            for term in MODEL_TERMS.values()
            if term.gives_stiffness
        ]
        raise ParameterError(
            f"{source}: controller.type {law.name} needs the link gravity and the joint stiffness "
            f"of an elastic-joint model: controller.gravity_compensation one of "
            f"{'; '.join(elastic)}, got {name!r}"
        )
    if name == NO_MODEL:
        return None
    return model_term(name, source).build(values, settings.joints, source)


def feedback_law_from_parameters(
    values: Mapping[str, Any], settings: ControllerSettings, source: str = "parameters"
) -> FeedbackLaw:
    """The feedback law with the gains and the effort limit of ``settings``, and its model's
    terms."""
    terms = model_terms(values, settings, source)
    try:
        return FeedbackLaw(
            settings.controller_type,
            settings.joints,
            settings.actuated_joints,
            settings.fed_back_joints,
            list(settings.kp),
            list(settings.kd),
            settings.injection,
            settings.effort_limit_or_none,
            None if terms is None else terms.gravity,
            None if terms is None else terms.stiffness,
        )
    except ILCInputError as error:
        raise ParameterError(f"{source}: {error}") from None


def reference_from_parameters(
    values: Mapping[str, Any], settings: ControllerSettings, source: str = "parameters"
) -> trajectories.Reference:
    """The reference of every trial, on the control period's grid, for the tracked joints (the
    scenario files' reference.* keys, read by the core's builder: the learner's too, so that both
    build the same reference, scale and offset included)."""
    joints, period = settings.joints, settings.sample_period
    try:
        reference = build_reference(
            Parameters(values, source).section("reference"), joints, period
        )
    except ParameterError:
        raise
    except ILCInputError as error:
        raise ParameterError(f"{source}: reference: {error}") from None
    if not math.isclose(reference.sample_period, period, rel_tol=1e-12):
        raise ParameterError(
            f"{source}: reference sampled at {reference.sample_period} s, control period "
            f"{period} s"
        )
    return reference


def values_in_force(
    values: Mapping[str, Any], settings: ControllerSettings, source: str = "parameters"
) -> Dict[str, Any]:
    """The FROM_NODE entries as the node uses them (for ``show_values_in_force``)."""
    n = len(settings.joints)
    in_force: Dict[str, Any] = {
        "actuated_joints": list(settings.actuated_joints),
        "controller.fed_back_joints": list(settings.fed_back_joints),
        "command.joints": list(settings.command_joints),
        "controller.kp": list(settings.kp),
        "controller.kd": list(settings.kd),
        "trial.directory": settings.directory,
        # a controller alone; the node says direct when it is handed a robot (hardware_port.py)
        "hardware.port": values.get("hardware.port") or "topics",
        "trial.signals_publish_rate": float(values.get("trial.signals_publish_rate") or 0.0),
        "excitation.trials": trials_in_force(
            trial_indices(values.get("excitation.trials", ()), source)
        ),
    }
    for spec in reference_type(values["reference.type"], source).parameters:
        # the numbers of the reference type, defaults resolved (a required one was given: the
        # reference was built from it)
        if spec.type is ParameterType.NUMBER_OR_LIST:
            in_force[spec.name] = list(
                per_joint(values.get(spec.name, spec.default), n, spec.name, source)
            )
        elif spec.type is ParameterType.DOUBLE:
            in_force[spec.name] = float(values.get(spec.name, spec.default))
    for key, default in (
        ("scale", 1.0),
        ("offset", 0.0),
    ):  # every type's, as the core's builder applies them
        name = f"reference.{key}"
        in_force[name] = list(per_joint(values.get(name, default), n, name, source))
    return in_force


def controller_table(values: Mapping[str, Any], source: str = "parameters") -> ParameterTable:
    """The whole table of the configuration ``values`` names: PARAMETERS and its own entries."""
    return PARAMETERS + configuration_table(values, source)


def checked_values(given: Mapping[str, Any], source: str = "parameters") -> Dict[str, Any]:
    """``given`` checked as a node declares it: PARAMETERS first, then the entries of the
    configuration they name (defaults filled in). Keys of neither are left out."""
    values = PARAMETERS.values(given, source)
    values.update(configuration_table(values, source).values(given, source))
    return values


def build_controller(
    given: Mapping[str, Any], source: str = "parameters", checked: bool = False
) -> Controller:
    """Settings, law, reference and values in force from the parameters ``given`` (flat dotted
    names; checked against the table unless ``checked``, which declare_table's values are)."""
    values = dict(given) if checked else checked_values(given, source)
    table = controller_table(values, source)
    settings = settings_from_parameters(values, source)
    law = feedback_law_from_parameters(values, settings, source)
    reference = reference_from_parameters(values, settings, source)
    return Controller(
        settings, law, reference, values_in_force(values, settings, source), values, table
    )


def with_runtime_values(
    controller: Controller, changed: Mapping[str, Any], source: str = "parameters"
) -> Controller:
    """``controller`` with settable parameters changed (``node_parameters.RUNTIME_SETTABLE``,
    checked by the table already): the law and the excitation rebuilt; ParameterError naming a
    value that does not fit."""
    values = dict(controller.values, **changed)
    settings, n = controller.settings, len(controller.settings.joints)
    kp = (
        per_joint(values["controller.kp"], n, "controller.kp", source)
        if "controller.kp" in values
        else settings.kp
    )
    kd = (
        per_joint(values["controller.kd"], n, "controller.kd", source)
        if "controller.kd" in values
        else settings.kd
    )
    settings = dataclasses.replace(
        settings,
        kp=kp,
        kd=kd,
        effort_limit=per_joint(
            values["controller.effort_limit"], n, "controller.effort_limit", source, positive=True
        ),
        max_position_error=bound(
            values["watchdog.max_position_error"], n, "watchdog.max_position_error", source
        ),
    )
    settings = with_excitation(settings, values, source)
    law = feedback_law_from_parameters(values, settings, source)
    in_force = dict(
        controller.in_force,
        **{
            "controller.kp": list(kp),
            "controller.kd": list(kd),
            "excitation.trials": trials_in_force(
                trial_indices(values.get("excitation.trials", ()), source)
            ),
        },
    )
    return Controller(settings, law, controller.reference, in_force, values, controller.table)
