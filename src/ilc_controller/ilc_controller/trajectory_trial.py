"""The trial sequence of a position-controlled arm driven through an external
joint_trajectory_controller (JTC), without ROS; the node (trajectory_trials_node.py) only wires
ROS to it. No rclpy here.

Phases: IDLE -> FETCHING (the learner asked for mu_k, GetNextMemory) -> RESETTING (reset.mode
service: the simulator's ~/reset) | MOVING (trajectory: a move to the reference's start sent to
the JTC, then held until settled) -> STARTING (the next joint state fixes the start: its stamp +
trajectory.start_lead, on the robot's clock) -> RUNNING (q_d + mu sent as ONE JointTrajectory
stamped to start then, its first point trajectory.settle_time later: the arm settles at
q_d(0) + mu(0) first; joint_states recorded until the reference's last sample) -> WRITING (the
recording, resampled onto the grid, handed to the bag writer) -> IDLE (announced on
trial_finished). Aborted with the reason, and the bag written as ``_aborted``, on: no
joint_states for watchdog.state_timeout (wall time) while the trial is under way, a state that
is not finite or lacks a tracked joint, a reset that fails or is silent, a move that does not
settle, a learner silent under learner.fallback wait, the operator, the shutdown. An abort while
the JTC runs one of ours sends it an empty trajectory (JTC: stop and hold where it is).

Side effects go through the port (:class:`TrajectoryPort`); time is the ``clock`` passed in.
"""

from __future__ import annotations

import dataclasses
import enum
import time
from typing import TYPE_CHECKING, Callable, Optional, Protocol, Sequence

import numpy as np

from ilc_core.trial_bag import (JOINT_TRAJECTORY, OUTCOME_ABORTED, OUTCOME_COMPLETE, BagMessage,
                                TrialRecording)
from ilc_formats.stamps import NANOSECONDS

from .bag_writer import BagJob, BagWriter, WrittenBag
from .feedforward import PLAYED, MemoryChoice, choose_memory, describe, zero_memory
from .trajectory_points import (PlannedTrajectory, StateLog, TrialAborted, move_trajectory,
                                picked, resample, settled, trial_trajectory)
from .trial_port import Severity

if TYPE_CHECKING:
    from .trajectory_parameters import TrajectoryRunnerConfig


class TrajectoryPhase(enum.Enum):
    IDLE = "idle"
    FETCHING = "fetching the memory"
    RESETTING = "resetting"
    MOVING = "moving to the start"
    STARTING = "waiting for the start"
    RUNNING = "running"
    WRITING = "writing its bag"


MAX_STATES_DURING_RESET = 10000
UNDER_WAY = (TrajectoryPhase.FETCHING, TrajectoryPhase.RESETTING, TrajectoryPhase.MOVING,
             TrajectoryPhase.STARTING, TrajectoryPhase.RUNNING)
WATCHED = (TrajectoryPhase.MOVING, TrajectoryPhase.STARTING, TrajectoryPhase.RUNNING)


class TrajectoryPort(Protocol):
    """What the runner asks of the node."""

    def request_memory(self, trial_index: int, joint_names: Sequence[str],
                       timeout: float) -> None:
        """Ask the learner (GetNextMemory); answered with learner_answered / learner_silent."""

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float],
                      timeout: float) -> None:
        """Call the reset service; answered with reset_done / reset_failed / reset_silent."""

    def cancel_request(self) -> None:
        """A late answer to the pending request is ignored."""

    def send_trajectory(self, trajectory: PlannedTrajectory) -> bytes:
        """Publish it to the JTC; returns the serialized (CDR) JointTrajectory as sent."""

    def stop_trajectory(self) -> None:
        """Publish an empty JointTrajectory (JTC: stop and hold)."""

    def publish_trial_finished(self, recording: TrialRecording, path) -> None:
        """Announce the trial on trial_finished."""

    def log(self, severity: Severity, text: str) -> None:
        """One log line."""


