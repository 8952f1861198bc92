"""The controller's parameters: one table (name, default or type, description) and the builders
that turn the flat {dotted name: value} mapping into a feedback law, a reference and settings.

The keys shared with the scenario files (joints, sample_period, controller.*, reference.*,
plant.a / plant.stiffness for the elastic arm's gravity) mean the same thing there, so a
scenario file and a controller file can be given together (--params-file twice). No rclpy here.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple

import numpy as np

from ilc_core import trajectories
from ilc_core.control import amp_gains_to_torque
from ilc_core.models.elastic_1992 import ElasticArm1992, ElasticArm1992Parameters
from ilc_core.models.two_link_1988 import TwoLink1988Parameters, TwoLinkArm1988
from ilc_core.trial import INJECTIONS, ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters
from ilc_core.scenario.plant_spec import build_reference

from .feedback_law import CONTROLLER_TYPES, FeedbackLaw

STRING, STRINGS, DOUBLE, DOUBLES, INTEGER, BOOL = "string", "string[]", "double", "double[]", "integer", "bool"
RESET_MODES = ("service", "move", "none")
GRAVITY_MODELS = ("none", "two_link_1988")
STORAGES = ("mcap", "sqlite3")

# name: (default, or a type name for "unset unless given", description)
PARAMETERS: Dict[str, Tuple[Any, str]] = {
    "joints": (["joint2", "joint3"], "tracked joints, the learning's joint space (elastic arm: the links)"),
    "actuated_joints": (STRINGS, "joints the commands go to, pairwise with joints (unset: = joints)"),
    "sample_period": (0.0004, "s, control period = the reference's and the memory's sample period"),
    "controller.type": ("joint_pd", "joint_pd: eq. (14) of De Luca et al. 1989 | motor_pd: eq. (2)/(15) of De Luca "
                        "& Ulivi 1992, feeding back the motors (fed_back_joints) only"),
    "controller.kp": (DOUBLES, "N m/rad per joint (or one for all); unset: kp_amp x torque_constant"),
    "controller.kd": (DOUBLES, "N m s/rad per joint (or one for all); unset: kd_amp x torque_constant"),
    "controller.kp_amp": ([22.7, 47.2], "A/rad (default: Table 1 of the 1989 paper), used with torque_constant "
                          "when controller.kp is unset"),
    "controller.kd_amp": ([20.4, 12.3], "A s/rad (default: Table 1 of the 1989 paper)"),
    "controller.torque_constant": ([45.7, 27.5], "N m/A per joint (default: Table 1 of the 1989 paper)"),
    "controller.effort_limit": (DOUBLES, "N m per joint (or one for all) the total command is clipped to; "
                                "unset: no limit"),
    "controller.injection": ("effort", "where the memory enters: effort (u = u' + v) | position_reference "
                             "(the loop tracks q_d + mu)"),
    "controller.gravity_compensation": ("none", "joint_pd: none | two_link_1988 (G(q) of eq. (27) of Oh et al. "
                                        "1988 with controller.gravity_model.*)"),
    "controller.gravity_model.mass1": (2.0, "kg (two_link_1988)"),
    "controller.gravity_model.mass2": (2.0, "kg (two_link_1988)"),
    "controller.gravity_model.length": (0.5, "m (two_link_1988)"),
    "controller.gravity_model.gravity": (9.81, "m/s^2 (two_link_1988)"),
    "controller.fed_back_joints": (STRINGS, "motor_pd: measured motor joints, pairwise (unset: = actuated_joints)"),
    "plant.a": (DOUBLES, "motor_pd: a1..a8 of (16) of De Luca & Ulivi 1992 (gravity e1 uses a7, a8)"),
    "plant.stiffness": (DOUBLES, "motor_pd: joint stiffness K_E, N m/rad"),
    "plant.gravity_scale": (1.0, "motor_pd: scale of e1(q)"),
    "reference.type": ("deluca_1989_fig5", "deluca_1989_fig5 (joints 2-3 +-80 deg, 9 s) | back_and_forth_trapezoid "
                       "| quintic | kavli_1992 | oh_1988_eq28 | csv | bag (a trajectory_msgs/JointTrajectory in a "
                       "rosbag2 bag)"),
    "reference.unit": ("rad", "rad | deg, for start, travel, final, max_velocity, max_acceleration"),
    "reference.start": (DOUBLES, "per joint (trapezoid, quintic)"),
    "reference.travel": (DOUBLES, "per joint (trapezoid)"),
    "reference.max_velocity": (DOUBLES, "per joint, unit/s (trapezoid)"),
    "reference.max_acceleration": (DOUBLES, "per joint, unit/s^2 (trapezoid)"),
    "reference.dwell": (DOUBLE, "s between the strokes (trapezoid)"),
    "reference.final_hold": (DOUBLE, "s held at the end (trapezoid, kavli_1992)"),
    "reference.final": (DOUBLES, "per joint (quintic)"),
    "reference.move_time": (DOUBLE, "s (quintic)"),
    "reference.duration": (DOUBLE, "s (quintic)"),
    "reference.delay": (DOUBLE, "s before the mirrored stroke (kavli_1992)"),
    "reference.scale": (DOUBLES, "per joint: position = offset + scale x profile (kavli_1992 is in resolver units)"),
    "reference.offset": (DOUBLES, "per joint, rad, added after scale"),
    "reference.path": (STRING, "csv or bag file of the user's trajectory"),
    "reference.topic": (STRING, "bag: the JointTrajectory topic (unset: the first one)"),
    "trial.count": (0, "trials to run one after the other from start-up (0: wait for ~/run_trial)"),
    "trial.first_index": (1, "index of the first trial (1-based, as the learner counts)"),
    "trial.start_delay": (1.0, "s of wall time before the first automatic trial (discovery)"),
    "trial.directory": ("ilc_trials", "where the trial bags go, one directory per trial"),
    "trial.storage": ("mcap", "bag storage: mcap | sqlite3"),
    "trial.publish_signals": (True, "publish reference, feedback_effort, applied_feedforward and tracking_error "
                              "live every step (for ros2 bag record, plots); the bag has them either way"),
    "reset.mode": ("service", "service: call reset.service | move: a quintic repositioning move with the PD "
                   "(a real robot) | none"),
    "reset.service": ("sim_bridge/reset", "ilc_msgs/srv/ResetJoints service"),
    "reset.timeout": (5.0, "s of wall time for the reset service"),
    "reset.move_duration": (2.0, "s of the repositioning move (move mode)"),
    "reset.settle_time": (0.5, "s held at the start after the move (move mode)"),
    "learner.service": ("ilc_learner/get_next_memory", "ilc_msgs/srv/GetNextMemory service"),
    "learner.timeout": (1.0, "s of wall time to wait for the learner's service; then zero feedforward"),
    "watchdog.state_timeout": (0.5, "s of wall time without joint_states during a trial before it is aborted"),
    "watchdog.max_position_error": (DOUBLES, "rad per joint (or one for all): |q_d - q| above it aborts the trial "
                                    "(unset: no bound)"),
}
UNSET_TYPES = (STRING, STRINGS, DOUBLE, DOUBLES, INTEGER, BOOL)

_REFERENCE_KEYS = ("type", "unit", "start", "travel", "max_velocity", "max_acceleration", "dwell", "final_hold",
                   "final", "move_time", "duration", "delay", "path")


@dataclasses.dataclass(frozen=True)
class ControllerSettings:
    joints: Tuple[str, ...]
    actuated_joints: Tuple[str, ...]
    fed_back_joints: Tuple[str, ...]
    sample_period: float
    injection: str
    controller_type: str
    trial_count: int
    first_index: int
    start_delay: float
    directory: str
    storage: str
    publish_signals: bool
    reset_mode: str
    reset_service: str
    reset_timeout: float
    move_duration: float
    settle_time: float
    learner_service: str
    learner_timeout: float
    state_timeout: float
    max_position_error: Optional[np.ndarray]


def _names(p: Parameters, key: str, default) -> Tuple[str, ...]:
    names = tuple(p.strings(key)) if p.has(key) else tuple(default)
    if not names or len(set(names)) != len(names):
        raise ParameterError(f"{p.source}: parameter {key!r} must be distinct joint names, got {list(names)}")
    return names


def settings_from_parameters(flat: Dict[str, Any], source: str = "parameters") -> ControllerSettings:
    p = Parameters(flat, source)
    joints = _names(p, "joints", PARAMETERS["joints"][0])
    actuated = _names(p, "actuated_joints", joints)
    fed_back = _names(p, "controller.fed_back_joints", actuated)
    for key, names in (("actuated_joints", actuated), ("controller.fed_back_joints", fed_back)):
        if len(names) != len(joints):
            raise ParameterError(f"{source}: parameter {key!r} has {len(names)} names for {len(joints)} joints")
    n = len(joints)
    bound = np.asarray(p.per_joint("watchdog.max_position_error", n), dtype=float) \
        if p.has("watchdog.max_position_error") else None
    if bound is not None and np.any(bound <= 0):
        raise ParameterError(f"{source}: parameter 'watchdog.max_position_error' must be positive, got {bound.tolist()}")
    return ControllerSettings(
        joints=joints, actuated_joints=actuated, fed_back_joints=fed_back,
        sample_period=p.number("sample_period", strictly_positive=True),
        injection=p.string("controller.injection", choices=INJECTIONS),
        controller_type=p.string("controller.type", choices=CONTROLLER_TYPES),
        trial_count=p.integer("trial.count", minimum=0), first_index=p.integer("trial.first_index", minimum=1),
        start_delay=p.number("trial.start_delay", minimum=0.0), directory=p.string("trial.directory"),
        storage=p.string("trial.storage", choices=STORAGES), publish_signals=p.boolean("trial.publish_signals"),
        reset_mode=p.string("reset.mode", choices=RESET_MODES), reset_service=p.string("reset.service"),
        reset_timeout=p.number("reset.timeout", strictly_positive=True),
        move_duration=p.number("reset.move_duration", strictly_positive=True),
        settle_time=p.number("reset.settle_time", minimum=0.0),
        learner_service=p.string("learner.service"), learner_timeout=p.number("learner.timeout", minimum=0.0),
        state_timeout=p.number("watchdog.state_timeout", strictly_positive=True), max_position_error=bound)


def _gains(c: Parameters, n: int):
    if c.has("kp") or c.has("kd"):
        return c.per_joint("kp", n), c.per_joint("kd", n)
    if c.has("kp_amp"):
        constant = c.per_joint("torque_constant", n)
        return (amp_gains_to_torque(c.per_joint("kp_amp", n), constant).tolist(),
                amp_gains_to_torque(c.per_joint("kd_amp", n), constant).tolist())
    raise ParameterError(f"{c.source}: give controller.kp and controller.kd (N m/rad), or controller.kp_amp, "
                         "kd_amp and torque_constant")


def _in_joint_order(model_function, model_joints, joints):
    """A model's q -> g(q) for the controller's joint order: by name when the controller names the
    model's joints in another order, by position when it names them differently."""
    if tuple(joints) == tuple(model_joints) or sorted(joints) != sorted(model_joints):
        return model_function
    to_model = np.array([list(joints).index(name) for name in model_joints])
    to_controller = np.argsort(to_model)
    return lambda q: model_function(np.asarray(q)[to_model])[to_controller]


