"""ROS 2 parameters (as in params/sim_<robot>.yaml) to ``SimulatorOptions``.

Takes either the nested ``ros__parameters`` dict of a loaded YAML file or the
flat dotted names a node gets from rclpy (``disturbances.friction.enabled``).
Per-joint lists follow ``joint_names`` (all published joints) except
``effort_limits``, which follows ``actuated_joint_names``; both name lists are
checked against the robot, so a YAML written for another robot fails loudly.
"""

from __future__ import annotations

import math
from typing import Any, Dict, Mapping, Tuple

from ilc_formats.errors import ILCInputError
from ilc_formats.trial_noise import NOISE_KEYS, NoiseSpec

from .command_interface import CommandInterface
from .disturbances import (Disturbances, ExternalTorque, JointFriction, MeasurementNoise,
                           Quantisation)
from .errors import SimulatorInputError
from .options import InterfaceOptions
from .perturbation import DAMPING_SCALE, INERTIA_SCALE, Perturbation
from .physics import ArmSimulator, SimulatorOptions

STEPPING_MODES = ("lockstep", "realtime")
# Keys the node itself reads; the physics core only checks their presence/values.
NODE_KEYS = frozenset({"stepping_mode", "realtime_factor", "use_sim_time"})

_TOP_LEVEL = {"robot", "joint_names", "actuated_joint_names", "control_period", "substeps",
              "gravity", "base_position", "base_orientation", "fixed_base", "initial_positions",
              "effort_limits", "command_timeout", "gravity_compensation_fraction"}
_SECTIONS = {
    "measurement_noise": (MeasurementNoise, {"enabled", "position_std", "velocity_std", "seed"}),
    "quantisation": (Quantisation, {"enabled", "position_bits", "velocity_bits",
                                    "velocity_full_scale"}),
    "external_torque": (ExternalTorque, {"enabled", "offset", "amplitude", "frequency", "phase"}),
    "friction": (JointFriction, {"enabled", "model", "viscous", "coulomb", "static",
                                 "smoothing_velocity", "stribeck_velocity", "stick_velocity"}),
}
_PERTURBATION = {INERTIA_SCALE: "inertia_scale", DAMPING_SCALE: "damping_scale"}
# noise.* (ilc_formats.trial_noise) and the index of the trial the first reset starts
NOISE_PREFIX = "noise."
FIRST_TRIAL = "trial.first_index"


