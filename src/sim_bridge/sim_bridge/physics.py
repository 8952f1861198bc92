"""PyBullet physics core of sim_bridge: torque-driven arms stepped one control period at a time.

No ROS here: the node wraps ``ArmSimulator``. One PyBullet client (DIRECT mode)
per simulator, closed by ``close()`` or the context manager.

Per physics step the simulator
  1. reads the true joint state,
  2. sums the joint torques: the motor command u (held over the control period,
     zeroed when stale, saturated at the effort limit), the robot's intrinsic
     viscous damping, spring gravity compensation, elastic transmission
     springs, external torque and friction,
  3. adds reflected rotor inertia A (armature) where the robot has it and
     treats damping (slope B) implicitly, by solving (M(q) + A + h B) qdd =
     tau - bias(q, qd) and applying tau - (A + h B) qdd: PyBullet's
     Featherstone step then produces exactly that qdd,
  4. applies everything by TORQUE_CONTROL (PyBullet's default velocity motors
     are disabled with zero force) and calls stepSimulation.
A compliant drive (``transmission_modes``, ``elastic.CompliantDrives``) puts transmission modes
between the motor command u and the torque that acts on the joint, advanced exactly per
physics step; that torque is then what acts (and what is published as the joint's effort).
PyBullet's own link and joint damping are set to zero, and its 100 rad/s joint
speed clamp is lifted, so that every torque on a joint is one listed above.
``options.perturbation`` (perturbation.py) scales the true joint inertia J_i (through the
armature) and damping D_i away from the robot's nominal values.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
from typing import Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .bullet import import_pybullet, stdout_captured
from .disturbances import ExternalTorqueProfile, FrictionModel, SensorModel, per_joint
from .dynamics import JointSpaceDynamics
from .elastic import CompliantDrives, TransmissionMode
from .errors import SimulatorInputError
from .options import JointStateSample, JointValues, SimulatorOptions
from .perturbation import JointScales, perturbed_inertia_targets, resolve
from .robots import (ElasticTransmission, RobotSpec, get_robot, looks_like_path, mapping,
                     resolve_urdf)

p = import_pybullet()

ALLOWED_CONTROL_PERIODS_NOTE = "any positive period; the papers use 400e-6, 2.5e-3 and 10e-3 s"
_MAX_JOINT_SPEED = 1.0e5  # rad/s in PyBullet coordinates (rotors spin n = 160 times faster)


class ArmSimulator:
    """A torque-controlled arm in PyBullet, advanced one control period per ``step()``.

    ``ArmSimulator("oh_1988", control_period=2.5e-3)`` or ``ArmSimulator(options)``.
    ``transmission_modes``: compliant drives, ``elastic.TransmissionMode(joint, frequency_hz,
    damping)`` per mode (modes of one joint act in series); None: the robot's own (none).
    """

    def __init__(self, robot: Union[str, SimulatorOptions] = "oh_1988",
                 transmission_modes: Optional[Sequence[TransmissionMode]] = None, **overrides):
        self._transmission_modes = tuple(transmission_modes) if transmission_modes is not None else None
        options = robot if isinstance(robot, SimulatorOptions) else SimulatorOptions(robot=robot)
        if overrides:
            try:
                options = dataclasses.replace(options, **overrides)
            except TypeError as error:
                raise SimulatorInputError(f"unknown simulator option: {error}") from None
        self.options = options
        self._client: Optional[int] = None
        self.spec, self.urdf_path = self._resolve_robot(options)
        self._check_periods(options)
        self._connect(options)
        try:
            self._load(options)
            self._configure(options)
            self.reset()
        except BaseException:
            self.close()
            raise

    # ----------------------------------------------------------------- set-up
    @staticmethod
    def _resolve_robot(options: SimulatorOptions) -> Tuple[RobotSpec, pathlib.Path]:
        if not isinstance(options.robot, str) or not options.robot:
            raise SimulatorInputError(f"robot must be a robot name or a URDF path, got {options.robot!r}")
        if looks_like_path(options.robot):
            spec = RobotSpec(name=pathlib.Path(options.robot).stem, urdf=options.robot,
                             summary=f"URDF {options.robot}", angle_convention="as in the URDF",
                             control_period=2.5e-3, substeps=1)
        else:
            spec = get_robot(options.robot)
        return spec, resolve_urdf(spec.urdf, options.urdf_search_dirs)

    def _check_periods(self, options: SimulatorOptions) -> None:
        period = self.spec.control_period if options.control_period is None else options.control_period
        substeps = self.spec.substeps if options.substeps is None else options.substeps
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
            raise SimulatorInputError(f"control_period must be a positive number of seconds "
                                      f"({ALLOWED_CONTROL_PERIODS_NOTE}), got {period!r}")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise SimulatorInputError(f"substeps must be an integer >= 1, got {substeps!r}")
        timeout = options.command_timeout
        if not (isinstance(timeout, (int, float)) and timeout > 0) or math.isnan(timeout):
            raise SimulatorInputError(f"command_timeout must be > 0 s (inf disables it), got {timeout!r}")
        self.time_step = float(period)
        self.substeps = int(substeps)
        self.physics_time_step = self.time_step / self.substeps
        self.command_timeout = float(timeout)

    def _connect(self, options: SimulatorOptions) -> None:
        if options.fixed_base is not True:
            # The joint-space terms (armature, implicit damping, friction) assume a fixed base,
            # and with no ground in the world a free base would just fall.
            raise SimulatorInputError("fixed_base must be true: only fixed-base arms are supported")
        for key, size in (("base_position", 3), ("base_orientation", 4)):
            value = np.asarray(getattr(options, key), dtype=float)
            if value.shape != (size,) or not np.all(np.isfinite(value)):
                raise SimulatorInputError(f"{key} must be {size} finite numbers, got {getattr(options, key)!r}")
        gravity = np.asarray(options.gravity, dtype=float)
        if gravity.shape != (3,) or not np.all(np.isfinite(gravity)):
            raise SimulatorInputError(f"gravity must be 3 finite numbers (m/s^2), got {options.gravity!r}")
        self.gravity = tuple(float(g) for g in gravity)
        self._client = p.connect(p.DIRECT)
        if self._client < 0:
            raise RuntimeError("could not connect a PyBullet DIRECT client")
        self._call(p.setGravity, *self.gravity)
        self._call(p.setTimeStep, self.physics_time_step)

    def _call(self, function, *args, **kwargs):
        if self._client is None:
            raise SimulatorInputError("the simulator is closed")
        return function(*args, physicsClientId=self._client, **kwargs)

    def _load(self, options: SimulatorOptions) -> None:
        flags = p.URDF_USE_INERTIA_FROM_FILE
        failed = False
        with stdout_captured() as parser_output:  # the URDF parser writes its diagnostics to stdout
            try:
                self._body = self._call(p.loadURDF, str(self.urdf_path), list(options.base_position),
                                        list(options.base_orientation), useFixedBase=bool(options.fixed_base),
                                        flags=flags)
            except p.error:
                failed = True
        self.urdf_warnings = " ".join(parser_output[0].split())
        if failed:
            raise SimulatorInputError(f"PyBullet could not load URDF {self.urdf_path}: {self.urdf_warnings}")
        indices, names, efforts, damping = [], [], [], []
        for index in range(self._call(p.getNumJoints, self._body)):
            info = self._call(p.getJointInfo, self._body, index)
            if info[2] not in (p.JOINT_REVOLUTE, p.JOINT_PRISMATIC):
                continue
            indices.append(index)
            names.append(info[1].decode())
            damping.append(info[6])
            efforts.append(info[10])
        if not indices:
            raise SimulatorInputError(f"URDF {self.urdf_path} has no revolute or prismatic joint")
        self._indices = indices
        self._internal_names = names
        self._urdf_damping = np.array(damping, dtype=float)
        self._urdf_effort = np.array(efforts, dtype=float)
        for link in range(-1, self._call(p.getNumJoints, self._body)):
            # Two calls on purpose: pybullet 3.2.7 ignores jointDamping when maxJointVelocity
            # is passed in the same changeDynamics call.
            self._call(p.changeDynamics, self._body, link, linearDamping=0.0, angularDamping=0.0,
                       jointDamping=0.0)
            self._call(p.changeDynamics, self._body, link, maxJointVelocity=_MAX_JOINT_SPEED)
        self._call(p.setJointMotorControlArray, self._body, indices, p.VELOCITY_CONTROL,
                   forces=[0.0] * len(indices))

    def _configure(self, options: SimulatorOptions) -> None:
        spec = self.spec
        internal = self._internal_names
        n = len(internal)
        scale = np.ones(n)
        transmissions: Sequence[ElasticTransmission] = spec.elastic
        for transmission in transmissions:
            for joint in (transmission.link_joint, transmission.motor_joint):
                if joint not in internal:
                    raise SimulatorInputError(f"robot {spec.name}: URDF {self.urdf_path} has no joint {joint!r}")
            scale[internal.index(transmission.motor_joint)] = transmission.gear_ratio
        self._scale = scale
        self._unit_scale = bool(np.all(scale == 1.0))
        self._true_state_cache = None
        self._dynamics = JointSpaceDynamics(self._call, self._body, scale)
        if transmissions:
            links = [t.link_joint for t in transmissions]
            motors = [t.motor_joint for t in transmissions]
            others = [name for name in internal if name not in links + motors]
            published = links + motors + others
            actuated = motors + others
        else:
            published = list(internal)
            actuated = list(internal)
        self._order = np.array([internal.index(name) for name in published])
        self.joint_names: Tuple[str, ...] = tuple(published)
        self.actuated_joint_names: Tuple[str, ...] = tuple(actuated)
        self.link_joint_names: Tuple[str, ...] = tuple(t.link_joint for t in transmissions) or self.joint_names
        self.motor_joint_names: Tuple[str, ...] = tuple(t.motor_joint for t in transmissions)
        self._actuated = np.array([internal.index(name) for name in actuated])
        self._elastic_links = np.array([internal.index(t.link_joint) for t in transmissions], dtype=int)
        self._elastic_motors = np.array([internal.index(t.motor_joint) for t in transmissions], dtype=int)
        self._stiffness = np.array([t.stiffness for t in transmissions], dtype=float)

        # The true arm may differ from the nominal one (perturbation.py): factors in published order.
        self.perturbation: JointScales = resolve(options.perturbation, published)
        # URDF damping and effort are in PyBullet coordinates; published = PyBullet / scale.
        self._damping = self._urdf_damping * scale ** 2 * self._internal(self.perturbation.damping)
        urdf_limits = dict(zip(internal, self._urdf_effort * scale))
        if options.effort_limits is None:
            limits = np.array([urdf_limits[name] for name in actuated])
        else:
            limits = per_joint(options.effort_limits, actuated, "effort_limits", non_negative=True)
        if np.any(limits <= 0):
            bad = [name for name, limit in zip(actuated, limits) if limit <= 0]
            raise SimulatorInputError(f"effort_limits must be > 0 N m; joints {bad} have none "
                                      "(set effort in the URDF or give effort_limits)")
        self._limits = limits
        self._negative_limits = -limits
        self._command_indices: Dict[Tuple[str, ...], np.ndarray] = {}
        # No elastic transmission, every joint actuated, published in PyBullet's order: step() and
        # _sample() can skip the reordering copies.
        self._rigid_in_order = (not transmissions and list(actuated) == list(internal)
                                and self._unit_scale)
        self.effort_limits: Dict[str, float] = dict(zip(actuated, (float(x) for x in limits)))

        fraction = (spec.gravity_compensation_fraction if options.gravity_compensation_fraction is None
                    else options.gravity_compensation_fraction)
        if not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
            raise SimulatorInputError(f"gravity_compensation_fraction must be in [0, 1], got {fraction!r}")
        self.gravity_compensation_fraction = float(fraction)

        self._armature = self._armature_from_spec()
        self._initial = self._initial_positions(options.initial_positions)

        disturbances = options.disturbances
        pub = self.joint_names
        self._sensor = SensorModel(disturbances.measurement_noise, disturbances.quantisation, pub)
        self._sensor_is_exact = not (disturbances.measurement_noise.enabled or disturbances.quantisation.enabled)
        self._external = (ExternalTorqueProfile(disturbances.external_torque, pub)
                          if disturbances.external_torque.enabled else None)
        self._friction = FrictionModel(disturbances.friction, pub) if disturbances.friction.enabled else None
        self._needs_dynamics = bool(np.any(self._armature > 0) or np.any(self._damping > 0)
                                    or self._friction is not None)
        modes = self.spec.transmission_modes if self._transmission_modes is None else self._transmission_modes
        try:
            self._drives = CompliantDrives(modes, self.actuated_joint_names, self.physics_time_step) if modes else None
        except ValueError as error:
            raise SimulatorInputError(str(error)) from None
        self.transmission_modes: Tuple[TransmissionMode, ...] = tuple(modes)

    def _published(self, internal_values: np.ndarray) -> np.ndarray:
        return internal_values[self._order]

    def _internal(self, published_values: np.ndarray) -> np.ndarray:
        values = np.empty_like(published_values)
        values[self._order] = published_values
        return values

    def _armature_from_spec(self) -> np.ndarray:
        armature = np.zeros(len(self._internal_names))
        targets = perturbed_inertia_targets(self.spec.name, mapping(self.spec.joint_inertia), self.perturbation)
        self.joint_inertia: Dict[str, float] = dict(targets)  # J_i in force at q = 0 (stated joints only)
        if not targets:
            return armature
        own = np.diag(self._dynamics.mass_matrix(np.zeros(len(self._internal_names))))
        for name, inertia in targets.items():
            i = self._internal_names.index(name)
            armature[i] = inertia - own[i]
            if armature[i] < 0:
                factor = self.perturbation.inertia[self.perturbation.joint_names.index(name)]
                raise SimulatorInputError(f"robot {self.spec.name}: joint {name} target inertia {inertia:.6g} "
                                          f"is below the links' own {own[i]:.6g} kg m^2"
                                          + (f" (perturbation.inertia_scale {factor:g} is too small)"
                                             if factor != 1.0 else ""))
        return armature

    def _initial_positions(self, override: Optional[JointValues]) -> Dict[str, float]:
        values = {name: 0.0 for name in self.link_joint_names}
        values.update({k: v for k, v in mapping(self.spec.initial_positions).items() if k in values})
        if override is not None:
            given = self._joint_values(override, "initial_positions", allow_subset=True)
            values.update(given)
        return values

    def _joint_values(self, values: JointValues, what: str, allow_subset: bool) -> Dict[str, float]:
        names = self.joint_names
        if isinstance(values, Mapping):
            unknown = [name for name in values if name not in names]
            if unknown:
                raise SimulatorInputError(f"{what}: unknown joint(s) {unknown}; joints are {list(names)}")
            result = {str(k): float(v) for k, v in values.items()}
        else:
            array = np.asarray(values, dtype=float).ravel()
            if array.size == len(names):
                result = dict(zip(names, array.tolist()))
            elif allow_subset and self.motor_joint_names and array.size == len(self.link_joint_names):
                result = dict(zip(self.link_joint_names, array.tolist()))
            else:
                raise SimulatorInputError(f"{what}: expected {len(names)} values in the order {list(names)}, "
                                          f"got {array.size}")
        for name, value in result.items():
            if not math.isfinite(value):
                raise SimulatorInputError(f"{what}: non-finite value {value!r} for joint {name!r}")
        return result

    # -------------------------------------------------------------- commands
    def set_efforts(self, efforts: Mapping[str, float], stamp: Optional[float] = None) -> None:
        """Command motor torques (N m) by joint name, any order, any subset.

        The values hold until replaced or until older than ``command_timeout``
        (simulation time since ``stamp``, default now), then drop to zero.
        An unknown name or a NaN/inf value raises SimulatorInputError and
        nothing of the call is applied.
        """
        if not isinstance(efforts, Mapping):
            raise SimulatorInputError(f"efforts must be a mapping joint name -> N m, got {type(efforts).__name__}")
        self.set_efforts_by_name(list(efforts.keys()), list(efforts.values()), stamp)

    def set_efforts_by_name(self, names: Sequence[str], efforts: Sequence[float],
                            stamp: Optional[float] = None) -> None:
        """Same as ``set_efforts`` from the parallel lists of a JointState-like message."""
        try:
            indices = self._command_indices.get(names if isinstance(names, tuple) else tuple(names))
        except TypeError:  # unhashable names: the full checks below say what is wrong
            indices = None
        if indices is not None and self._set_known_names(indices, efforts, stamp):
            return
        names = [str(name) for name in names]
        try:
            values = [float(value) for value in efforts]
        except (TypeError, ValueError) as error:
            raise SimulatorInputError(f"efforts must be numbers: {error}") from None
        if len(names) != len(values):
            raise SimulatorInputError(f"effort command has {len(names)} names but {len(values)} values")
        if len(set(names)) != len(names):
            raise SimulatorInputError(f"effort command names a joint twice: {names}")
        unknown = [name for name in names if name not in self.actuated_joint_names]
        if unknown:
            passive = [name for name in unknown if name in self.joint_names]
            hint = (f" ({passive} are passive link joints of elastic transmissions: command "
                    f"{list(self.motor_joint_names)})" if passive else "")
            raise SimulatorInputError(f"effort command for unknown joint(s) {unknown}{hint}; "
                                      f"actuated joints are {list(self.actuated_joint_names)}")
        bad = [(name, value) for name, value in zip(names, values) if not math.isfinite(value)]
        if bad:
            raise SimulatorInputError(f"effort command has non-finite value(s) {bad}; nothing applied")
        if stamp is None:
            stamp = self.time
        elif not math.isfinite(float(stamp)):
            raise SimulatorInputError(f"effort command stamp must be a finite time, got {stamp!r}")
        for name, value in zip(names, values):
            i = self.actuated_joint_names.index(name)
            self._command[i] = value
            self._command_stamp[i] = float(stamp)
            self._ever[i] = True
        if len(self._command_indices) < 64:  # a controller sends the same names every time
            self._command_indices[tuple(names)] = np.array([self.actuated_joint_names.index(name)
                                                            for name in names], dtype=int)

    def _set_known_names(self, indices: np.ndarray, efforts: Sequence[float], stamp: Optional[float]) -> bool:
        """The per-step path for names validated before; False: let the full checks name the problem."""
        try:
            values = [float(value) for value in efforts]
        except (TypeError, ValueError):
            return False
        if len(values) != len(indices) or not all(map(math.isfinite, values)):
            return False
        if stamp is None:
            stamp = self.time
        elif not math.isfinite(stamp):
            return False
        self._command[indices] = values
        self._command_stamp[indices] = stamp
        self._ever[indices] = True
        return True

    # ------------------------------------------------------------------ step
    @property
    def initial_positions(self) -> Dict[str, float]:
        """The start pose ``reset()`` returns to without arguments: rad per link joint."""
        return dict(self._initial)

    @property
    def time(self) -> float:
        """Simulation time in s: control steps times the control period (no drift)."""
        return self._step_count * self.time_step

    def step(self) -> JointStateSample:
        """Advance one control period; return the measured state at its end."""
        now = self.time
        stale = (now - self._command_stamp) > self.command_timeout * (1.0 + 1e-9) + 1e-12
        # The per-step fast path: name tuples only when there is something to name, and
        # count_nonzero because ndarray.any() costs microseconds on tiny arrays.
        any_stale = np.count_nonzero(stale)
        commanded = np.where(stale, 0.0, self._command) if any_stale else self._command
        applied = np.minimum(np.maximum(commanded, self._negative_limits), self._limits)
        self._saturated = (tuple(name for name, c, a in zip(self.actuated_joint_names, commanded, applied)
                                 if c != a) if np.count_nonzero(commanded != applied) else ())
        self._timed_out = (tuple(name for name, s, seen in zip(self.actuated_joint_names, stale, self._ever)
                                 if s and seen) if any_stale and np.count_nonzero(stale & self._ever) else ())
        if self._rigid_in_order:
            motor_torque = applied  # read only below
        else:
            motor_torque = np.zeros(len(self._internal_names))
            motor_torque[self._actuated] = applied
        for substep in range(self.substeps):
            if self._drives is not None:  # the drives' modes deliver their own torque, step by step
                if self._rigid_in_order:
                    motor_torque = self._drives.advance(applied)
                else:
                    motor_torque[self._actuated] = self._drives.advance(applied)
            self._physics_step(motor_torque, now + substep * self.physics_time_step)
        self._step_count += 1
        # what acts on the joints: the command, or the drives' torque at the end of the step
        self._applied = applied if self._drives is None else self._drives.acting(applied)
        self._sample()
        return self._measured

    def _physics_step(self, motor_torque: np.ndarray, time: float) -> None:
        q, qd = self._read_true_state()
        torque = motor_torque - self._damping * qd
        if self._stiffness.size:
            spring = self._stiffness * (q[self._elastic_motors] - q[self._elastic_links])
            torque[self._elastic_links] += spring
            torque[self._elastic_motors] -= spring
        if self.gravity_compensation_fraction:
            torque += self.gravity_compensation_fraction * self._dynamics.bias_torque(q, np.zeros_like(q))
        if self._external is not None:
            torque += self._internal(self._external(time))
        slope = self._damping
        if self._friction is not None:
            friction, friction_slope = self._friction.torque_and_slope(self._published(qd))
            torque += self._internal(friction)
            slope = slope + self._internal(friction_slope)
        if self._needs_dynamics:
            stick_slip = self._friction if (self._friction is not None and self._friction.stick_slip
                                            and self._friction.has_dry_friction) else None
            torque = self._dynamics.implicit_torque(q, qd, torque, self._armature, slope,
                                                    self.physics_time_step, stick_slip, self._order)
        self._call(p.setJointMotorControlArray, self._body, self._indices, p.TORQUE_CONTROL,
                   forces=(torque / self._scale).tolist())
        self._true_state_cache = None
        self._call(p.stepSimulation)

    def _read_true_state(self) -> Tuple[np.ndarray, np.ndarray]:
        # PyBullet's state only changes in stepSimulation and resetJointState: the state read after
        # one step is the state the next one starts from, so it is read once, not twice, per step.
        if self._true_state_cache is not None:
            return self._true_state_cache
        states = self._call(p.getJointStates, self._body, self._indices)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        if not self._unit_scale:
            q /= self._scale
            qd /= self._scale
        q.flags.writeable = False  # shared with the next step's start: nobody may edit it in place
        qd.flags.writeable = False
        self._true_state_cache = (q, qd)
        return q, qd

    def _sample(self) -> None:
        q, qd = self._read_true_state()
        if self._rigid_in_order:
            # Published order = PyBullet order and every joint actuated: the arrays are the sample.
            efforts = self._applied
            efforts.flags.writeable = False
            self._true = JointStateSample(self.time, self.joint_names, q, qd, efforts, self._saturated,
                                          self._timed_out)
            self._measured = self._true if self._sensor_is_exact else self._measured_sample(q, qd, efforts)
            return
        efforts = np.zeros(len(q))
        efforts[self._actuated] = self._applied
        if self._stiffness.size:
            # Spring torque at the end of the step (what a joint torque sensor would read).
            efforts[self._elastic_links] = self._stiffness * (q[self._elastic_motors] - q[self._elastic_links])
        positions, velocities = self._published(q), self._published(qd)
        published_efforts = self._published(efforts)
        for array in (positions, velocities, published_efforts):
            array.flags.writeable = False  # samples are shared: a caller must not edit them in place
        self._true = JointStateSample(self.time, self.joint_names, positions, velocities,
                                      published_efforts, self._saturated, self._timed_out)
        self._measured = (self._true if self._sensor_is_exact
                          else self._measured_sample(positions, velocities, published_efforts))

    def _measured_sample(self, positions, velocities, efforts) -> JointStateSample:
        measured_q, measured_qd = self._sensor.measure(positions, velocities)
        measured_q.flags.writeable = False
        measured_qd.flags.writeable = False
        return JointStateSample(self.time, self.joint_names, measured_q, measured_qd, efforts,
                                self._saturated, self._timed_out)

    def state(self, measured: bool = True) -> JointStateSample:
        """The state after the last step: as the sensors report it, or the true one."""
        return self._measured if measured else self._true

    # ----------------------------------------------------------------- reset
    def reset(self, positions: Optional[JointValues] = None, velocities: Optional[JointValues] = None,
              seed: Optional[int] = None) -> JointStateSample:
        """Put the arm at ``positions`` (default: the initial configuration) with
        ``velocities`` (default zero), time 0, no command, noise re-seeded.

        A mapping may name a subset: other link joints take the initial
        configuration; motors of an elastic arm left out are put at the static
        equilibrium theta = q + K^-1 g(q) (eq. (3) of De Luca & Ulivi 1992).
        After a reset the same commands and seed reproduce a trajectory bit for bit.
        """
        target = dict(self._initial)
        if positions is not None:
            target.update(self._joint_values(positions, "positions", allow_subset=True))
        speed = {name: 0.0 for name in self.joint_names}
        if velocities is not None:
            speed.update(self._joint_values(velocities, "velocities", allow_subset=True))
        n = len(self._internal_names)
        q = np.zeros(n)
        for name, value in target.items():
            q[self._internal_names.index(name)] = value
        missing_motors = [name for name in self.motor_joint_names if name not in target]
        if missing_motors:
            gravity = self._dynamics.bias_torque(q, np.zeros(n))
            for transmission in self.spec.elastic:
                if transmission.motor_joint in missing_motors:
                    link = self._internal_names.index(transmission.link_joint)
                    q[self._internal_names.index(transmission.motor_joint)] = (
                        q[link] + gravity[link] / transmission.stiffness)
        qd = np.array([speed[name] for name in self._internal_names])
        self._true_state_cache = None
        for index, position, velocity, scale in zip(self._indices, q, qd, self._scale):
            self._call(p.resetJointState, self._body, index, float(position * scale), float(velocity * scale))
        self._step_count = 0
        self._command = np.zeros(len(self.actuated_joint_names))
        self._command_stamp = np.full(len(self.actuated_joint_names), -math.inf)
        self._ever = np.zeros(len(self.actuated_joint_names), dtype=bool)
        self._applied = np.zeros(len(self.actuated_joint_names))
        self._saturated = ()
        self._timed_out = ()
        self._sensor.reseed(seed)
        if self._drives is not None:
            self._drives.reset()
        self._sample()
        return self._measured

    # -------------------------------------------------------------- info/close
    def robot_info(self) -> dict:
        """A summary for the node's start-up log."""
        info = {
            "robot": self.spec.name,
            "summary": self.spec.summary,
            "reference": self.spec.reference,
            "urdf": str(self.urdf_path),
            "angle_convention": self.spec.angle_convention,
            "joint_names": list(self.joint_names),
            "actuated_joint_names": list(self.actuated_joint_names),
            "link_joint_names": list(self.link_joint_names),
            "motor_joint_names": list(self.motor_joint_names),
            "effort_limits": dict(self.effort_limits),
            "control_period": self.time_step,
            "substeps": self.substeps,
            "physics_time_step": self.physics_time_step,
            "command_timeout": self.command_timeout,
            "gravity": list(self.gravity),
            "gravity_compensation_fraction": self.gravity_compensation_fraction,
            "viscous_damping": dict(zip(self.joint_names, self._published(self._damping).tolist())),
            "armature": dict(zip(self.joint_names, self._published(self._armature).tolist())),
            "joint_inertia": dict(self.joint_inertia),
            "perturbation": self.perturbation.as_dict(),
            "elastic_transmissions": [dataclasses.asdict(t) for t in self.spec.elastic],
            "transmission_modes": [dataclasses.asdict(mode) for mode in self.transmission_modes],
            "disturbances": {
                "measurement_noise": self.options.disturbances.measurement_noise.enabled,
                "quantisation": self.options.disturbances.quantisation.enabled,
                "external_torque": self.options.disturbances.external_torque.enabled,
                "friction": (self.options.disturbances.friction.model
                             if self.options.disturbances.friction.enabled else False),
            },
            "urdf_warnings": self.urdf_warnings,
            "pybullet_api_version": p.getAPIVersion(),
        }
        return info

    def close(self) -> None:
        if self._client is not None:
            try:
                p.disconnect(physicsClientId=self._client)
            finally:
                self._client = None

    @property
    def closed(self) -> bool:
        return self._client is None

    def __enter__(self) -> "ArmSimulator":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __del__(self):  # a forgotten close() must not leak a PyBullet client
        try:
            self.close()
        except Exception:
            pass
