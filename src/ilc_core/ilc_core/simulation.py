"""One learning trial in simulation: plant + feedback law + injection point.

``simulate_trial(loop, reference, memory)`` resets the plant to the
repositioned initial state (exactly the same every trial, as the papers
assume), plays the memory where ``loop.injection`` says (added to the effort,
or to the position reference), and returns a :class:`~.trial.TrialData` on the
reference's grid.

Timing convention (all loops): at sample n (time n T) the controller reads
the state, computes its command and holds it for [nT, (n+1)T). Sample n of
the record holds the state *at* nT and the command computed there, so
feedforward[n] first shows in position[n+1]. Every trial integrates one
period past the reference's last sample (reference and memory held), so the
effect of the last command is not lost: ``TrialRecord.states`` has
n_samples + 1 rows and its last row is the state at n_samples * T; the
TrialData itself has exactly the reference's samples.

``command`` in the TrialData is the total signal at the injection point:
the total effort u' + v (after saturation) for 'effort', the modified
reference y_d + mu actually played for 'position_reference'.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Optional

import numpy as np
from scipy import signal
from scipy.linalg import expm

from ilc_formats.trial_noise import NoiseSpec

from .control import JointPD
from .measured_loop import (active_noise, disturbance_samples, refuse_both, sensor_noise_input,
                            trial_noise_for)
from .models.arm_1989 import Arm1989
from .models.elastic_1992 import ElasticArm1992
from .models.integration import integrate_step
from .models.kavli_servo import KavliServo
from .trajectories import Reference
from .trial import INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, ILCInputError, Memory, TrialData

__all__ = [
    "TrialRecord", "Arm1989Loop", "KavliLoop", "ElasticArmLoop", "TorqueLoop",
    "simulate_trial", "simulate_trial_record",
]


@dataclasses.dataclass(frozen=True, eq=False)
class TrialRecord:
    """A simulated trial with what a real robot would not log."""

    trial: TrialData
    # (n_samples + 1, n_states), last row at t = n_samples * T
    states: np.ndarray
    # (n_samples, n_joints) bool, where a limit clipped the command
    saturated: Optional[np.ndarray] = None


@dataclasses.dataclass
class _Run:
    position: np.ndarray
    states: np.ndarray
    applied: np.ndarray                      # the feedforward actually applied
    command: np.ndarray
    feedback: Optional[np.ndarray] = None
    velocity: Optional[np.ndarray] = None
    acceleration: Optional[np.ndarray] = None
    saturated: Optional[np.ndarray] = None


def _extend(series: np.ndarray) -> np.ndarray:
    """Append one held sample (the step past the end of the trial)."""
    return np.concatenate([series, series[-1:]], axis=0)


# --- 1989: geared arm under joint PD -------------------------------------------
def _second_order_transfer(phi, b, c, d):
    """(num, den) in powers of z^-1 of c (zI - phi)^-1 b + d for a 2 x 2 phi.

    Written out from the adjugate instead of scipy.signal.ss2tf, whose
    difference of characteristic polynomials cancels catastrophically when
    phi is close to the identity (400 us steps: numerator ~ 1e-9 of the
    denominator, so 1e-7 relative error in the gain).
    """
    adjugate_constant = np.array([[-phi[1, 1], phi[0, 1]], [phi[1, 0], -phi[0, 0]]])
    den = np.array([1.0, -np.trace(phi), phi[0, 0] * phi[1, 1] - phi[0, 1] * phi[1, 0]])
    num = np.array([0.0, c @ b, c @ adjugate_constant @ b]) + d * den
    return num, den


def _lti_outputs(phi, b, c_rows, d_cols, w, x0):
    """Outputs c x + d w of x[n+1] = phi x[n] + b w[n], x[0] = x0, scalar input w.

    Forced part by lfilter of each output's transfer function, free part as
    the impulse response of (phi, phi x0, c, c x0): everything runs in C.
    """
    impulse = np.zeros_like(w)
    impulse[0] = 1.0
    outputs = []
    for c, d in zip(c_rows, d_cols):
        num, den = _second_order_transfer(phi, b, c, d)
        free_num, _ = _second_order_transfer(phi, phi @ x0, c, c @ x0)
        outputs.append(signal.lfilter(num, den, w) + signal.lfilter(free_num, den, impulse))
    return outputs


class Arm1989Loop:
    """The 1989 arm under the joint PD (14); the memory is added to the effort (eq. 2).

    ``feedback_timing='sampled'`` (default) is the DSP: PD computed from the
    measurements at each 400 us sample and held. ``'continuous'`` is an
    analog PD (the w(s) of eq. 16 exactly), with reference and memory
    interpolated linearly between samples; it needs the linear arm.
    ``initial_jitter`` (rad, seeded) perturbs the start position per trial,
    standing in for the paper's friction-induced non-repeatable resets.
    ``noise`` (a NoiseSpec, sampled PD on the rigid arm) adds the non-repeating parts of
    :mod:`~.measured_loop`; additive noise keeps the linear arm's fast path (the sensor noise
    enters as the input -(kp n_q + kd n_v), the disturbance adds to it), quantisation runs the
    stepwise loop.
    """

    injection = INJECTION_EFFORT

    def __init__(self, arm: Optional[Arm1989] = None, pd: Optional[JointPD] = None,
                 feedback_timing: str = "sampled", initial_jitter: float = 0.0,
                 noise: Optional[NoiseSpec] = None):
        self.arm = arm if arm is not None else Arm1989()
        p = self.arm.parameters
        self.pd = pd if pd is not None else JointPD(p.kp, p.kd, effort_limit=p.effort_limit,
                                                    joint_names=self.arm.joint_names)
        if self.pd.n_joints != self.arm.n_joints:
            raise ILCInputError(f"pd has {self.pd.n_joints} joints, the arm {self.arm.n_joints}")
        if feedback_timing not in ("sampled", "continuous"):
            raise ILCInputError("feedback_timing must be 'sampled' or 'continuous', got "
                                f"{feedback_timing!r}")
        linear = p.is_linear and self.pd.gravity is None and self.pd.effort_limit is None
        if feedback_timing == "continuous" and not linear:
            raise ILCInputError("continuous feedback needs the linear arm (no gravity, friction, "
                                "quantisation or limits)")
        if p.transmission and not (linear and feedback_timing == "sampled"):
            raise ILCInputError("transmission modes are simulated on the linear arm (no gravity, "
                                "friction, quantisation or limits) under the sampled PD")
        self.feedback_timing = feedback_timing
        self.linear = linear
        self.initial_jitter = float(initial_jitter)
        self.noise = active_noise(noise)
        if self.noise is not None:
            if feedback_timing != "sampled" or p.transmission:
                raise ILCInputError("noise is simulated under the sampled PD on the rigid arm (no "
                                    "continuous feedback_timing, no transmission modes)")
            refuse_both("initial_jitter", self.initial_jitter, self.noise, "start_std")
            refuse_both("the arm's position_resolution (plant.quantisation.position)",
                        p.position_resolution, self.noise, "position_resolution")
            refuse_both("the arm's velocity_resolution (plant.quantisation.velocity)",
                        p.velocity_resolution, self.noise, "velocity_resolution")
        self.joint_names = self.arm.joint_names
        self.sample_period = p.sample_period

    def _run(self, reference: Reference, feedforward: np.ndarray, rng,
             trial_noise=None) -> _Run:
        n = self.arm.n_joints
        x0 = np.concatenate([reference.position[0], np.zeros(n)])
        if self.initial_jitter:
            x0[:n] += rng.normal(0.0, self.initial_jitter, n)
        if trial_noise is not None:
            x0[:n] += trial_noise.start_offset
            if self.linear and not self.noise.quantised:
                return self._run_linear(reference, feedforward, x0, trial_noise)
            return self._run_stepwise(reference, feedforward, x0, trial_noise)
        if self.arm.parameters.transmission:
            return self._run_compliant(reference, feedforward, x0)
        if self.linear:
            return self._run_linear(reference, feedforward, x0)
        return self._run_stepwise(reference, feedforward, x0)

    def _closed_loop_matrices(self, joint: int, period: float):
        """Per-joint discrete closed loop (phi, b, d_q, d_v) for the combined input w."""
        kp, kd = self.pd.kp[joint], self.pd.kd[joint]
        inertia, damping = self.arm.inertia[joint], self.arm.damping[joint]
        if self.feedback_timing == "sampled":
            phi, gamma = self.arm.discretize(period)
            return phi[joint] - np.outer(gamma[joint], [kp, kd]), gamma[joint], np.zeros(2)
        # analog PD, input w = kp q_d + kd qdot_d + v linear between samples (first-order hold):
        # with xi = x - gamma1 w the recursion is xi+ = phi xi + (phi gamma1 + gamma0 - gamma1) w.
        a = np.array([[0.0, 1.0], [-kp / inertia, -(damping + kd) / inertia]])
        augmented = np.zeros((4, 4))
        augmented[:2, :2] = a
        augmented[1, 2] = 1.0 / inertia
        augmented[2, 3] = 1.0
        exponential = expm(augmented * period)
        phi, gamma0, gamma1 = exponential[:2, :2], exponential[:2, 2], exponential[:2, 3] / period
        return phi, phi @ gamma1 + gamma0 - gamma1, gamma1

    def _run_linear(self, reference, feedforward, x0, trial_noise=None) -> _Run:
        period = reference.sample_period
        position_ref, velocity_ref = _extend(reference.position), _extend(reference.velocity)
        v = _extend(feedforward)
        w = self.pd.kp * position_ref + self.pd.kd * velocity_ref + v
        if trial_noise is not None:
            position_noise, velocity_noise, noise_effort = sensor_noise_input(
                trial_noise, self.pd.kp, self.pd.kd, reference.n_samples)
            disturbance = disturbance_samples(trial_noise, reference.n_samples, period)
            w = w + _extend(noise_effort) + disturbance
        states = np.empty((w.shape[0], 2 * self.arm.n_joints))
        n = self.arm.n_joints
        for j in range(n):
            phi, b, through = self._closed_loop_matrices(j, period)
            # deviations from the rest equilibrium (q0, 0), held by w = kp q0
            rest_input = self.pd.kp[j] * x0[j]
            dw = w[:, j] - rest_input
            xi0 = np.array([0.0, x0[n + j]]) - through * dw[0]
            q, qdot = _lti_outputs(phi, b, np.eye(2), through, dw, xi0)
            states[:, j] = q + x0[j]
            states[:, n + j] = qdot
        recorded = states[:-1]
        q, qdot = recorded[:, :n], recorded[:, n:]
        if trial_noise is not None:  # what the sensors read, as TrialNoise.measure adds it
            measured, measured_velocity = q + position_noise, qdot + velocity_noise
            feedback = (self.pd.kp * (reference.position - measured)
                        + self.pd.kd * (reference.velocity - measured_velocity))
            command = feedback + feedforward
            acceleration = ((command + disturbance[:-1] - self.arm.damping * qdot)
                            / self.arm.inertia)
            return _Run(measured, states, feedforward.copy(), command, feedback,
                        measured_velocity, acceleration, np.zeros(q.shape, dtype=bool))
        feedback = self.pd.kp * (reference.position - q) + self.pd.kd * (reference.velocity - qdot)
        command = feedback + feedforward
        acceleration = (command - self.arm.damping * qdot) / self.arm.inertia
        return _Run(q, states, feedforward.copy(), command, feedback, qdot, acceleration,
                    np.zeros(q.shape, dtype=bool))

    def _run_compliant(self, reference, feedforward, x0) -> _Run:
        """The linear arm with transmission modes under the sampled PD: per joint the exact ZOH
        recursion of [q, qdot, mode torques and rates], u = kp (q_d - q) + kd (qdot_d - qdot) + v.
        ``states`` holds [q, qdot] of every joint, then each joint's mode states."""
        period, n = reference.sample_period, self.arm.n_joints
        phi, gamma = self.arm.compliant_discretize(period)
        size = phi.shape[1]
        gains = np.zeros((n, size))
        gains[:, 0], gains[:, 1] = self.pd.kp, self.pd.kd
        closed = phi - gamma[:, :, None] * gains[:, None, :]
        # deviations from rest at (q0, 0), held by w = kp q0 with u = 0: every mode torque 0
        w = (self.pd.kp * _extend(reference.position) + self.pd.kd * _extend(reference.velocity)
             + _extend(feedforward) - self.pd.kp * x0[:n])
        history = np.empty((w.shape[0], n, size))
        state = np.zeros((n, size))
        state[:, 1] = x0[n:]
        for k in range(w.shape[0]):
            history[k] = state
            state = np.einsum("jab,jb->ja", closed, state) + gamma * w[k][:, None]
        q, qdot = history[:-1, :, 0] + x0[:n], history[:-1, :, 1]
        acting = history[:-1, :, size - 2]
        states = np.concatenate([history[:, :, 0] + x0[:n], history[:, :, 1],
                                 history[:, :, 2:].reshape(w.shape[0], -1)], axis=1)
        feedback = self.pd.kp * (reference.position - q) + self.pd.kd * (reference.velocity - qdot)
        acceleration = (acting - self.arm.damping * qdot) / self.arm.inertia
        return _Run(q, states, feedforward.copy(), feedback + feedforward, feedback, qdot,
                    acceleration, np.zeros(q.shape, dtype=bool))

    def _run_stepwise(self, reference, feedforward, x0, trial_noise=None) -> _Run:
        n_samples, n = reference.n_samples, self.arm.n_joints
        period = reference.sample_period
        disturbance = (None if trial_noise is None
                       else disturbance_samples(trial_noise, n_samples, period))
        if trial_noise is not None:  # drawn at once: the same rows TrialNoise.measure draws
            position_noise, velocity_noise = trial_noise.draw_sensor_noise(n_samples)
        states = np.empty((n_samples + 1, 2 * n))
        position, velocity = np.empty((n_samples, n)), np.empty((n_samples, n))
        feedback, command = np.empty((n_samples, n)), np.empty((n_samples, n))
        acceleration = np.empty((n_samples, n))
        saturated = np.zeros((n_samples, n), dtype=bool)
        q, qdot = x0[:n], x0[n:]
        arm, pd = self.arm, self.pd
        for k in range(n_samples):
            if trial_noise is None:
                q_meas, qdot_meas = arm.measure_split(q, qdot)
            else:  # noise then either resolution (never both: refused at construction)
                q_meas, qdot_meas = arm.measure_split(*trial_noise.quantise(
                    q + position_noise[k], qdot + velocity_noise[k]))
            u_fb = pd.feedback(reference.position[k], reference.velocity[k], q_meas, qdot_meas,
                               out=feedback[k])
            u = pd.command(u_fb, feedforward[k], out=command[k])
            if disturbance is not None:  # at the joint, after the effort limit
                u = u + disturbance[k]
            states[k, :n], states[k, n:] = q, qdot
            position[k], velocity[k] = q_meas, qdot_meas
            saturated[k] = pd.saturated
            acceleration[k] = arm.acceleration(q, qdot, u)
            q, qdot = arm.step_split(q, qdot, u, period)
        states[n_samples, :n], states[n_samples, n:] = q, qdot
        return _Run(position, states, feedforward.copy(), command, feedback, velocity,
                    acceleration, saturated)