def _flatten(params: Mapping[str, Any], prefix: str = "") -> Dict[str, Any]:
    flat: Dict[str, Any] = {}
    for key, value in params.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(_flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _unwrap(params: Mapping[str, Any]) -> Mapping[str, Any]:
    """Accept the whole YAML document ({node: {ros__parameters: {...}}}) too."""
    if len(params) == 1:
        (only,) = params.values()
        if isinstance(only, Mapping) and "ros__parameters" in only:
            return only["ros__parameters"]
    return params.get("ros__parameters", params) if isinstance(params, Mapping) else params


def _names(flat: Mapping[str, Any], key: str, expected: Tuple[str, ...]) -> None:
    if key in flat and flat[key] not in (None, [], ()):
        given = tuple(str(name) for name in flat[key])
        if given != expected:
            raise SimulatorInputError(f"parameter {key} = {list(given)} "
                                      f"does not match the robot's {list(expected)}")


def options_from_parameters(params: Mapping[str, Any], ignore_unknown: bool = False
                            ) -> Tuple[SimulatorOptions, Dict[str, Any]]:
    """(options, node settings) from ROS parameters; unknown keys are an error."""
    flat = _flatten(_unwrap(params))
    known = set(_TOP_LEVEL) | set(NODE_KEYS) | {
        f"disturbances.{section}.{field}" for section, (_, fields) in _SECTIONS.items()
        for field in fields
    } | set(_PERTURBATION) | {NOISE_PREFIX + key for key in NOISE_KEYS} | {FIRST_TRIAL}
    unknown = sorted(set(flat) - known)
    if unknown and not ignore_unknown:
        raise SimulatorInputError(f"unknown sim_bridge parameter(s) {unknown}")
    mode = flat.get("stepping_mode", "lockstep")
    if mode not in STEPPING_MODES:
        raise SimulatorInputError(f"stepping_mode must be one of {STEPPING_MODES}, got {mode!r}")
    if "robot" not in flat or not flat["robot"]:
        raise SimulatorInputError("parameter robot is required (a robot name or a URDF path)")

    sections = {}
    for section, (cls, fields) in _SECTIONS.items():
        values = {field: flat[f"disturbances.{section}.{field}"] for field in fields
                  if f"disturbances.{section}.{field}" in flat}
        for field, value in values.items():
            if isinstance(value, list):
                values[field] = tuple(value)
        sections[section] = cls(**values)
    disturbances = Disturbances(**sections)
    perturbation = Perturbation(**{field: tuple(flat[key]) if isinstance(flat[key], list)
                                   else flat[key]
                                   for key, field in _PERTURBATION.items() if key in flat})
    try:
        noise = NoiseSpec.from_flat({key: value for key, value in flat.items() if key in known},
                                    NOISE_PREFIX)
    except ILCInputError as error:
        raise SimulatorInputError(str(error)) from None

    def optional(key, convert=lambda v: v):
        value = flat.get(key)
        if value is None or value == [] or value == "":
            return None
        return convert(value)

    timeout = flat.get("command_timeout", 0.05)
    if isinstance(timeout, (int, float)) and timeout <= 0:
        timeout = math.inf  # 0 or negative in a YAML file: no timeout
    options = SimulatorOptions(
        robot=str(flat["robot"]),
        control_period=optional("control_period", float),
        substeps=optional("substeps", int),
        gravity=tuple(flat.get("gravity", (0.0, 0.0, -9.81))),
        base_position=tuple(flat.get("base_position", (0.0, 0.0, 0.0))),
        base_orientation=tuple(flat.get("base_orientation", (0.0, 0.0, 0.0, 1.0))),
        fixed_base=bool(flat.get("fixed_base", True)),
        initial_positions=optional("initial_positions", tuple),
        effort_limits=optional("effort_limits", tuple),
        command_timeout=timeout,
        gravity_compensation_fraction=optional("gravity_compensation_fraction", float),
        disturbances=disturbances,
        perturbation=perturbation,
        noise=noise,
        first_trial=flat.get(FIRST_TRIAL, 1),
    )
    node = {key: flat[key] for key in NODE_KEYS if key in flat}
    node.setdefault("stepping_mode", mode)
    node["joint_names"] = flat.get("joint_names")
    node["actuated_joint_names"] = flat.get("actuated_joint_names")
    return options, node


def simulator_from_parameters(params: Mapping[str, Any], ignore_unknown: bool = False
                              ) -> Tuple[ArmSimulator, Dict[str, Any]]:
    """Build the simulator from ROS parameters and check the joint-name lists."""
    options, node = options_from_parameters(params, ignore_unknown)
    simulator = ArmSimulator(options)
    try:
        _names(node, "joint_names", simulator.joint_names)
        _names(node, "actuated_joint_names", simulator.actuated_joint_names)
    except SimulatorInputError:
        simulator.close()
        raise
    return simulator, node


def _distinct_names(values: Mapping[str, Any], key: str, default) -> Tuple[str, ...]:
    given = values.get(key)
    names = tuple(str(name) for name in given) if given not in (None, [], ()) else tuple(default)
    if len(set(names)) != len(names):
        raise SimulatorInputError(f"parameter {key} = {list(names)} names a joint twice")
    return names


def interface_options(values: Mapping[str, Any], simulator: ArmSimulator) -> InterfaceOptions:
    """``command.*`` and ``joint_states.*`` (flat names, checked by the node's table) for the
    built ``simulator``: ``command.joints`` (default: the actuated joints) must be actuated
    joints, ``joint_states.order`` (default: the fixed order) every joint once."""
    interface = CommandInterface(values.get("command.interface",
                                            CommandInterface.EFFORT_COMMANDS))
    actuated, joints = tuple(simulator.actuated_joint_names), tuple(simulator.joint_names)
    command_joints = _distinct_names(values, "command.joints", actuated)
    if interface is CommandInterface.FORWARD_COMMAND_CONTROLLER:
        unknown = [name for name in command_joints if name not in actuated]
        if unknown:
            raise SimulatorInputError(f"parameter command.joints = {list(command_joints)}: "
                                      f"{unknown} take no effort; actuated joints are "
                                      f"{list(actuated)}")
    controller = str(values.get("command.controller", "effort_controller")).strip("/")
    if not controller:
        raise SimulatorInputError("parameter command.controller is empty: give the "
                                  "ros2_control controller's name")
    order = _distinct_names(values, "joint_states.order", joints)
    if sorted(order) != sorted(joints):
        raise SimulatorInputError(f"parameter joint_states.order = {list(order)} must name "
                                  f"every joint of the robot once: {list(joints)}")
    return InterfaceOptions(str(interface), controller, command_joints, order,
                            bool(values.get("joint_states.publish_velocity", True)))


def interface_values_in_force(options: InterfaceOptions) -> Dict[str, Any]:
    """The FROM_NODE values of ``command.*`` and ``joint_states.*``."""
    return {"command.joints": list(options.command_joints),
            "joint_states.order": list(options.state_order)}
