"""PyBullet physics core of sim_bridge: torque-driven arms stepped one control period at a time.

No ROS here: the node wraps ``ArmSimulator``. One PyBullet client (DIRECT mode)
per simulator, closed by ``close()`` or the context manager.

Per physics step the simulator
  1. reads the true joint state,
  2. sums the joint torques: the motor command u (held over the control period,
     zeroed when stale, saturated at the effort limit), the robot's intrinsic
     viscous damping, spring gravity compensation, elastic transmission
     springs, external torque and friction (and the trial's noise.* disturbance,
     trial_noise_source.py, added to u),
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

Where the parts are: what the loaded arm is (joints, timing, damping, limits, armature, start
pose) is an ``ArmDescription`` made once by ``arm_description.load_arm``; the torque sum of
steps 2-3 is ``joint_torques.JointTorques``; held commands are ``commands.EffortCommands``;
what changes per step is a ``StepState``.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Dict, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .arm_description import ALLOWED_CONTROL_PERIODS_NOTE, ArmDescription, load_arm, robot_info
from .bullet import BulletConnection, import_pybullet
from .commands import EffortCommands
from .disturbances import ExternalTorqueProfile, FrictionModel, SensorModel
from .dynamics import JointSpaceDynamics
from .elastic import CompliantDrives, TransmissionMode
from .errors import SimulatorInputError
from .joint_torques import JointTorques
from .options import JointStateSample, JointValues, SimulatorOptions
from .perturbation import JointScales
from .robots import RobotSpec
from .trial_noise_source import TrialNoiseSource

__all__ = ["ALLOWED_CONTROL_PERIODS_NOTE", "ArmSimulator", "JointStateSample", "SimulatorOptions"]

p = import_pybullet()


@dataclasses.dataclass
class StepState:
    """What changes from step to step (besides the held commands, the sensor's random stream
    and the drives' modes, which their own objects keep)."""

    applied: np.ndarray                       # torque acting per actuated joint, N m
    step_count: int = 0                       # control steps since the last reset
    saturated: Tuple[str, ...] = ()           # joints whose command the effort limit cut
    timed_out: Tuple[str, ...] = ()           # joints whose command expired
    # PyBullet's joint state (q, qd) in published coordinates, internal order, while valid.
    # It only changes in stepSimulation and resetJointState: the state read after one step is
    # the state the next one starts from, so it is read once, not twice, per step.
    true_state: Optional[Tuple[np.ndarray, np.ndarray]] = None
    true: Optional[JointStateSample] = None      # the state at the end of the last step
    measured: Optional[JointStateSample] = None  # ... as the sensors report it


class ArmSimulator:
    """A torque-controlled arm in PyBullet, advanced one control period per ``step()``.

    ``ArmSimulator("oh_1988", control_period=2.5e-3)`` or ``ArmSimulator(options)``.
    ``transmission_modes``: compliant drives, ``elastic.TransmissionMode(joint, frequency_hz,
    damping)`` per mode (modes of one joint act in series); None: the robot's own (none).
    ``description`` is what the loaded arm is (arm_description.py).
    """

    def __init__(self, robot: Union[str, SimulatorOptions] = "oh_1988",
                 transmission_modes: Optional[Sequence[TransmissionMode]] = None, **overrides):
        options = robot if isinstance(robot, SimulatorOptions) else SimulatorOptions(robot=robot)
        if overrides:
            try:
                options = dataclasses.replace(options, **overrides)
            except TypeError as error:
                raise SimulatorInputError(f"unknown simulator option: {error}") from None
        self.options = options
        self._bullet = BulletConnection()
        try:
            arm = self.description = load_arm(options, transmission_modes, self._bullet)
            published = arm.joints.joint_names
            disturbances = options.disturbances
            self._sensor = SensorModel(disturbances.measurement_noise, disturbances.quantisation,
                                       published)
            timing = arm.timing
            self._trial_noise = TrialNoiseSource(options.noise, published, options.first_trial,
                                                 timing.control_period, timing.substeps,
                                                 timing.physics_time_step)
            # the sensors change nothing: the true sample is the measured one
            self._exact = self._sensor.exact and not self._trial_noise.measures
            external = (ExternalTorqueProfile(disturbances.external_torque, published)
                        if disturbances.external_torque.enabled else None)
            friction = (FrictionModel(disturbances.friction, published)
                        if disturbances.friction.enabled else None)
            dynamics = JointSpaceDynamics(self._bullet.call, arm.body, arm.joints.scale)
            self._torques = JointTorques(arm, dynamics, external, friction)
            self._drives = _compliant_drives(arm)
            self._commands = EffortCommands(arm.joints, arm.effort_limits,
                                            arm.timing.command_timeout)
            self._bullet_indices = list(arm.joints.bullet_indices)  # the list PyBullet takes
            self._state = StepState(applied=np.zeros(len(arm.joints.actuated_joint_names)))
            self.reset()
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ description
    @property
    def spec(self) -> RobotSpec:
        return self.description.spec

    @property
    def urdf_path(self) -> pathlib.Path:
        return self.description.urdf_path

    @property
    def urdf_warnings(self) -> str:
        return self.description.urdf_warnings

    @property
    def time_step(self) -> float:
        """The control period in s: one ``step()``."""
        return self.description.timing.control_period

    @property
    def substeps(self) -> int:
        return self.description.timing.substeps

    @property
    def physics_time_step(self) -> float:
        return self.description.timing.physics_time_step

    @property
    def command_timeout(self) -> float:
        return self.description.timing.command_timeout

    @property
    def gravity(self) -> Tuple[float, float, float]:
        return self.description.gravity

    @property
    def joint_names(self) -> Tuple[str, ...]:
        """The published joint order of every sample."""
        return self.description.joints.joint_names

    @property
    def actuated_joint_names(self) -> Tuple[str, ...]:
        return self.description.joints.actuated_joint_names

    @property
    def link_joint_names(self) -> Tuple[str, ...]:
        return self.description.joints.link_joint_names

    @property
    def motor_joint_names(self) -> Tuple[str, ...]:
        return self.description.joints.motor_joint_names

    @property
    def trial_noise(self) -> TrialNoiseSource:
        """noise.*: the trial the arm is in and its realisation (trial_noise_source.py)."""
        return self._trial_noise

    @property
    def perturbation(self) -> JointScales:
        return self.description.perturbation

    @property
    def effort_limits(self) -> Dict[str, float]:
        """N m per actuated joint."""
        return self.description.effort_limit_by_name

    @property
    def gravity_compensation_fraction(self) -> float:
        return self.description.gravity_compensation_fraction

    @property
    def joint_inertia(self) -> Dict[str, float]:
        """J_i in force at q = 0, kg m^2 (joints whose robot states one)."""
        return dict(self.description.joint_inertia)

    @property
    def transmission_modes(self) -> Tuple[TransmissionMode, ...]:
        return self.description.transmission_modes

    @property
    def initial_positions(self) -> Dict[str, float]:
        """The start pose ``reset()`` returns to without arguments: rad per link joint."""
        return dict(self.description.initial_positions)

    @property
    def _client(self) -> Optional[int]:
        """The PyBullet client id (two simulators never share one)."""
        return self._bullet.client

    # -------------------------------------------------------------- commands
    def set_efforts(self, efforts: Mapping[str, float], stamp: Optional[float] = None) -> None:
        """Command motor torques (N m) by joint name, any order, any subset.

        The values hold until replaced or until older than ``command_timeout``
        (simulation time since ``stamp``, default now), then drop to zero.
        An unknown name or a NaN/inf value raises SimulatorInputError and
        nothing of the call is applied.
        """
        if not isinstance(efforts, Mapping):
            raise SimulatorInputError(f"efforts must be a mapping joint name -> N m, "
                                      f"got {type(efforts).__name__}")
        self.set_efforts_by_name(list(efforts.keys()), list(efforts.values()), stamp)

    def set_efforts_by_name(self, names: Sequence[str], efforts: Sequence[float],
                            stamp: Optional[float] = None) -> None:
        """Same as ``set_efforts`` from the parallel lists of a JointState-like message."""
        self._commands.set_by_name(names, efforts, stamp, self.time)

    # ------------------------------------------------------------------ step
    @property
    def time(self) -> float:
        """Simulation time in s: control steps times the control period (no drift)."""
        return self._state.step_count * self.description.timing.control_period

    def step(self) -> JointStateSample:
        """Advance one control period; return the measured state at its end."""
        state, joints, timing = self._state, self.description.joints, self.description.timing
        now = self.time
        applied, state.saturated, state.timed_out = self._commands.acting(now)
        drives = self._drives
        if joints.rigid_in_order:
            motor_torque = applied  # read only below
        else:
            motor_torque = np.zeros(len(joints.internal_names))
            motor_torque[joints.actuated] = applied
        for substep in range(timing.substeps):
            if drives is not None:  # the drives' modes deliver their own torque, step by step
                if joints.rigid_in_order:
                    motor_torque = drives.advance(applied)
                else:
                    motor_torque[joints.actuated] = drives.advance(applied)
            self._physics_step(motor_torque, now + substep * timing.physics_time_step, substep)
        state.step_count += 1
        # what acts on the joints: the command, or the drives' torque at the end of the step
        state.applied = applied if drives is None else drives.acting(applied)
        self._sample()
        return state.measured

    def _physics_step(self, motor_torque: np.ndarray, time: float, substep: int) -> None:
        q, qd = self._read_true_state()
        # noise.*: this trial's disturbance adds to the effort (trial_noise_source.py)
        disturbance = self._trial_noise.disturbance(self._state.step_count, substep)
        if disturbance is not None:
            motor_torque = motor_torque + self.description.joints.internal(disturbance)
        torque = self._torques(q, qd, motor_torque, time)
        call, body = self._bullet.call, self.description.body
        call(p.setJointMotorControlArray, body, self._bullet_indices, p.TORQUE_CONTROL,
             forces=(torque / self.description.joints.scale).tolist())
        self._state.true_state = None
        call(p.stepSimulation)

    def _read_true_state(self) -> Tuple[np.ndarray, np.ndarray]:
        if self._state.true_state is not None:
            return self._state.true_state
        joints = self.description.joints
        states = self._bullet.call(p.getJointStates, self.description.body, self._bullet_indices)
        q = np.array([s[0] for s in states])
        qd = np.array([s[1] for s in states])
        if not joints.unit_scale:
            q /= joints.scale
            qd /= joints.scale
        q.flags.writeable = False  # shared with the next step's start: nobody may edit it in place
        qd.flags.writeable = False
        self._state.true_state = (q, qd)
        return q, qd

    def _sample(self) -> None:
        q, qd = self._read_true_state()
        state, joints = self._state, self.description.joints
        if joints.rigid_in_order:
            # Published order = PyBullet order and every joint actuated: the arrays are the sample.
            efforts = state.applied
            efforts.flags.writeable = False
            state.true = JointStateSample(self.time, joints.joint_names, q, qd, efforts,
                                          state.saturated, state.timed_out)
            state.measured = (state.true if self._exact
                              else self._measured_sample(q, qd, efforts))
            return
        efforts = np.zeros(len(q))
        efforts[joints.actuated] = state.applied
        if joints.stiffness.size:
            # Spring torque at the end of the step (what a joint torque sensor would read).
            efforts[joints.elastic_links] = joints.stiffness * (q[joints.elastic_motors]
                                                                - q[joints.elastic_links])
        positions, velocities = joints.published(q), joints.published(qd)
        published_efforts = joints.published(efforts)
        for array in (positions, velocities, published_efforts):
            # samples are shared: a caller must not edit them in place
            array.flags.writeable = False
        state.true = JointStateSample(self.time, joints.joint_names, positions, velocities,
                                      published_efforts, state.saturated, state.timed_out)
        state.measured = (state.true if self._exact
                          else self._measured_sample(positions, velocities, published_efforts))

    def _measured_sample(self, positions, velocities, efforts) -> JointStateSample:
        # noise.* first (this trial's row), then disturbances.measurement_noise and quantisation
        measured_q, measured_qd = self._trial_noise.measure(positions, velocities)
        if not self._sensor.exact:
            measured_q, measured_qd = self._sensor.measure(measured_q, measured_qd)
        measured_q.flags.writeable = False
        measured_qd.flags.writeable = False
        return JointStateSample(self.time, self.joint_names, measured_q, measured_qd, efforts,
                                self._state.saturated, self._state.timed_out)

    def state(self, measured: bool = True) -> JointStateSample:
        """The state after the last step: as the sensors report it, or the true one."""
        return self._state.measured if measured else self._state.true

    # ----------------------------------------------------------------- reset
    def reset(self, positions: Optional[JointValues] = None,
              velocities: Optional[JointValues] = None,
              seed: Optional[int] = None,
              trial_index: Optional[int] = None) -> JointStateSample:
        """Put the arm at ``positions`` (default: the initial configuration) with
        ``velocities`` (default zero), time 0, no command, noise re-seeded.

        A reset starts a trial of ``options.noise`` (trial_noise_source.py): ``trial_index``, or
        the one after the last; its start offset is added to the target positions.

        A mapping may name a subset: other link joints take the initial
        configuration; motors of an elastic arm left out are put at the static
        equilibrium theta = q + K^-1 g(q) (eq. (3) of De Luca & Ulivi 1992).
        After a reset the same commands and seed reproduce a trajectory bit for bit.
        """
        arm = self.description
        joints = arm.joints
        target = dict(arm.initial_positions)
        if positions is not None:
            target.update(joints.joint_values(positions, "positions", allow_subset=True))
        speed = {name: 0.0 for name in joints.joint_names}
        if velocities is not None:
            speed.update(joints.joint_values(velocities, "velocities", allow_subset=True))
        self._trial_noise.begin(trial_index)  # the targets are valid: a trial starts
        for name, offset in self._trial_noise.start_offsets().items():
            if name in target:  # a motor left out follows its link at equilibrium
                target[name] += offset
        internal = joints.internal_names
        q = np.zeros(len(internal))
        for name, value in target.items():
            q[internal.index(name)] = value
        missing_motors = [name for name in joints.motor_joint_names if name not in target]
        if missing_motors:
            gravity = self._torques.dynamics.bias_torque(q, np.zeros(len(internal)))
            for transmission in arm.spec.elastic:
                if transmission.motor_joint in missing_motors:
                    link = internal.index(transmission.link_joint)
                    q[internal.index(transmission.motor_joint)] = (
                        q[link] + gravity[link] / transmission.stiffness)
        qd = np.array([speed[name] for name in internal])
        self._state.true_state = None
        for index, position, velocity, scale in zip(joints.bullet_indices, q, qd, joints.scale):
            self._bullet.call(p.resetJointState, arm.body, index, float(position * scale),
                              float(velocity * scale))
        self._state = StepState(applied=np.zeros(len(joints.actuated_joint_names)))
        self._commands.clear()
        self._sensor.reseed(seed)
        if self._drives is not None:
            self._drives.reset()
        self._sample()
        return self._state.measured

    # -------------------------------------------------------------- info/close
    def robot_info(self) -> dict:
        """A summary for the node's start-up log."""
        return robot_info(self.description)

    def close(self) -> None:
        self._bullet.close()

    @property
    def closed(self) -> bool:
        return self._bullet.closed

    def __enter__(self) -> "ArmSimulator":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __del__(self):  # a forgotten close() must not leak a PyBullet client
        try:
            self.close()
        except Exception:
            pass


def _compliant_drives(arm: ArmDescription) -> Optional[CompliantDrives]:
    """The drives' transmission modes, advanced per physics step; None: rigid drives."""
    if not arm.transmission_modes:
        return None
    try:
        return CompliantDrives(arm.transmission_modes, arm.joints.actuated_joint_names,
                               arm.timing.physics_time_step)
    except ValueError as error:
        raise SimulatorInputError(str(error)) from None