# --- Kavli 1992: closed servo, memory as a reference offset ---------------------
class KavliLoop:
    """Kavli's servo: the memory u is added to the programmed trajectory d (r = d + u).

    ``program_period`` (s, e.g. 0.05 as on the TR4000) models the robot
    controller's continuous-path program: the modified reference is taken
    every program period and linearly interpolated back to 100 Hz, so the
    offset actually played is smoothed. ``noise_std`` adds white resolver
    noise (seeded) to the measured position. Every trial starts at rest at
    the trajectory's first point d[0] (past outputs d[0], past inputs
    d[0] / dc_gain), independent of the memory. ``input_delay_samples`` delays
    what the servo sees by a transport delay the AR model does not have.
    """

    injection = INJECTION_POSITION_REFERENCE

    def __init__(self, servo: Optional[KavliServo] = None, program_period: Optional[float] = None,
                 noise_std: float = 0.0, input_delay_samples: int = 0):
        self.servo = servo if servo is not None else KavliServo()
        self.joint_names = self.servo.joint_names
        self.sample_period = self.servo.sample_period
        if program_period is not None:
            ratio = program_period / self.sample_period
            if not np.isfinite(ratio) or ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
                raise ILCInputError(
                    f"program_period {program_period!r} s must be a whole multiple of "
                    f"{self.sample_period} s")
        self.program_period = program_period
        self.noise_std = float(noise_std)
        if int(input_delay_samples) != input_delay_samples or input_delay_samples < 0:
            raise ILCInputError("input_delay_samples must be a whole number >= 0, got "
                                f"{input_delay_samples!r}")
        # a transport delay the AR models do not contain (the robot program's interface,
        # the hydraulics): the servo sees the reference this many samples late
        self.input_delay_samples = int(input_delay_samples)

    def _played(self, modified: np.ndarray) -> np.ndarray:
        if self.program_period is None:
            return modified
        stride = int(round(self.program_period / self.sample_period))
        index = np.arange(modified.shape[0])
        knots = np.unique(np.append(index[::stride], index[-1]))
        return np.interp(index, knots, modified[knots])

    def _run(self, reference: Reference, feedforward: np.ndarray, rng) -> _Run:
        d = reference.position[:, 0]
        played = self._played(d + feedforward[:, 0])
        delayed = np.concatenate([np.full(self.input_delay_samples, played[0]),
                                  played])[:played.size]
        response = self.servo.respond(_extend(delayed), rest_position=d[0])
        measured = response[:-1] + self.servo.noise(d.shape[0], self.noise_std, rng)
        applied = (played - d)[:, None]
        return _Run(measured[:, None], response[:, None], applied, played[:, None])