class TrajectoryTrials:
    """The trial sequence (see the module's docstring)."""

    def __init__(self, config: "TrajectoryRunnerConfig", port: TrajectoryPort,
                 bag_writer: BagWriter, node_name: str,
                 clock: Callable[[], float] = time.monotonic):
        self.config, self._port, self._bag_writer = config, port, bag_writer
        self._node_name, self._clock = node_name, clock
        s = config.settings
        self.phase = TrajectoryPhase.IDLE
        self.next_trial_index = s.first_index
        self.trials_to_run = s.trial_count
        self.finished_count = 0
        self._auto_start_at = clock() + s.start_delay if s.trial_count else None
        self._held = None
        self._last_state_at: Optional[float] = None
        self._reset_trial()

    def _reset_trial(self) -> None:
        self._index = 0
        self._choice: Optional[MemoryChoice] = None
        self._fallback = "none"
        self._after_ns: Optional[int] = None     # STARTING: the reset state's stamp awaited
        self._starting_since = 0.0
        self._during_reset: list = []            # RESETTING: the stamps of the states meanwhile
        self._move_since_ns: Optional[int] = None
        self._sent: Optional[PlannedTrajectory] = None
        self._sent_cdr: Optional[bytes] = None
        self._log = StateLog(self.settings.joints)
        self._jtc_busy = False

    @property
    def settings(self):
        return self.config.settings

    @property
    def reference(self):
        return self.config.reference

    @property
    def sent(self) -> Optional[PlannedTrajectory]:
        """The trial trajectory sent last."""
        return self._sent

    # ------------------------------------------------------------------ IDLE -> FETCHING
    def start_trial(self) -> str:
        if self.phase is not TrajectoryPhase.IDLE:
            raise RuntimeError(f"trial {self.next_trial_index} is {self.phase.value}")
        self._reset_trial()
        s, k = self.settings, self.next_trial_index
        self._index = k
        self.phase = TrajectoryPhase.FETCHING
        self._port.request_memory(k, list(s.joints), s.learner_timeout)
        return f"trial {k}: asking {s.learner_service} for its memory"

    def learner_answered(self, success: bool, message, text: str) -> None:
        self._expect(TrajectoryPhase.FETCHING)
        self._memory_chosen(message if success else None, "" if success else
                            (text or "the learner has no memory yet"), "")

    def learner_silent(self, service: str) -> None:
        self._expect(TrajectoryPhase.FETCHING)
        s = self.settings
        problem = f"learner {service} did not answer within {s.learner_timeout:g} s"
        self._fallback = str(s.learner_fallback)
        if s.learner_fallback == "wait":
            self._abort(f"{problem} (learner.fallback wait)")
            return
        self._memory_chosen(None, problem, str(s.learner_fallback))

    def _memory_chosen(self, message, problem: str, fallback: str) -> None:
        s, reference = self.settings, self.reference
        self._choice = choose_memory(self._index, s.joints, s.sample_period,
                                     reference.n_samples, s.injection, service_message=message,
                                     service_problem=problem, fallback=fallback, held=self._held)
        severity = Severity.INFO if self._choice.status == PLAYED else Severity.WARNING
        self._port.log(severity, f"trial {self._index}: {describe(self._choice)}")
        if self._choice.status == PLAYED:
            self._held = self._choice.memory
        self._reset()

    # ------------------------------------------------------------------ -> RESETTING | MOVING
    def _reset(self) -> None:
        s, start = self.settings, self.reference.position[0]
        self._last_state_at = self._clock()
        if s.reset_mode == "service":
            self.phase = TrajectoryPhase.RESETTING
            self._port.request_reset(list(s.joints), [float(v) for v in start], s.reset_timeout)
        elif s.reset_mode == "trajectory":
            self.phase = TrajectoryPhase.MOVING
            self._move_since_ns = None  # the move is sent on the next state
        else:
            self._await_start(None)

    def reset_done(self, stamp_ns: int) -> None:
        """The reset succeeded; its state is stamped ``stamp_ns`` (the simulator's clock restarts:
        the states before it on the topic are from before the reset)."""
        self._expect(TrajectoryPhase.RESETTING)
        seen, self._during_reset = self._during_reset, []
        # its copy on the topic came before the answer: the states after it are the reset arm's
        self._await_start(None if stamp_ns in seen else stamp_ns)

    def reset_failed(self, message: str) -> None:
        self._expect(TrajectoryPhase.RESETTING)
        self._abort(f"reset failed: {message}")

    def reset_silent(self, service: str) -> None:
        self._expect(TrajectoryPhase.RESETTING)
        self._abort(f"reset service {service} did not answer within "
                    f"{self.settings.reset_timeout:g} s")

    def _await_start(self, after_ns: Optional[int]) -> None:
        self.phase = TrajectoryPhase.STARTING
        self._after_ns = after_ns
        self._last_state_at = self._starting_since = self._clock()

    # ------------------------------------------------------------------ per joint state
    def on_state(self, stamp_ns: int, names: Sequence[str], positions: Sequence[float],
                 velocities: Sequence[float]) -> None:
        """One joint_states message (stamp: the robot's time)."""
        phase = self.phase
        if phase is TrajectoryPhase.RESETTING:
            # A robot stepping on its own clock publishes the reset's state, and goes on, while the
            # answer travels: the stamps seen meanwhile say whether its copy came already.
            if len(self._during_reset) < MAX_STATES_DURING_RESET:
                self._during_reset.append(int(stamp_ns))
            return
        if phase not in WATCHED:
            return
        self._last_state_at = self._clock()
        try:
            if phase is TrajectoryPhase.MOVING:
                self._moving(stamp_ns, names, positions, velocities)
            elif phase is TrajectoryPhase.STARTING:
                self._starting(stamp_ns, names, positions, velocities)
            else:
                self._running(stamp_ns, names, positions, velocities)
        except TrialAborted as error:
            self._abort(str(error))

    def _moving(self, stamp_ns, names, positions, velocities) -> None:
        s = self.settings
        self._log.add(stamp_ns, names, positions, velocities)
        if self._move_since_ns is None:
            self._move_since_ns = stamp_ns
            self._port.send_trajectory(move_trajectory(s.joints, self.reference.position[0],
                                                       s.move_duration))
            self._jtc_busy = True
            self._port.log(Severity.INFO, f"trial {self._index}: moving to the start in "
                           f"{s.move_duration:g} s")
            return
        since_ns = self._move_since_ns + int(s.move_duration * NANOSECONDS)
        if settled(self._log, self.reference.position[0], since_ns, s.settle_time,
                   s.reset_tolerance):
            self._port.log(Severity.INFO, f"trial {self._index}: at the start, settled within "
                           f"{s.reset_tolerance:g} rad for {s.settle_time:g} s")
            self._jtc_busy = False
            self._log = StateLog(s.joints)
            self._await_start(None)  # the next state starts it
            return
        limit = s.move_duration + s.settle_time + s.reset_timeout
        if stamp_ns - self._move_since_ns > limit * NANOSECONDS:
            last = self._log.positions[-1] - self.reference.position[0]
            raise TrialAborted(f"the move to the start did not settle within {limit:g} s of "
                               f"robot time (|q - q_d(0)| = {np.abs(last).round(5).tolist()} "
                               f"rad, reset.tolerance {s.reset_tolerance:g})")

    def _starting(self, stamp_ns, names, positions, velocities) -> None:
        picked(self.settings.joints, names, positions, velocities)  # checked before anything
        if self._after_ns is not None:
            # The reset's own state comes on the topic too; what came before it is from before the
            # reset, whatever its stamp (the simulator's clock restarts): from that copy on.
            if stamp_ns == self._after_ns:
                self._after_ns = None
            return
        s, reference = self.settings, self.reference
        memory = self._choice.memory
        start_ns = stamp_ns + int(round(s.start_lead * NANOSECONDS))
        slope = np.gradient(memory.values, s.sample_period, axis=0)[[0, -1]]
        planned = trial_trajectory(s.joints, s.sample_period, reference.position + memory.values,
                                   s.point_period, reference.velocity[[0, -1]] + slope,
                                   s.settle_before).starting_at(start_ns)
        self._log = StateLog(s.joints)
        self._log.add(stamp_ns, names, positions, velocities)
        self.phase = TrajectoryPhase.RUNNING
        self._sent = planned
        self._sent_cdr = self._port.send_trajectory(planned)
        self._jtc_busy = True
        self._port.log(Severity.INFO, f"trial {self._index}: {len(planned.times)} points sent, "
                       f"stamped {start_ns / NANOSECONDS:.4f} s (robot time), sample 0 at "
                       f"{planned.trial_start_ns / NANOSECONDS:.4f} s")

    def _running(self, stamp_ns, names, positions, velocities) -> None:
        self._log.add(stamp_ns, names, positions, velocities)
        end_ns = self._sent.start_ns + int(round(self._sent.duration * NANOSECONDS))  # last point
        if stamp_ns >= end_ns:
            self._jtc_busy = False  # it holds the last point by itself
            self._finish(OUTCOME_COMPLETE, "")

    # ------------------------------------------------------------------ the timer
    def tick(self) -> None:
        """Every few ms (the node's steady timer): the written bags announced, the watchdog, the
        first automatic trial after trial.start_delay."""
        for written in self._bag_writer.collect():
            self._announce(written)
        if self.phase in WATCHED and self._last_state_at is not None:
            silent = self._clock() - self._last_state_at
            if silent > self.settings.state_timeout:
                self._abort(f"no joint_states for {silent:.2f} s (watchdog.state_timeout "
                            f"{self.settings.state_timeout:g} s) while {self.phase.value}")
        waited = self._clock() - self._starting_since
        if self.phase is TrajectoryPhase.STARTING and self._after_ns is not None and \
                waited > self.settings.reset_timeout:
            self._abort(f"the reset's state (stamp {self._after_ns} ns) did not come on "
                        f"joint_states within {self.settings.reset_timeout:g} s")
        if self._auto_start_at is not None and self._clock() >= self._auto_start_at:
            self._auto_start_at = None
            self.start_trial()

    # ------------------------------------------------------------------ aborts
    def abort_by_operator(self) -> str:
        if self.phase not in UNDER_WAY:
            raise RuntimeError("no trial is running")
        k = self._index
        self._abort("aborted by the operator (~/abort_trial)")
        return f"trial {k} aborted"

    def shutdown(self) -> None:
        self._auto_start_at, self.trials_to_run = None, 0
        if self.phase in UNDER_WAY:
            self._abort(f"the node was shut down while {self.phase.value}")
        self._bag_writer.close()
        for written in self._bag_writer.collect():
            self._announce(written)

    def _abort(self, reason: str) -> None:
        stop = self._jtc_busy
        self._port.log(Severity.ERROR, f"trial {self._index} aborted: {reason}"
                       + ("; the JTC is sent an empty trajectory (stop and hold)" if stop else ""))
        if stop:
            self._port.stop_trajectory()
            self._jtc_busy = False
        self.trials_to_run = 0  # an aborted trial stops the automatic sequence: someone looks
        self._finish(OUTCOME_ABORTED, reason)

    # ------------------------------------------------------------------ -> WRITING -> IDLE
    def _finish(self, outcome: str, reason: str) -> None:
        self._port.cancel_request()
        recording = self.recording(outcome, reason)
        self.phase = TrajectoryPhase.WRITING
        s = self.settings
        self._bag_writer.submit(BagJob(recording, s.directory, s.storage))

    def recording(self, outcome: str, reason: str) -> TrialRecording:
        """What the trial recorded, on the reference's grid from the trajectory's start."""
        s, reference, k = self.settings, self.reference, self._index
        n, joints = reference.n_samples, len(s.joints)
        choice = self._choice or zero_memory(s.joints, s.sample_period, n, s.injection, k,
                                             "none", reason)
        position, velocity = np.zeros((n, joints)), np.zeros((n, joints))
        stamps = np.zeros(n, dtype=np.int64)
        count, extra, velocity_source = 0, [], ""
        if self._sent is not None:
            states = resample(self._log, self._sent.trial_start_ns, s.sample_period, n)
            count, velocity_source = states.count, states.velocity_source
            position[:count], velocity[:count] = states.position, states.velocity
            stamps[:count] = states.stamps_ns
            extra = [BagMessage(f"/{s.trajectory_topic.lstrip('/')}", JOINT_TRAJECTORY,
                                self._sent.start_ns, self._sent_cdr)]
        if outcome == OUTCOME_COMPLETE and count < n:
            outcome, reason = OUTCOME_ABORTED, f"joint_states cover {count} of {n} samples"
        custom = {"ilc.controller": "joint_trajectory_controller", "ilc.node": self._node_name,
                  "ilc.reference": reference.description or "",
                  "ilc.learner_fallback": self._fallback,
                  "ilc.trajectory_topic": s.trajectory_topic,
                  "ilc.point_period": repr(float(s.point_period))}
        if velocity_source:
            custom["ilc.velocity_source"] = velocity_source
        return TrialRecording(
            trial_index=k, joint_names=tuple(s.joints), actuated_joint_names=tuple(s.joints),
            sample_period=s.sample_period, n_samples=n, stamps_ns=stamps,
            reference_position=reference.position, reference_velocity=reference.velocity,
            position=position, velocity=velocity, feedback_effort=None,
            feedforward=choice.memory.values, command=None, memory=choice.memory,
            injection=s.injection, n_recorded=count, outcome=outcome, abort_reason=reason,
            memory_status=choice.status, memory_reason=choice.reason,
            extra_custom_data=custom, extra_messages=extra)

    def _announce(self, written: WrittenBag) -> None:
        recording = written.job.recording
        if written.failure is not None:
            self._port.log(Severity.ERROR, f"trial {recording.trial_index}: {written.failure}")
            recording = _not_written(recording, str(written.failure))
            self.trials_to_run = 0
        self._port.publish_trial_finished(recording, written.path)
        self.finished_count += 1
        why = f": {recording.abort_reason}" if recording.abort_reason else ""
        self._port.log(Severity.INFO, f"trial {recording.trial_index} {recording.outcome}{why} "
                       f"({recording.n_recorded} of {recording.n_samples} samples) -> "
                       f"{written.path}")
        self.phase = TrajectoryPhase.IDLE
        self.next_trial_index = recording.trial_index + 1
        if self.trials_to_run:
            self.trials_to_run -= 1
            if self.trials_to_run:
                self.start_trial()

    def _expect(self, phase: TrajectoryPhase) -> None:
        if self.phase is not phase:
            raise RuntimeError(f"expected {phase.name}, the trial is {self.phase.name}")


def _not_written(recording: TrialRecording, reason: str) -> TrialRecording:
    joined = reason if recording.outcome == OUTCOME_COMPLETE else \
        f"{recording.abort_reason}; {reason}"
    return dataclasses.replace(recording, outcome=OUTCOME_ABORTED, abort_reason=joined)