def feedback_law_from_parameters(flat: Dict[str, Any], settings: ControllerSettings,
                                 source: str = "parameters") -> FeedbackLaw:
    p = Parameters(flat, source)
    c = p.section("controller")
    n = len(settings.joints)
    kp, kd = _gains(c, n)
    limit = c.per_joint("effort_limit", n) if c.has("effort_limit") else None
    gravity, stiffness = None, None
    if settings.controller_type == "motor_pd":
        plant = p.section("plant")
        if n != 2:
            raise ParameterError(f"{source}: motor_pd is the two-link elastic arm's law; joints are {list(settings.joints)}")
        arm = ElasticArm1992(ElasticArm1992Parameters(
            a=tuple(plant.numbers("a", length=8)), stiffness=tuple(plant.numbers("stiffness", length=2)),
            gravity_scale=plant.number("gravity_scale", minimum=0.0), joint_names=settings.joints))
        gravity, stiffness = arm.gravity, arm.stiffness
    else:
        model = c.string("gravity_compensation", choices=GRAVITY_MODELS)
        if model == "two_link_1988":
            if n != 2:
                raise ParameterError(f"{source}: two_link_1988 gravity needs two joints, got {list(settings.joints)}")
            g = c.section("gravity_model")
            arm = TwoLinkArm1988(TwoLink1988Parameters(
                mass1=g.number("mass1", strictly_positive=True), mass2=g.number("mass2", strictly_positive=True),
                length=g.number("length", strictly_positive=True), gravity=g.number("gravity", minimum=0.0)))
            gravity = _in_joint_order(arm.gravity, arm.joint_names, settings.joints)
    try:
        return FeedbackLaw(settings.controller_type, settings.joints, settings.actuated_joints,
                           settings.fed_back_joints, kp, kd, settings.injection, limit, gravity, stiffness)
    except ILCInputError as error:
        raise ParameterError(f"{source}: {error}") from None