# --- De Luca & Ulivi 1992: elastic joints, motor PD ---------------------------------
class ElasticArmLoop:
    """The elastic-joint arm under the motor PD (2)-(3), integrated per control period.

    injection 'position_reference' (the paper's scheme): the motor PD is fed
    the link reference v = q_d + mu. injection 'effort': mu is added to the
    PD's motor torque. The integrator ('rk2' = Heun, as in the paper, or
    'rk4', with ``substeps`` per 2.5 ms period) holds the torque over the
    period. The trial starts at rest at q_d(0) with no joint deformation
    (theta = q, the paper's statement), unless ``initial_deformation`` puts
    the motors at the static deflection theta = q + K_E^-1 e1(q) or
    ``initial_state`` gives the state outright. ``velocity_feedforward``: the PD's damping acts
    on the error to the reference's velocity, K_D (vdot - thetadot), vdot = qdot_d + mu' (mu' by
    finite differences), as a position servo fed a trajectory's velocities does, instead of the
    paper's -K_D thetadot.
    """

    def __init__(self, arm: Optional[ElasticArm1992] = None, pd=None,
                 injection: str = INJECTION_POSITION_REFERENCE, integrator: str = "rk2",
                 substeps: int = 1, initial_deformation: bool = False, initial_state=None,
                 velocity_feedforward: bool = False):
        self.arm = arm if arm is not None else ElasticArm1992()
        self.pd = pd if pd is not None else self.arm.motor_pd()
        self.velocity_feedforward = bool(velocity_feedforward)
        if injection not in (INJECTION_POSITION_REFERENCE, INJECTION_EFFORT):
            raise ILCInputError("injection must be 'position_reference' or 'effort', got "
                                f"{injection!r}")
        self.injection = injection
        self.integrator, self.substeps = integrator, int(substeps)
        # validates
        integrate_step(lambda x, u, t: x, np.zeros(1), None, 0.0, 1.0, integrator, self.substeps)
        self.initial_deformation = bool(initial_deformation)
        self.initial_state = (None if initial_state is None
                              else np.asarray(initial_state, float).copy())
        if self.initial_state is not None and self.initial_state.shape != (8,):
            raise ILCInputError("initial_state must have the 8 entries of the state layout, got "
                                f"{self.initial_state.shape}")
        self.joint_names = self.arm.joint_names
        self.sample_period = self.arm.parameters.sample_period

    def _run(self, reference: Reference, feedforward: np.ndarray, rng) -> _Run:
        n_samples, period = reference.n_samples, reference.sample_period
        state = (self.initial_state.copy() if self.initial_state is not None
                 else self.arm.rest_state(reference.position[0], self.initial_deformation))
        states = np.empty((n_samples + 1, 8))
        acceleration = np.empty((n_samples, 2))
        torque = np.empty((n_samples, 2))
        saturated = np.zeros((n_samples, 2), dtype=bool)
        on_reference = self.injection == INJECTION_POSITION_REFERENCE
        link_reference = reference.position + feedforward if on_reference else reference.position
        feedback = np.empty((n_samples, 2))
        limit = self.pd.effort_limit
        damped = None
        if self.velocity_feedforward:
            damped = self.pd.kd * (reference.velocity + (
                np.gradient(feedforward, period, axis=0) if on_reference and n_samples > 1
                else 0.0))
        for k in range(n_samples):
            u_pd = self.pd.feedback(link_reference[k], state[2:4], state[6:8], out=feedback[k])
            if damped is not None:
                u_pd += damped[k]
                if limit is not None:
                    np.clip(u_pd, -limit, limit, out=u_pd)
            saturated[k] = self.pd.saturated
            u = u_pd
            if not on_reference:
                u = u_pd + feedforward[k]
                if limit is not None:
                    saturated[k] = np.abs(u) > limit
                    u = np.clip(u, -limit, limit)
            states[k], torque[k] = state, u
            acceleration[k] = self.arm.accelerations(state, u)[:2]
            state = integrate_step(self.arm.derivatives, state, u, k * period, period,
                                   self.integrator, self.substeps)
        states[n_samples] = state
        recorded = states[:-1]
        command = link_reference if on_reference else torque
        return _Run(recorded[:, 0:2], states, feedforward.copy(), command, feedback,
                    recorded[:, 4:6], acceleration, saturated)


