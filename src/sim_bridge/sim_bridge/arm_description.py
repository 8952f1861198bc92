"""What a loaded arm is: the typed description an ``ArmSimulator`` is built on, made once.

``load_arm`` checks the options, opens the PyBullet world, loads the URDF and works out
everything that stays fixed while the arm moves: the joints and their orders (joint_layout.py),
the step timing, the perturbed viscous damping, the effort limits, the spring gravity
compensation, the armature that realises the stated joint inertias, the start pose. What changes
from step to step (commands, the sensor's random stream, the drives' modes, the joint state)
lives in the simulator, not here.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from .bullet import BulletConnection, import_pybullet, stdout_captured
from .disturbances import Disturbances, per_joint
from .dynamics import JointSpaceDynamics
from .elastic import TransmissionMode
from .errors import SimulatorInputError
from .joint_layout import JointLayout, joint_layout
from .options import SimulatorOptions
from .perturbation import JointScales, perturbed_inertia_targets, resolve
from .robots import RobotSpec, get_robot, looks_like_path, mapping, resolve_urdf

p = import_pybullet()

ALLOWED_CONTROL_PERIODS_NOTE = "any positive period; the papers use 400e-6, 2.5e-3 and 10e-3 s"
_MAX_JOINT_SPEED = 1.0e5  # rad/s in PyBullet coordinates (rotors spin n = 160 times faster)


@dataclasses.dataclass(frozen=True)
class StepTiming:
    """How one ``step()`` is cut up, and how long a command holds."""

    control_period: float     # s, one step()
    substeps: int             # physics steps per control period
    physics_time_step: float  # s, control_period / substeps
    command_timeout: float    # s of simulation time; inf: a command never expires


@dataclasses.dataclass(frozen=True, eq=False)
class ArmDescription:
    """One arm loaded into one PyBullet world. Arrays are read-only.

    Per-joint arrays are in the internal (PyBullet) joint order of ``joints`` unless they say
    otherwise; values are in published coordinates (joint_layout.py).
    """

    spec: RobotSpec
    urdf_path: pathlib.Path
    urdf_warnings: str                    # what PyBullet's URDF parser reported, one line
    body: int                             # PyBullet body id of the arm
    joints: JointLayout
    timing: StepTiming
    gravity: Tuple[float, float, float]   # m/s^2, world frame
    perturbation: JointScales             # the true arm against the nominal one
    damping: np.ndarray                   # N m s/rad: intrinsic viscous damping, perturbed
    effort_limits: np.ndarray             # N m per actuated joint (actuated order)
    gravity_compensation_fraction: float  # share of gravity the springs carry, in [0, 1]
    armature: np.ndarray                  # kg m^2: reflected rotor inertia added per joint
    joint_inertia: Mapping[str, float]    # J_i in force at q = 0, joints with a stated J_i only
    initial_positions: Mapping[str, float]  # the start pose, rad per link joint
    transmission_modes: Tuple[TransmissionMode, ...]  # compliant drives (none: rigid drives)
    disturbances: Disturbances

    @property
    def effort_limit_by_name(self) -> Dict[str, float]:
        return dict(zip(self.joints.actuated_joint_names, (float(x) for x in self.effort_limits)))


@dataclasses.dataclass(frozen=True)
class _LoadedUrdf:
    """The movable joints PyBullet found in a URDF (PyBullet order, PyBullet coordinates)."""

    body: int
    warnings: str
    indices: Tuple[int, ...]
    names: Tuple[str, ...]
    damping: np.ndarray
    effort: np.ndarray


def load_arm(options: SimulatorOptions, transmission_modes: Optional[Sequence[TransmissionMode]],
             bullet: BulletConnection) -> ArmDescription:
    """Check ``options``, connect ``bullet`` and load the arm into it; the arm's description.

    ``transmission_modes``: None for the robot's own. Raises SimulatorInputError naming the
    option at fault; ``bullet`` may then be connected and is the caller's to close.
    """
    spec, urdf_path = _resolve_robot(options)
    timing = _step_timing(spec, options)
    gravity = _world_gravity(options)
    bullet.connect(gravity, timing.physics_time_step)
    urdf = _load_urdf(bullet, urdf_path, options)
    joints = joint_layout(spec, urdf_path, urdf.indices, urdf.names)
    # The true arm may differ from the nominal one (perturbation.py): factors in published order.
    perturbation = resolve(options.perturbation, joints.joint_names)
    # URDF damping and effort are in PyBullet coordinates; published = PyBullet / scale.
    damping = urdf.damping * joints.scale ** 2 * joints.internal(perturbation.damping)
    limits = _effort_limits(options, joints, urdf.effort * joints.scale)
    fraction = (spec.gravity_compensation_fraction if options.gravity_compensation_fraction is None
                else options.gravity_compensation_fraction)
    if not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
        raise SimulatorInputError(f"gravity_compensation_fraction must be in [0, 1], "
                                  f"got {fraction!r}")
    inertia = perturbed_inertia_targets(spec.name, mapping(spec.joint_inertia), perturbation)
    own_inertia = (JointSpaceDynamics(bullet.call, urdf.body, joints.scale)
                   .mass_matrix(np.zeros(len(joints.internal_names))) if inertia else None)
    armature = _armature(spec, joints, perturbation, inertia, own_inertia)
    modes = spec.transmission_modes if transmission_modes is None else transmission_modes
    return ArmDescription(
        spec=spec, urdf_path=urdf_path, urdf_warnings=urdf.warnings, body=urdf.body,
        joints=joints, timing=timing, gravity=gravity, perturbation=perturbation,
        damping=_read_only(damping), effort_limits=_read_only(limits),
        gravity_compensation_fraction=float(fraction), armature=_read_only(armature),
        joint_inertia=inertia, initial_positions=_initial_positions(spec, joints, options),
        transmission_modes=tuple(modes), disturbances=options.disturbances)


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def _resolve_robot(options: SimulatorOptions) -> Tuple[RobotSpec, pathlib.Path]:
    if not isinstance(options.robot, str) or not options.robot:
        raise SimulatorInputError(f"robot must be a robot name or a URDF path, "
                                  f"got {options.robot!r}")
    if looks_like_path(options.robot):
        spec = RobotSpec(name=pathlib.Path(options.robot).stem, urdf=options.robot,
                         summary=f"URDF {options.robot}", angle_convention="as in the URDF",
                         control_period=2.5e-3, substeps=1)
    else:
        spec = get_robot(options.robot)
    return spec, resolve_urdf(spec.urdf, options.urdf_search_dirs)


def _step_timing(spec: RobotSpec, options: SimulatorOptions) -> StepTiming:
    period = spec.control_period if options.control_period is None else options.control_period
    substeps = spec.substeps if options.substeps is None else options.substeps
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise SimulatorInputError(f"control_period must be a positive number of seconds "
                                  f"({ALLOWED_CONTROL_PERIODS_NOTE}), got {period!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise SimulatorInputError(f"substeps must be an integer >= 1, got {substeps!r}")
    timeout = options.command_timeout
    if not (isinstance(timeout, (int, float)) and timeout > 0) or math.isnan(timeout):
        raise SimulatorInputError(f"command_timeout must be > 0 s (inf disables it), "
                                  f"got {timeout!r}")
    return StepTiming(control_period=float(period), substeps=int(substeps),
                      physics_time_step=float(period) / int(substeps),
                      command_timeout=float(timeout))


def _world_gravity(options: SimulatorOptions) -> Tuple[float, float, float]:
    """Gravity, once the base options are known to describe a world the simulator supports."""
    if options.fixed_base is not True:
        # The joint-space terms (armature, implicit damping, friction) assume a fixed base,
        # and with no ground in the world a free base would just fall.
        raise SimulatorInputError("fixed_base must be true: only fixed-base arms are supported")
    for key, size in (("base_position", 3), ("base_orientation", 4)):
        value = np.asarray(getattr(options, key), dtype=float)
        if value.shape != (size,) or not np.all(np.isfinite(value)):
            raise SimulatorInputError(f"{key} must be {size} finite numbers, "
                                      f"got {getattr(options, key)!r}")
    gravity = np.asarray(options.gravity, dtype=float)
    if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
        raise SimulatorInputError(f"gravity must be 3 finite numbers (m/s^2), "
                                  f"got {options.gravity!r}")
    x, y, z = (float(g) for g in gravity)
    return x, y, z


def _load_urdf(bullet: BulletConnection, urdf_path: pathlib.Path,
               options: SimulatorOptions) -> _LoadedUrdf:
    """Load the URDF and make every torque on its joints one the simulator applies itself."""
    failed = False
    with stdout_captured() as parser_output:  # the URDF parser writes its diagnostics to stdout
        try:
            body = bullet.call(p.loadURDF, str(urdf_path), list(options.base_position),
                               list(options.base_orientation),
                               useFixedBase=bool(options.fixed_base),
                               flags=p.URDF_USE_INERTIA_FROM_FILE)
        except p.error:
            failed = True
    warnings = " ".join(parser_output[0].split())
    if failed:
        raise SimulatorInputError(f"PyBullet could not load URDF {urdf_path}: {warnings}")
    indices, names, efforts, damping = [], [], [], []
    for index in range(bullet.call(p.getNumJoints, body)):
        info = bullet.call(p.getJointInfo, body, index)
        if info[2] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
            continue
        indices.append(index)
        names.append(info[1].decode())
        damping.append(info[6])
        efforts.append(info[10])
    if not indices:
        raise SimulatorInputError(f"URDF {urdf_path} has no revolute or prismatic joint")
    for link in range(-1, bullet.call(p.getNumJoints, body)):
        # Two calls on purpose: pybullet 3.2.7 ignores jointDamping when maxJointVelocity
        # is passed in the same changeDynamics call.
        bullet.call(p.changeDynamics, body, link, linearDamping=0.0, angularDamping=0.0,
                    jointDamping=0.0)
        bullet.call(p.changeDynamics, body, link, maxJointVelocity=_MAX_JOINT_SPEED)
    # PyBullet's default velocity motors would brake every joint: zero force disables them.
    bullet.call(p.setJointMotorControlArray, body, indices, p.VELOCITY_CONTROL,
                forces=[0.0] * len(indices))
    return _LoadedUrdf(body=body, warnings=warnings, indices=tuple(indices), names=tuple(names),
                       damping=np.array(damping, dtype=float),
                       effort=np.array(efforts, dtype=float))


def _effort_limits(options: SimulatorOptions, joints: JointLayout,
                   urdf_effort: np.ndarray) -> np.ndarray:
    """N m per actuated joint: the options' limits, else the URDF's (published coordinates)."""
    actuated = joints.actuated_joint_names
    if options.effort_limits is None:
        urdf_limits = dict(zip(joints.internal_names, urdf_effort))
        limits = np.array([urdf_limits[name] for name in actuated])
    else:
        limits = per_joint(options.effort_limits, actuated, "effort_limits", non_negative=True)
    if np.any(limits <= 0):
        bad = [name for name, limit in zip(actuated, limits) if limit <= 0]
        raise SimulatorInputError(f"effort_limits must be > 0 N m; joints {bad} have none "
                                  "(set effort in the URDF or give effort_limits)")
    return limits


def _armature(spec: RobotSpec, joints: JointLayout, perturbation: JointScales,
              inertia: Mapping[str, float], own_inertia: Optional[np.ndarray]) -> np.ndarray:
    """The rotor inertia that makes each stated joint show its J_i at q = 0: J_i - M_ii(0)."""
    armature = np.zeros(len(joints.internal_names))
    if not inertia:
        return armature
    own = np.diag(own_inertia)
    for name, target in inertia.items():
        i = joints.internal_names.index(name)
        armature[i] = target - own[i]
        if armature[i] < 0:
            factor = perturbation.inertia[perturbation.joint_names.index(name)]
            raise SimulatorInputError(f"robot {spec.name}: joint {name} target inertia "
                                      f"{target:.6g} is below the links' own {own[i]:.6g} kg m^2"
                                      + (f" (perturbation.inertia_scale {factor:g} is too small)"
                                         if factor != 1.0 else ""))
    return armature


def _initial_positions(spec: RobotSpec, joints: JointLayout,
                       options: SimulatorOptions) -> Dict[str, float]:
    values = {name: 0.0 for name in joints.link_joint_names}
    values.update({k: v for k, v in mapping(spec.initial_positions).items() if k in values})
    if options.initial_positions is not None:
        values.update(joints.joint_values(options.initial_positions, "initial_positions",
                                          allow_subset=True))
    return values


def robot_info(arm: ArmDescription) -> dict:
    """A summary of ``arm`` for the node's start-up log (published order and coordinates)."""
    joints, disturbances = arm.joints, arm.disturbances
    return {
        "robot": arm.spec.name,
        "summary": arm.spec.summary,
        "reference": arm.spec.reference,
        "urdf": str(arm.urdf_path),
        "angle_convention": arm.spec.angle_convention,
        "joint_names": list(joints.joint_names),
        "actuated_joint_names": list(joints.actuated_joint_names),
        "link_joint_names": list(joints.link_joint_names),
        "motor_joint_names": list(joints.motor_joint_names),
        "effort_limits": arm.effort_limit_by_name,
        "control_period": arm.timing.control_period,
        "substeps": arm.timing.substeps,
        "physics_time_step": arm.timing.physics_time_step,
        "command_timeout": arm.timing.command_timeout,
        "gravity": list(arm.gravity),
        "gravity_compensation_fraction": arm.gravity_compensation_fraction,
        "viscous_damping": dict(zip(joints.joint_names, joints.published(arm.damping).tolist())),
        "armature": dict(zip(joints.joint_names, joints.published(arm.armature).tolist())),
        "joint_inertia": dict(arm.joint_inertia),
        "perturbation": arm.perturbation.as_dict(),
        "elastic_transmissions": [dataclasses.asdict(t) for t in arm.spec.elastic],
        "transmission_modes": [dataclasses.asdict(mode) for mode in arm.transmission_modes],
        "disturbances": {
            "measurement_noise": disturbances.measurement_noise.enabled,
            "quantisation": disturbances.quantisation.enabled,
            "external_torque": disturbances.external_torque.enabled,
            "friction": (disturbances.friction.model if disturbances.friction.enabled else False),
        },
        "urdf_warnings": arm.urdf_warnings,
        "pybullet_api_version": p.getAPIVersion(),
    }
