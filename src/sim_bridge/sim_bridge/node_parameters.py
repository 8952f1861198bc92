"""The simulator node's ROS parameters: declared with descriptors, read back as the
flat dotted dict that ``parameters.simulator_from_parameters`` takes.

The keys are exactly those of params/sim_<robot>.yaml, so
``--ros-args --params-file params/sim_oh_1988.yaml`` configures the node.
Per-joint lists and robot-dependent values are declared by type without a
default: left unset they mean "the robot's default" (or 0 for every joint), and
they are then not passed to the physics core at all. Everything that shapes the
simulator is read-only: the PyBullet world is built once at start-up.
"""

from __future__ import annotations

from typing import Any, Dict, List, Tuple

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter

from .disturbances import JointFriction, MeasurementNoise, Quantisation
from .errors import SimulatorInputError
from .parameters import STEPPING_MODES

DEFAULT_ROBOT = "deluca_1989"
EXECUTORS = ("single", "events")
UNSET = None  # declared by type: "not given" is a meaningful value

_T = Parameter.Type


def _float_range(low: float, high: float) -> List[FloatingPointRange]:
    return [FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]


def _int_range(low: int, high: int) -> List[IntegerRange]:
    return [IntegerRange(from_value=int(low), to_value=int(high), step=1)]


# name, default (a value, or a Parameter.Type for "unset"), description, extra descriptor fields
_SIMULATOR_PARAMETERS: Tuple[Tuple[str, Any, str, Dict[str, Any]], ...] = (
    ("robot", DEFAULT_ROBOT, "registry name (deluca_1989, oh_1988, deluca_ulivi_1992_elastic, kuka_iiwa) "
     "or a path to a .urdf file", {}),
    ("joint_names", _T.STRING_ARRAY, "published joint order; checked against the robot (unset: not checked)", {}),
    ("actuated_joint_names", _T.STRING_ARRAY, "joints that take effort commands; checked against the robot "
     "(unset: not checked)", {}),
    ("control_period", _T.DOUBLE, "s, one step() (unset: the robot's default)",
     {"floating_point_range": _float_range(1e-6, 1.0)}),
    ("substeps", _T.INTEGER, "physics steps per control period (unset: the robot's default)",
     {"integer_range": _int_range(1, 1000)}),
    ("gravity", [0.0, 0.0, -9.81], "m/s^2, world frame", {}),
    ("base_position", [0.0, 0.0, 0.0], "m", {}),
    ("base_orientation", [0.0, 0.0, 0.0, 1.0], "quaternion x y z w", {}),
    ("fixed_base", True, "must be true: only fixed-base arms are supported", {}),
    ("initial_positions", _T.DOUBLE_ARRAY, "rad, joint_names order (elastic arm: 2 link angles or all 4); "
     "unset: the robot's default", {}),
    ("effort_limits", _T.DOUBLE_ARRAY, "N m per actuated joint (unset: URDF effort)", {}),
    ("command_timeout", 0.05, "s of simulation time after which an effort command drops to 0 N m "
     "(<= 0: never)", {}),
    ("gravity_compensation_fraction", _T.DOUBLE, "share of gravity carried by springs (unset: the robot's "
     "default)", {"floating_point_range": _float_range(0.0, 1.0)}),
    ("disturbances.measurement_noise.enabled", MeasurementNoise.enabled, "Gaussian noise on published "
     "positions and velocities", {}),
    ("disturbances.measurement_noise.position_std", _T.DOUBLE_ARRAY, "rad per joint (unset: 0)", {}),
    ("disturbances.measurement_noise.velocity_std", _T.DOUBLE_ARRAY, "rad/s per joint (unset: 0)", {}),
    ("disturbances.measurement_noise.seed", MeasurementNoise.seed, "noise seed, re-used at every reset", {}),
    ("disturbances.quantisation.enabled", Quantisation.enabled, "resolver/tachometer quantisation", {}),
    ("disturbances.quantisation.position_bits", Quantisation.position_bits, "counts per revolution = "
     "2^bits", {"integer_range": _int_range(1, 62)}),
    ("disturbances.quantisation.velocity_bits", Quantisation.velocity_bits, "counts per velocity_full_scale "
     "= 2^bits", {"integer_range": _int_range(1, 62)}),
    ("disturbances.quantisation.velocity_full_scale", Quantisation.velocity_full_scale, "rad/s (<= 0: no "
     "clipping)", {}),
    ("disturbances.external_torque.enabled", False, "offset + amplitude sin(2 pi frequency t + phase)", {}),
    ("disturbances.external_torque.offset", _T.DOUBLE_ARRAY, "N m per joint (unset: 0)", {}),
    ("disturbances.external_torque.amplitude", _T.DOUBLE_ARRAY, "N m per joint (unset: 0)", {}),
    ("disturbances.external_torque.frequency", _T.DOUBLE_ARRAY, "Hz per joint (unset: 0)", {}),
    ("disturbances.external_torque.phase", _T.DOUBLE_ARRAY, "rad per joint (unset: 0)", {}),
    ("disturbances.friction.enabled", JointFriction.enabled, "joint friction on top of the robot's damping", {}),
    ("disturbances.friction.model", JointFriction.model, "smooth | stick_slip", {}),
    ("disturbances.friction.viscous", _T.DOUBLE_ARRAY, "N m s/rad per joint (unset: 0)", {}),
    ("disturbances.friction.coulomb", _T.DOUBLE_ARRAY, "N m per joint (unset: 0)", {}),
    ("disturbances.friction.static", _T.DOUBLE_ARRAY, "N m per joint, >= coulomb (unset: = coulomb)", {}),
    ("disturbances.friction.smoothing_velocity", JointFriction.smoothing_velocity, "rad/s, tanh width", {}),
    ("disturbances.friction.stribeck_velocity", JointFriction.stribeck_velocity, "rad/s, Stribeck decay", {}),
    ("disturbances.friction.stick_velocity", JointFriction.stick_velocity, "rad/s, sticking threshold", {}),
)