# --- Oh, Bien & Suh 1988: torque-driven plants ------------------------------------
class TorqueLoop:
    """A continuous-time plant driven by nominal torque + memory [+ joint PD].

    Used for the 1988 two-link arm (nominal = the modeled Newton-Euler torque
    tau^N on the reference; the learned u_k is added to it) and Example 1's
    LTV system (no nominal). ``plant.derivatives(state, effort, t)`` with
    state [position, velocity]. ``input_hold='foh'`` (default) interpolates
    the feedforward linearly between samples, the sampled stand-in for the
    papers' continuous-time inputs; 'zoh' holds it. Feedback, if any, is
    always sampled and held. The trial starts at x(0) = x^D(0), the
    reference's first position and velocity (the paper's repositioning).
    ``feedback_effort`` is the PD output, zeros when there is no PD.

    ``injection`` 'position_reference' (needs the PD): the memory mu is an offset on the PD's
    reference, which tracks q_d + mu with the velocity qdot_d + mu' (mu' by finite differences),
    as a position-controlled arm's servo follows a trajectory q_d + mu sent to its
    joint_trajectory_controller; the nominal torque, if any, stays that of q_d.

    ``noise`` (a NoiseSpec) adds the non-repeating parts of :mod:`~.measured_loop`: the PD acts
    on the measured state, which is what is recorded; the disturbance torque is sampled at the
    control instants and interpolated (held) as the feedforward is.
    """

    def __init__(self, plant, nominal: Optional[Callable[[Reference], np.ndarray]] = None,
                 pd: Optional[JointPD] = None, input_hold: str = "foh", integrator: str = "rk4",
                 substeps: int = 1, sample_period: float = 0.001,
                 injection: str = INJECTION_EFFORT, noise: Optional[NoiseSpec] = None):
        if input_hold not in ("foh", "zoh"):
            raise ILCInputError(f"input_hold must be 'foh' or 'zoh', got {input_hold!r}")
        if injection not in (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE):
            raise ILCInputError("injection must be 'effort' or 'position_reference', got "
                                f"{injection!r}")
        if injection == INJECTION_POSITION_REFERENCE and pd is None:
            raise ILCInputError("a position_reference memory needs the PD that tracks it")
        self.injection = injection
        # validates
        integrate_step(lambda x, u, t: x, np.zeros(1), None, 0.0, 1.0, integrator, substeps)
        self.plant, self.nominal, self.pd = plant, nominal, pd
        self.input_hold, self.integrator, self.substeps = input_hold, integrator, int(substeps)
        self.joint_names = tuple(plant.joint_names)
        self.sample_period = float(sample_period)
        self.noise = active_noise(noise)

    def _run(self, reference: Reference, feedforward: np.ndarray, rng,
             trial_noise=None) -> _Run:
        n_samples, n = reference.n_samples, len(self.joint_names)
        period = reference.sample_period
        nominal = (np.zeros_like(feedforward) if self.nominal is None
                   else np.asarray(self.nominal(reference), float))
        if nominal.shape != feedforward.shape:
            raise ILCInputError(f"nominal torque has shape {nominal.shape}, expected "
                                f"{feedforward.shape}")
        on_reference = self.injection == INJECTION_POSITION_REFERENCE
        open_loop = _extend(nominal if on_reference else nominal + feedforward)
        target, target_velocity = reference.position, reference.velocity
        if on_reference:
            target = reference.position + feedforward
            target_velocity = reference.velocity + (
                np.gradient(feedforward, period, axis=0) if n_samples > 1
                else np.zeros_like(feedforward))
        state = np.concatenate([reference.position[0], reference.velocity[0]])
        # the torque at the joint: open loop plus, with noise, the disturbance (not commanded)
        acting = open_loop
        if trial_noise is not None:
            state[:n] += trial_noise.start_offset
            acting = open_loop + disturbance_samples(trial_noise, n_samples, period)
            measured = np.empty((n_samples, 2 * n))
        states = np.empty((n_samples + 1, 2 * n))
        feedback = np.zeros((n_samples, n))
        command = np.empty((n_samples, n))
        acceleration = np.empty((n_samples, n))
        for k in range(n_samples):
            sensed = state
            if trial_noise is not None:
                sensed = measured[k]
                sensed[:n], sensed[n:] = trial_noise.measure(state[:n], state[n:])
            u_fb = (self.pd.feedback(target[k], target_velocity[k], sensed[:n], sensed[n:])
                    if self.pd is not None else np.zeros(n))
            u = u_fb + open_loop[k]
            states[k], feedback[k], command[k] = state, u_fb, u
            if trial_noise is not None:
                u = u_fb + acting[k]
            acceleration[k] = self.plant.derivatives(state, u, k * period)[n:]
            if self.input_hold == "foh":
                # feedback held, feedforward on the straight line to the next sample
                slope, t0 = (acting[k + 1] - acting[k]) / period, k * period
                effort = (lambda t, base=u, slope=slope, t0=t0: base + slope * (t - t0))
            else:
                effort = u
            state = integrate_step(self.plant.derivatives, state, effort, k * period, period,
                                   self.integrator, self.substeps)
        states[n_samples] = state
        recorded = states[:-1] if trial_noise is None else measured  # what the sensors read
        if on_reference:
            command = target  # the reference played, as the elastic arm's loop records it
        return _Run(recorded[:, :n], states, feedforward.copy(), command, feedback,
                    recorded[:, n:], acceleration, None)


