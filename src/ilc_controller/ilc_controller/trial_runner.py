"""The controller's trial sequence without ROS, from ``~/run_trial`` to the announcement of the
trial's bag; the node only wires ROS to it (controller_node.py). No rclpy here.

The phases (trial_phases.py checks every transition): IDLE -> FETCHING (the learner asked) ->
HANDING_OVER (the memory chosen, feedforward.py, and published; the hold stops and the trial waits
for the last command sent to be answered) -> RESETTING (reset.mode service) | MOVING (move) ->
RUNNING (at once for none) -> WRITING (the recording handed to the bag writer) -> IDLE (the bag
written, or announced aborted saying why not). A trial under way ends in WRITING on an abort: the
watchdog, the operator, the shutdown, the reset failed or silent, the learner silent under
learner.fallback wait (hold: the memory played last; zero: zeros; a memory on the topic for the
trial plays anyway). States received while the reset is answered are kept: those after the
reset's own state are the next samples. A start asked for while a bag is written starts once it
is announced; an abort, or a bag not written, stops the ``trial.count`` sequence. Side effects go
through the port (trial_port.py); time is the ``clock`` passed in (monotonic seconds).
The states come as messages from joint_states (``on_state``; the reset's in its answer,
``reset_done``) or, over the direct hardware port, as readings (``on_reading``,
``reset_done_directly``: direct_drive.py), recorded then as arrays (state_samples.py).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Callable, Dict, Optional

import numpy as np

from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE, TrialRecording
from ilc_formats.joint_state_cdr import JointStateReader
from ilc_formats.stamps import split_nanoseconds

from .bag_writer import BagJob, BagWriter, WrittenBag
from .bags import BagNotWritten
from .between_trials import BetweenTrials, BetweenTrialsMode
from .excitation_settings import describe as describe_excitation, excitation_of_trial
from .feedforward import PLAYED, REFUSED, choose_memory, describe
from .hardware_port import JointReading, StateLog
from .state_samples import StateSample, sample_of_message, sample_of_reading, with_logged_states
from .trial_loop import Phase, SilenceWatchdog, TrialAborted, TrialLoop, repositioning_loop
from .trial_phases import (COMMANDING, UNDER_WAY, PhaseMachine, TrialInProgress, announcement,
                           not_recorded, said)
from .trial_port import Answer, Severity, TrialPort

if TYPE_CHECKING:  # settings.py imports the node's parameter table, with rclpy
    from .settings import Controller

MAX_STATES_DURING_RESET = 1000


class TrialRunner:
    """The trial sequence of a controller (see the module's docstring).

    Parameters
    ----------
    controller : the settings, law and reference in force at start-up.
    port : the side effects (the node).
    bag_writer : writes the recordings handed over; collected on :meth:`tick` (the EventsExecutor
        the node may be composed on has no guard conditions to wake it otherwise).
    node_name : recorded in the bags' custom data ``ilc.node``.
    clock : monotonic seconds (the watchdog, the hold's pace and hand-over, the start delay).
    """

    def __init__(self, controller: Controller, port: TrialPort, bag_writer: BagWriter,
                 node_name: str, clock: Callable[[], float] = time.monotonic):
        self.controller = controller
        self._port = port
        self._bag_writer = bag_writer
        self._node_name = node_name
        self._clock = clock
        s = controller.settings
        self._reader = JointStateReader()
        self._between = BetweenTrials(BetweenTrialsMode(s.between_trials), s.sample_period,
                                      s.state_timeout, clock)
        self._watchdog = SilenceWatchdog(s.state_timeout, clock)
        self._machine = PhaseMachine(Phase.IDLE)
        self.next_trial_index = s.first_index
        self.trials_to_run = s.trial_count
        self.finished_count = 0
        self.last_timing: Dict[str, float] = {}
        self.topic_memory = None              # the last FeedforwardMemory on the topic
        self._trial: Optional[TrialInProgress] = None
        self._held = None                     # the memory played last (learner.fallback hold)
        self._latest_state: Optional[StateSample] = None  # the last state outside a trial
        self._state_log: Optional[StateLog] = None  # a direct port's states of the trial
        self._start_requested = False         # a start asked for while the bag is written
        self._auto_start_at = clock() + s.start_delay if s.trial_count else None

    @property
    def settings(self):
        return self.controller.settings

    @property
    def law(self):
        return self.controller.law

    @property
    def reference(self):
        return self.controller.reference

    @property
    def loop(self) -> Optional[TrialLoop]:
        """The trial's loop while it runs (the repositioning move's while it moves), else None."""
        return self._trial.loop if self._trial is not None else None

    @property
    def phase(self) -> Phase:
        return self._machine.phase

    def _enter(self, phase: Phase) -> None:
        self._machine.enter(phase)

    def _expect(self, phase: Phase, event: str) -> TrialInProgress:
        self._machine.expect(phase, event)
        return self._trial

    # ------------------------------------------------------------------ IDLE -> FETCHING
    def start_trial(self) -> str:
        """Begin the next trial; returns what happens, or raises RuntimeError if one is under
        way. While the last trial's bag is written, the next starts once it is announced."""
        if self.phase is Phase.WRITING:
            self._start_requested = True
            k = self.next_trial_index
            return f"trial {k + 1}: starts once the bag of trial {k} is written"
        if self.phase is not Phase.IDLE:
            raise RuntimeError(f"trial {self.next_trial_index} is {said(self.phase)}")
        k = self.next_trial_index
        self.controller = self._port.controller_for_trial(k)
        self._enter(Phase.FETCHING)
        self._trial = TrialInProgress(k)
        s = self.settings
        self._port.request_memory(k, list(s.joints), s.learner_timeout)
        return f"trial {k}: fetching memory"

    # ------------------------------------------------------------------ FETCHING -> HANDING_OVER
    def learner_answered(self, success: bool, memory, message: str) -> None:
        """The learner's answer: its FeedforwardMemory if ``success``, else why it has none."""
        self._expect(Phase.FETCHING, "a learner answer")
        if success:
            self._memory_chosen(memory, "")
        else:
            self._memory_chosen(None, f"learner has no memory: {message}")

    def learner_silent(self, service: str) -> None:
        """The learner ``service`` did not answer in learner.timeout: learner.fallback decides."""
        trial = self._expect(Phase.FETCHING, "a silent learner")
        s, k = self.settings, trial.index
        problem = f"learner service {service} did not answer within {s.learner_timeout:g} s"
        topic = self.topic_memory
        topic_plays = topic is not None and topic.trial_index in (0, k)
        if s.learner_fallback == "wait" and not topic_plays:
            trial.fallback = "wait"
            self._abort(f"{problem} (learner.fallback wait): not played without its memory")
            return
        fallback = "" if s.learner_fallback == "wait" else str(s.learner_fallback)
        self._memory_chosen(None, problem, fallback)

    def topic_memory_received(self, message) -> None:
        """A FeedforwardMemory pushed on the topic (played when the service gives none)."""
        self.topic_memory = message

    def _memory_chosen(self, message, problem: str, fallback: str = "") -> None:
        s, trial = self.settings, self._trial
        k = trial.index
        choice = choose_memory(k, s.joints, s.sample_period, self.reference.n_samples, s.injection,
                               service_message=message, service_problem=problem,
                               topic_message=self.topic_memory, fallback=fallback, held=self._held)
        line = f"trial {k}: {describe(choice)}"
        if choice.status == PLAYED:
            self._port.log(Severity.INFO, line)
        elif choice.status == REFUSED:
            self._port.log(Severity.ERROR, line)
        else:
            self._port.log(Severity.WARNING, line)
        trial.choice = choice
        trial.fallback = choice.fallback or "none"
        self._held = choice.memory if choice.status == PLAYED else None
        trial.memory_stamp_ns = self._port.ros_time_ns()
        self._port.publish_memory_played(choice.memory, trial.memory_stamp_ns)
        # the trial takes the robot from the hold once the last command sent is answered
        self._between.stop()
        self._enter(Phase.HANDING_OVER)
        self._reset_when_handed_over()

    # ------------------------------------------------------------------ HANDING_OVER -> reset
    def _reset_when_handed_over(self) -> None:
        if self.phase is Phase.HANDING_OVER and self._between.handed_over():
            self._reset_now()

    def _reset_now(self) -> None:
        s, trial, start = self.settings, self._trial, self.reference.position[0]
        latest = self._latest_state
        self._latest_state = None
        if s.reset_mode == "service":
            self._enter(Phase.RESETTING)
            trial.during_reset = []
            self._port.request_reset(list(s.joints), [float(v) for v in start], s.reset_timeout)
        elif s.reset_mode == "move":
            self._enter(Phase.MOVING)
            trial.reset_stamp_ns = None
            self._watchdog.feed()
            if latest is not None:  # from where the arm is (a lockstep robot waits for a command)
                self._on_sample(latest)
        else:
            self._begin_running(None, latest)

    # ------------------------------------------------------------------ RESETTING -> RUNNING
    def reset_done(self, stamp_ns: int, state: bytes) -> None:
        """The reset succeeded; its ``state`` (a serialized JointState stamped ``stamp_ns``) is
        sample 0."""
        trial = self._expect(Phase.RESETTING, "a reset answer")
        # The same stamp on joint_states may also be a state from before the reset (the simulator
        # republishes its waiting state when a subscriber matches): from the service's copy on.
        self._begin_running(stamp_ns, sample_of_message(self._reader, state))
        # A robot that steps on its own clock (the simulator in realtime) went on while the answer
        # travelled: the states after the reset's copy are the trial's next samples.
        received = trial.during_reset
        trial.during_reset = []
        for sample in received:
            if self.phase is not Phase.RUNNING:
                break
            self._on_sample(sample)

    def reset_done_directly(self, state: JointReading) -> None:
        """The direct hardware port reset the robot; its ``state`` is sample 0. No copy of it
        follows on a topic, and nothing stepped meanwhile."""
        self._expect(Phase.RESETTING, "a reset answer")
        self._begin_running(None, sample_of_reading(state))

    def reset_failed(self, message: str) -> None:
        self._expect(Phase.RESETTING, "a reset failure")
        self._abort(f"reset failed: {message}")

    def reset_silent(self, service: str) -> None:
        self._expect(Phase.RESETTING, "a silent reset service")
        timeout = self.settings.reset_timeout
        self._abort(f"reset service {service} did not answer within {timeout:g} s")

    def _begin_running(self, reset_stamp_ns: Optional[int],
                       first_state: Optional[StateSample] = None) -> None:
        s, trial = self.settings, self._trial
        k = trial.index
        excitation = excitation_of_trial(s.excitation, k)
        if excitation is not None:
            described = describe_excitation(excitation, s.injection)
            self._port.log(Severity.INFO, f"trial {k}: {described}")
        trial.loop = TrialLoop(self.law, self.reference, trial.choice, k, s.max_position_error,
                               excitation=excitation)
        self._enter(Phase.RUNNING)
        trial.reset_stamp_ns = None
        trial.running_since = self._clock()
        self._watchdog.feed()
        self._latest_state = None
        self._state_log = None
        if first_state is not None:
            self._on_sample(first_state)
        trial.reset_stamp_ns = reset_stamp_ns  # from now on, wait for the topic's copy of it

    # ------------------------------------------------------------------ per joint state
    def on_state(self, data: bytes) -> None:
        """A serialized sensor_msgs/JointState from joint_states (hardware.port topics)."""
        self._on_sample(sample_of_message(self._reader, data))

    def on_reading(self, reading: JointReading) -> None:
        """A state read from the direct hardware port (hardware.port direct: direct_drive.py)."""
        self._on_sample(sample_of_reading(reading))

    def _on_sample(self, sample: StateSample) -> None:
        stamp_ns = sample.stamp_ns
        phase, trial = self.phase, self._trial
        if phase is Phase.MOVING:
            self._watchdog.feed()
            if trial.loop is None:
                s = self.settings
                trial.loop = repositioning_loop(self.law, self.reference, sample.names,
                                                sample.positions, s.move_duration,
                                                s.settle_time)
            try:
                self._step(sample, record=False)
            except TrialAborted as error:  # a missed state or a bad value during the move
                self._abort(str(error), release=error.release)
                return
            if trial.loop.finished:
                trial.loop = None
                self._begin_running(None)
            return
        if phase is not Phase.RUNNING:
            self._latest_state = sample
            if phase is Phase.RESETTING and len(trial.during_reset) < MAX_STATES_DURING_RESET:
                trial.during_reset.append(sample)
            command = self._between.answer(stamp_ns, sample.names, sample.positions,
                                           sample.velocities)
            if command is not None:
                self._port.publish_command(sample.stamp, command)
            self._reset_when_handed_over()
            return
        if trial.reset_stamp_ns is not None:
            # The simulator publishes the reset state (stamp = the reset's) before it answers: what
            # came before that copy on the topic is from before the reset, whatever its stamp (the
            # clock restarts).
            if stamp_ns != trial.reset_stamp_ns:
                return
            trial.reset_stamp_ns = None
        self._watchdog.feed()
        try:
            self._step(sample, record=True)
        except TrialAborted as error:
            self._abort(str(error), release=error.release)
            return
        if trial.loop.finished:
            self._finish(OUTCOME_COMPLETE, "")

    def _step(self, sample: StateSample, record: bool) -> None:
        loop = self._trial.loop
        n = loop.count
        try:
            command = loop.step(sample.stamp_ns, sample.names, sample.positions,
                                sample.velocities, sample.raw if record else None)
        finally:
            if record and sample.reading is not None and loop.count > n:
                self._log_state(loop, sample.reading)  # recorded, even when it then aborts
        if command is None:
            return
        self._port.publish_command(sample.stamp, command)
        self._between.commanded(sample.stamp_ns)
        if record and self.settings.publish_signals:
            self._port.publish_signals(loop, n, sample.stamp)

    def _log_state(self, loop: TrialLoop, reading: JointReading) -> None:
        if self._state_log is None:
            self._state_log = StateLog(loop.n_samples, reading)
        self._state_log.append(reading)

    # ------------------------------------------------------------------ the timer
    def tick(self) -> None:
        """Every TICK_SEC (the node's steady timer): the bags written are announced, the watchdog
        looks, a robot gone silent during the hand-over is taken over anyway, the first automatic
        trial starts after trial.start_delay."""
        self.announce_written_bags()
        if self.phase in COMMANDING:
            expired = self._watchdog.expired()
            if expired:
                self._abort(expired, release=True)
        self._reset_when_handed_over()  # (the robot went silent: not answered within the timeout)
        if self._auto_start_at is not None and self._clock() >= self._auto_start_at:
            self._auto_start_at = None
            self.start_trial()

    # ------------------------------------------------------------------ aborts
    def abort_by_operator(self) -> Answer:
        """~/abort_trial."""
        if self.phase not in UNDER_WAY:
            return Answer(False, "no trial is running")
        k = self._trial.index
        self._abort("aborted by the operator (~/abort_trial)")
        return Answer(True, f"trial {k} aborted")

    def shutdown(self) -> None:
        """SIGINT, SIGTERM: a trial under way is aborted, what it recorded is written as its
        ``_aborted`` bag, and every bag handed to the writer is written and announced."""
        self._auto_start_at = None
        self.trials_to_run = 0
        self._start_requested = False
        if self.phase in UNDER_WAY:
            # release: nothing holds the arm once the node is gone (one zero command, as before)
            self._abort(f"the node was shut down while the trial was {said(self.phase)}",
                        release=True)
        self._bag_writer.close()     # joined: the writes under way end
        self.announce_written_bags()  # the executor no longer spins: from the caller's thread

    def _abort(self, reason: str, release: bool = False) -> None:
        """End the trial as aborted. ``release``: the feedback cannot be trusted (the watchdog),
        so the arm gets one zero command and is not held after it (between_trials.py)."""
        loop = self._trial.loop
        commanding = self.phase in COMMANDING and loop is not None
        zero = commanding and (release or self._between.mode is not BetweenTrialsMode.HOLD)
        then = "; commanding zero effort" if zero else \
            "; holding the arm where it stopped" if commanding else ""
        self._port.log(Severity.ERROR, f"trial {self._trial.index} aborted: {reason}{then}")
        if zero:
            last = int(loop.stamps_ns[max(loop.count - 1, 0)])
            zeros = np.zeros(len(self.settings.actuated_joints))
            self._port.publish_command(split_nanoseconds(last), zeros)
            self._between.commanded(last)
        self.trials_to_run = 0  # an aborted trial stops the automatic sequence: someone looks
        self._finish(OUTCOME_ABORTED, reason, release)

    # ------------------------------------------------------------------ -> WRITING
    def _finish(self, outcome: str, reason: str, release: bool = False) -> None:
        """Hold the arm, hand the recording to the bag writer; the trial is announced once it is
        written."""
        s, trial = self.settings, self._trial
        self._port.cancel_request()
        self._hold_after_trial(outcome, release)
        recording = trial.hand_over(self.controller, self.phase is Phase.RUNNING, outcome, reason,
                                    self._node_name)
        recording = with_logged_states(recording, self._state_log)  # (hardware_port.py)
        self._state_log = None
        since = trial.running_since
        loop_wall = self._clock() - since if since is not None else 0.0
        self._enter(Phase.WRITING)
        self._trial = None
        self._bag_writer.submit(BagJob(recording, s.directory, s.storage, loop_wall))

    def _hold_after_trial(self, outcome: str, release: bool) -> None:
        phase, loop, law = self.phase, self._trial.loop, self.law
        if release:
            self._between.release()
        elif phase is Phase.RUNNING and outcome == OUTCOME_COMPLETE:
            self._between.hold(law, self.reference.position[-1])
        elif phase in COMMANDING and loop is not None:
            self._between.hold(law, loop.last_position)  # None: where the arm is at the next state
        elif phase is Phase.RESETTING:
            self._between.hold(law, None)  # the reset may have moved it, or not: where it is
        else:
            self._between.resume()  # not moved since the hold stopped for the hand-over

    # ------------------------------------------------------------------ WRITING -> IDLE
    def announce_written_bags(self) -> None:
        """Announce each trial whose bag is written (from the executor's thread: the tick)."""
        for written in self._bag_writer.collect():
            self._announce(written)

    def _announce(self, written: WrittenBag) -> None:
        s, recording, path = self.settings, written.job.recording, written.path
        k = recording.trial_index
        if written.failure is not None:  # a full disk must not take the node down, nor pass
            recording = self._not_recorded(recording, written.failure)
        count = recording.n_recorded
        self.last_timing = {"samples": count, "simulated_s": count * s.sample_period,
                            "loop_wall_s": written.job.loop_wall_s,
                            "bag_write_s": written.write_seconds}
        self._port.publish_trial_finished(recording, path)
        self.finished_count += 1
        self._port.log(Severity.INFO, announcement(recording, self.last_timing, written))
        self._enter(Phase.IDLE)
        self.next_trial_index = k + 1
        requested = self._start_requested
        self._start_requested = False
        if self.trials_to_run:
            self.trials_to_run -= 1
            if self.trials_to_run:
                self.start_trial()
                return
        if requested:
            self.start_trial()

    def _not_recorded(self, recording: TrialRecording, error: BagNotWritten) -> TrialRecording:
        """The trial whose bag could not be written, as announced (not_recorded); the automatic
        sequence stops like after an abort."""
        announced, line = not_recorded(recording, error)
        self._port.log(Severity.ERROR, line)
        self.trials_to_run = 0
        return announced