# Node settings: how the simulator is driven and published, not what it simulates.
_NODE_PARAMETERS: Tuple[Tuple[str, Any, str, Dict[str, Any]], ...] = (
    ("stepping_mode", "lockstep", "lockstep: one step per effort command message | realtime: one step per "
     "wall-clock tick", {"additional_constraints": "one of " + ", ".join(STEPPING_MODES)}),
    ("realtime_factor", 1.0, "realtime mode: simulated seconds per wall-clock second",
     {"floating_point_range": _float_range(0.01, 100.0)}),
    ("executor", "single", "single: rclpy SingleThreadedExecutor | events: the experimental EventsExecutor "
     "(faster; spun with spin_once in the main thread)", {"additional_constraints": "one of single, events"}),
    ("busy_wait", False, "poll for work (spin_once with a zero timeout) instead of sleeping until it "
     "arrives: saves a thread wake-up per message in lockstep at the cost of a whole CPU core", {}),
    ("clock_publish_period", 0.0, "s of simulation time between /clock messages (0: every step)",
     {"floating_point_range": _float_range(0.0, 10.0), "read_only": False}),
    ("restart_clock_on_reset", True, "true: ~/reset sets simulation time (joint_states stamps, /clock) back "
     "to 0; false: published time keeps running across resets (never jumps back)", {}),
    ("overrun_warning_period", 1.0, "s of wall time between throttled overrun warnings (realtime mode)",
     {"floating_point_range": _float_range(0.0, 3600.0)}),
)

ALL_NAMES = frozenset(name for name, *_ in _SIMULATOR_PARAMETERS + _NODE_PARAMETERS)


def declare_simulator_parameters(node: Node) -> Tuple[Dict[str, Any], Dict[str, Any]]:
    """Declare every parameter on ``node``; return (simulator parameters, node settings).

    The simulator dict holds only what was set (flat dotted keys); a bad type or
    an out-of-range value raises SimulatorInputError naming the parameter.
    """
    simulator: Dict[str, Any] = {}
    settings: Dict[str, Any] = {}
    for table, target in ((_SIMULATOR_PARAMETERS, simulator), (_NODE_PARAMETERS, settings)):
        for name, default, description, extra in table:
            extra = dict(extra)
            read_only = extra.pop("read_only", True)
            descriptor = ParameterDescriptor(description=description, read_only=read_only, **extra)
            try:
                node.declare_parameter(name, default, descriptor)
            except InvalidParameterTypeException as error:
                expected = (default if isinstance(default, _T) else _T.from_parameter_value(default)).name
                raise SimulatorInputError(f"parameter {name} must be of type {expected} ({description}): "
                                          f"{error}") from None
            except InvalidParameterValueException as error:
                raise SimulatorInputError(f"parameter {name} is out of range ({description}): "
                                          f"{error}") from None
            try:
                value = node.get_parameter(name).value
            except ParameterUninitializedException:
                continue
            target[name] = list(value) if isinstance(value, (list, tuple)) or hasattr(value, "typecode") \
                else value
    _check_node_settings(settings)
    # parameters.py accepts these two node keys too and checks stepping_mode once more.
    simulator["stepping_mode"] = settings["stepping_mode"]
    simulator["realtime_factor"] = settings["realtime_factor"]
    return simulator, settings


def _check_node_settings(settings: Dict[str, Any]) -> None:
    if settings["stepping_mode"] not in STEPPING_MODES:
        raise SimulatorInputError(f"parameter stepping_mode must be one of {list(STEPPING_MODES)}, "
                                  f"got {settings['stepping_mode']!r}")
    if settings["executor"] not in EXECUTORS:
        raise SimulatorInputError(f"parameter executor must be one of {list(EXECUTORS)}, "
                                  f"got {settings['executor']!r}")


def unknown_overrides(override_names) -> List[str]:
    """Overrides (e.g. from a params file) that name no parameter of this node: typos, or keys meant
    for other nodes (a /** section). ROS conventions the node knows but does not declare are fine."""
    ignored_prefixes = ("qos_overrides.",)
    ignored = {"use_sim_time", "start_type_description_service"}
    return sorted(name for name in override_names
                  if name not in ALL_NAMES and name not in ignored and not name.startswith(ignored_prefixes))