# --- the trial ----------------------------------------------------------------------------
def _check_inputs(loop, reference: Reference, memory: Optional[Memory]) -> np.ndarray:
    if not isinstance(reference, Reference):
        raise ILCInputError("reference must be a trajectories.Reference, got "
                            f"{type(reference).__name__}")
    if tuple(reference.joint_names) != tuple(loop.joint_names):
        raise ILCInputError(f"reference joints {list(reference.joint_names)} do not match the "
                            f"plant's {list(loop.joint_names)}")
    if not np.isclose(reference.sample_period, loop.sample_period, rtol=1e-9, atol=0.0):
        raise ILCInputError(f"reference sample period {reference.sample_period} s differs from "
                            f"the loop's {loop.sample_period} s")
    if memory is None:
        return np.zeros((reference.n_samples, reference.n_joints))
    if not isinstance(memory, Memory):
        raise ILCInputError(f"memory must be a trial.Memory or None, got {type(memory).__name__}")
    if memory.joint_names != reference.joint_names:
        raise ILCInputError(f"memory joints {list(memory.joint_names)} do not match the "
                            f"reference's {list(reference.joint_names)}")
    if memory.n_samples != reference.n_samples:
        raise ILCInputError(f"memory has {memory.n_samples} samples, the reference "
                            f"{reference.n_samples}")
    if not np.isclose(memory.sample_period, reference.sample_period, rtol=1e-9, atol=0.0):
        raise ILCInputError(f"memory sample period {memory.sample_period} s differs from the "
                            f"reference's {reference.sample_period} s")
    if memory.injection != loop.injection:
        raise ILCInputError(f"memory is injected as {memory.injection!r}, this loop takes "
                            f"{loop.injection!r}")
    return memory.values