def _scaled(reference: trajectories.Reference, joints, scale, offset) -> trajectories.Reference:
    """offset + scale x reference, one column per joint (a one-axis profile is used for every joint)."""
    columns = np.zeros(len(joints), dtype=int) if reference.n_joints == 1 else np.arange(len(joints))
    return trajectories.Reference(
        tuple(joints), reference.sample_period, offset + scale * reference.position[:, columns],
        scale * reference.velocity[:, columns], scale * reference.acceleration[:, columns], unit="rad",
        description=f"{reference.description}, x {scale.tolist()} + {offset.tolist()}")


def reference_from_parameters(flat: Dict[str, Any], settings: ControllerSettings,
                              source: str = "parameters") -> trajectories.Reference:
    """The reference of every trial, on the control period's grid, for the tracked joints."""
    p = Parameters(flat, source)
    section = p.section("reference")
    joints, period, n = settings.joints, settings.sample_period, len(settings.joints)
    kind = section.string("type")
    try:
        if kind == "bag":
            from ilc_core.trial_bag import reference_from_bag
            reference = reference_from_bag(section.string("path"), period, joints,
                                           section.string("topic") if section.has("topic") else None)
        elif kind == "deluca_1989_fig5":
            reference = trajectories.deluca_1989_reference(period)
            if reference.joint_names != tuple(joints):
                raise ParameterError(f"{source}: reference deluca_1989_fig5 is for joints "
                                     f"{list(reference.joint_names)}, the controller's are {list(joints)}")
        elif kind == "kavli_1992":
            reference = trajectories.kavli_1992_reference(period, section.number("delay", 0.5, minimum=0.0),
                                                          section.number("final_hold", 0.0, minimum=0.0))
        else:
            # The scenario files' reference.* keys, read by the learner's own builder.
            keys = {f"reference.{key}": flat[f"reference.{key}"] for key in _REFERENCE_KEYS
                    if f"reference.{key}" in flat}
            reference = build_reference(Parameters(keys, source).section("reference"), joints, period)
    except ParameterError:
        raise
    except ILCInputError as error:
        raise ParameterError(f"{source}: reference: {error}") from None
    if kind == "kavli_1992" or section.has("scale") or section.has("offset"):
        scale = np.asarray(section.per_joint("scale", n, 1.0), dtype=float)
        offset = np.asarray(section.per_joint("offset", n, 0.0), dtype=float)
        reference = _scaled(reference, joints, scale, offset)
    if not math.isclose(reference.sample_period, period, rel_tol=1e-12):
        raise ParameterError(f"{source}: reference sampled at {reference.sample_period} s, control period {period} s")
    return reference