def simulate_trial_record(loop, reference: Reference, memory: Optional[Memory] = None, *,
                          seed=None, trial_index: Optional[int] = None) -> TrialRecord:
    """Run one trial; returns the TrialData plus the full state history."""
    feedforward = _check_inputs(loop, reference, memory)
    rng = np.random.default_rng(seed)
    # the loop's noise (NoiseSpec.for_trial): drawn from (noise.seed, trial_index), not from seed
    trial_noise = trial_noise_for(getattr(loop, "noise", None), trial_index, loop.joint_names)
    extra = {} if trial_noise is None else {"trial_noise": trial_noise}
    run = loop._run(reference, np.array(feedforward, dtype=float), rng, **extra)
    if trial_index is None:
        trial_index = memory.trial_index if memory is not None else 1
    trial = TrialData(
        joint_names=reference.joint_names, sample_period=reference.sample_period,
        reference=reference.position, position=run.position, feedforward=run.applied,
        feedback_effort=run.feedback, velocity=run.velocity, reference_velocity=reference.velocity,
        reference_acceleration=reference.acceleration, acceleration=run.acceleration,
        command=run.command, trial_index=int(trial_index), injection=loop.injection)
    return TrialRecord(trial, run.states, run.saturated)


def simulate_trial(loop, reference: Reference, memory: Optional[Memory] = None, *,
                   seed=None, trial_index: Optional[int] = None) -> TrialData:
    """Run one trial from the repositioned initial state and return what was recorded.

    ``memory`` None plays zeros. ``seed`` seeds the loop's older random effects (Kavli's
    resolver noise, the reset jitter), so a trial is reproducible; a loop's ``noise`` (NoiseSpec)
    draws trial ``trial_index``'s realisation (None: 0) from its own seed.
    """
    return simulate_trial_record(loop, reference, memory, seed=seed, trial_index=trial_index).trial
