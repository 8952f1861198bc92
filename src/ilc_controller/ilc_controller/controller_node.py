"""ROS 2 node: the PD controller with a learned feedforward input, and the trial runner.

Topics (names and QoS from ilc_formats.topics)
  joint_states (sub, sensor_msgs/JointState, raw): the robot's state; header.stamp = the robot's time.
  effort_commands (pub, sensor_msgs/JointState): name + effort for the actuated joints.
  feedforward_memory (sub, ilc_msgs/FeedforwardMemory, latched): a memory pushed by the learner; played
      on the trial it names (or on the next one, trial_index 0) when the learner's service gives none.
  ~/reference, ~/feedback_effort, ~/applied_feedforward, ~/tracking_error (pub, sensor_msgs/JointState,
      every step when trial.publish_signals): q_d/qdot_d, u', v_k as applied, q_d - q / qdot_d - qdot.
  ~/memory_played (pub, ilc_msgs/FeedforwardMemory, latched): the memory of each trial (zeros, with the
      reason in its provenance, when there is none or it was refused).
  trial_finished (pub, ilc_msgs/TrialFinished, transient local, depth 10): bag path (absolute) and outcome.
Services
  ~/run_trial (std_srvs/Trigger): run the next trial. ~/abort_trial (std_srvs/Trigger): abort it.
Clients
  reset.service (ilc_msgs/ResetJoints, default sim_bridge/reset), learner.service
  (ilc_msgs/GetNextMemory, default ilc_learner/get_next_memory).

Stamps, one rule. Per-sample messages (effort_commands and the four per-step signals, live and in
the bag) carry the stamp of the joint state they answer: the robot's time (simulation time on the
simulator), so that a recording lines up sample by sample. Every other message the node publishes
(trial_finished, ~/memory_played live and its copy in the bag) carries the node's ROS clock at the
moment it is published, ``self.get_clock().now()``: wall time, or simulation time under
use_sim_time.

A trial: ask the learner for memory v_k (GetNextMemory with the trial index and this node's joint
order, asked again while it is silent), reset the robot, then answer every joint state with a
command until the reference ends, record, write the bag (ilc_core.trial_bag, on the writer's
thread: bag_writer.py) and announce it once written; the next trial starts only after that (the
learner learns from it first). The memory is fetched before the reset so the arm is never left
unattended between the reset and the first command. Between trials the arm is held
(between_trials.mode, between_trials.py: the PD at the reference's last sample, or where an
aborted trial stopped; after a watchdog abort one zero command, then nothing), and the next
trial takes the robot over once the last command sent is answered. When the learner does not
answer within learner.timeout, learner.fallback decides (wait: abort the trial saying so; hold:
replay the last memory played; zero: zeros); the log, the bag's custom_data (ilc.learner_fallback,
ilc.memory_reason) and trial_finished say what was done.
The gains, the effort limit, the error bound and the identification excitation (excitation.*: a
multisine added to the memory on chosen trials, recorded as the bag's ilc.excitation) may be changed
at run time (ros2 param set); a change is checked at once and applied at the next trial start. On
shutdown (SIGINT, SIGTERM) during a trial, what was recorded is written as that trial's
``_aborted`` bag. A bag that cannot be written (a full disk) is removed, and its trial announced
aborted with the reason (never as a trial to learn from); the automatic sequence stops. Parameters:
node_parameters.py (`controller --help` lists them); the logic lives in the rclpy-free modules next
to this one (settings, feedback_law, feedforward, trial_loop, between_trials, bag_writer, service_call).
"""

from __future__ import annotations

import collections
import dataclasses
import functools
import time
import traceback
from typing import Dict, Optional

import numpy as np
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from ilc_msgs.srv import GetNextMemory, ResetJoints
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_core.memory_message import build_memory_message
from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE
from ilc_formats import topics
from ilc_formats.joint_state_cdr import JointStateReader, read_stamp
from ilc_formats.stamps import NANOSECONDS, split_nanoseconds, to_nanoseconds
from ilc_ros.joint_states import EffortCommandEncoder
from ilc_ros.messages import MESSAGE_CLASSES, duration_message
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force, unknown_overrides
from ilc_ros.qos import COMMAND_QOS, STATE_QOS, topic_qos

from .bag_writer import BagJob, BagWriter, WrittenBag
from .bags import BagNotWritten, finished_message, write_bag
from .between_trials import BetweenTrials, BetweenTrialsMode
from .excitation_settings import describe as describe_excitation, excitation_of_trial
from .feedforward import PLAYED, REFUSED, choose_memory, describe, zero_memory
from .node_parameters import NODE_NAME, PARAMETERS
from .runtime_parameters import RuntimeParameters
from .service_call import PendingCall
from .settings import build_controller
from .signals import SignalPublishers
from .trial_loop import Phase, SilenceWatchdog, TrialAborted, TrialLoop, repositioning_loop

TICK_SEC = 0.02  # steady timer: watchdog, service deadlines, bags written
MAX_STATES_DURING_RESET = 1000
FINISHED_HISTORY = 100  # TrialFinished messages kept in ``finished``


class ControllerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, **node_options)
        self._ready = False
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()  # bad parameters: leave nothing half-made on the graph
            raise

    def _set_up(self) -> None:
        self._source = f"node {self.get_fully_qualified_name()}"
        values = declare_table(self, PARAMETERS, on_change=self._on_parameter_change)
        self.ignored_parameters = unknown_overrides(self, PARAMETERS)
        if self.ignored_parameters:
            self.get_logger().warning(f"ignoring parameter(s) that are not {NODE_NAME}'s: {self.ignored_parameters}")
        self._built = build_controller(values, self._source, checked=True)
        show_values_in_force(self, PARAMETERS, self._built.in_force, replace_overrides=True)
        self._runtime = RuntimeParameters(self, self._source)
        s = self.settings
        self._reader = JointStateReader()
        self._command_encoder = EffortCommandEncoder(s.actuated_joints)
        self._command_publisher = self.create_publisher(JointState, topics.EFFORT_COMMANDS.name, COMMAND_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_joint_state, STATE_QOS, raw=True)
        self.create_subscription(FeedforwardMemory, topics.FEEDFORWARD.name, self._on_memory_topic,
                                 topic_qos(topics.FEEDFORWARD))
        self._memory_publisher = self.create_publisher(FeedforwardMemory, topics.MEMORY_PLAYED.name,
                                                       topic_qos(topics.MEMORY_PLAYED))
        self._finished_publisher = self.create_publisher(TrialFinished, topics.TRIAL_FINISHED_TOPIC.name,
                                                         topic_qos(topics.TRIAL_FINISHED_TOPIC))
        self._signals = SignalPublishers(self, s.joints, s.injection) if s.publish_signals else None
        self._between = BetweenTrials(BetweenTrialsMode(s.between_trials), s.sample_period, s.state_timeout)
        self._awaiting_hand_over = False      # the trial waits for the last command to be answered
        # collected on the tick: EventsExecutor has no guard conditions
        self._bag_writer = BagWriter(write=functools.partial(write_bag, compression=s.compression))
        self._start_requested = False         # ~/run_trial while the bag is written: started after it
        self._reset_client = self.create_client(ResetJoints, s.reset_service) if s.reset_mode == "service" else None
        self._learner_client = self.create_client(GetNextMemory, s.learner_service)
        self.create_service(Trigger, "~/run_trial", self._on_run_trial)
        self.create_service(Trigger, "~/abort_trial", self._on_abort_trial)
        self.create_timer(TICK_SEC, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.phase = Phase.IDLE
        self.next_trial_index = s.first_index
        self.trials_to_run = s.trial_count
        self.finished: collections.deque = collections.deque(maxlen=FINISHED_HISTORY)  # TrialFinished sent
        self.finished_count = 0
        self.loop: Optional[TrialLoop] = None
        self._topic_memory = None
        self._held = None                     # the memory played last (learner.fallback hold)
        self._latest = None                   # (stamp ns, raw) of the last state outside a trial
        self._pending: Optional[PendingCall] = None
        self._auto_start_at = time.monotonic() + s.start_delay if s.trial_count else None
        self._watchdog = SilenceWatchdog(s.state_timeout)
        self._choice = None
        self._fallback = "none"               # what the trial did about a silent learner
        self._memory_stamp_ns: Optional[int] = None
        self._reset_stamp_ns = None
        self._during_reset: list = []         # (stamp ns, raw) states received while the reset was answered
        self._running_since = None
        self.last_timing: Dict[str, float] = {}
        self._ready = True
        self.get_logger().info(
            f"{s.controller_type} on {list(s.joints)} -> commands to {list(s.actuated_joints)}, feedforward added "
            f"to the {s.injection.replace('_', ' ')}; kp {list(s.kp)} N m/rad, kd {list(s.kd)} N m s/rad; reference: "
            f"{self.reference.description or values['reference.type']} ({self.reference.n_samples} samples at "
            f"{s.sample_period:g} s); reset: {s.reset_mode}; between trials: {s.between_trials}; learner "
            f"{s.learner_service} (timeout {s.learner_timeout:g} s, fallback {s.learner_fallback}); bags in "
            f"{s.directory} ({s.storage}); {s.trial_count} trial(s) from start-up")

    @property
    def settings(self):
        return self._built.settings

    @property
    def law(self):
        return self._built.law

    @property
    def reference(self):
        return self._built.reference

    # ------------------------------------------------------------------ run-time parameters
    def _on_parameter_change(self, name: str, value) -> Optional[str]:
        if not self._ready:
            return None  # the node's own declarations
        refused = self._runtime.check(self._built, name, value)
        if refused is None:
            self.get_logger().info(f"{name} set to {value}: applied at the next trial start")
        return refused

    def _apply_runtime_values(self) -> None:
        changed = self._runtime.apply(self._built)
        if changed is not None:
            self._built, s, applied = changed, changed.settings, self._runtime.applied
            self.get_logger().info(f"trial {self.next_trial_index}: now kp {list(s.kp)}, kd {list(s.kd)}, effort "
                                   f"limit {list(s.effort_limit)}, max position error "
                                   f"{applied['watchdog.max_position_error']}, excitation {applied['excitation.kind']} "
                                   f"on trials {applied['excitation.trials']} ([0]: every trial)")

    # ------------------------------------------------------------------ trial sequence
    def start_trial(self) -> str:
        """Begin the next trial; returns what happens, or raises RuntimeError if one is running. While
        the last trial's bag is written, the next starts once it is announced."""
        if self.phase is Phase.WRITING:
            self._start_requested = True
            k = self.next_trial_index
            return f"trial {k + 1}: starts once the bag of trial {k} is written"
        if self.phase is not Phase.IDLE:
            raise RuntimeError(f"trial {self.next_trial_index} is {self.phase.value}")
        self._apply_runtime_values()
        k, s = self.next_trial_index, self.settings
        self.phase, self._fallback, self._memory_stamp_ns = Phase.FETCHING, "none", None
        self._call(self._learner_client, GetNextMemory.Request(trial_index=k, joint_names=list(s.joints)),
                   s.learner_timeout, self._on_memory_response, self._on_learner_silent)
        return f"trial {k}: fetching memory"

    def _on_memory_response(self, response) -> None:
        if response.success:
            self._memory_chosen(response.memory, "")
        else:
            self._memory_chosen(None, f"learner has no memory: {response.message}")

    def _on_learner_silent(self) -> None:
        s, k = self.settings, self.next_trial_index
        problem = f"learner service {self._learner_client.srv_name} did not answer within {s.learner_timeout:g} s"
        topic = self._topic_memory
        if s.learner_fallback == "wait" and not (topic is not None and topic.trial_index in (0, k)):
            self._fallback = "wait"
            self._abort(f"{problem} (learner.fallback wait): not played without its memory")
            return
        self._memory_chosen(None, problem, s.learner_fallback if s.learner_fallback != "wait" else "")

    def _memory_chosen(self, message, problem: str, fallback: str = "") -> None:
        s, k = self.settings, self.next_trial_index
        choice = choose_memory(k, s.joints, s.sample_period, self.reference.n_samples, s.injection,
                               service_message=message, service_problem=problem, topic_message=self._topic_memory,
                               fallback=fallback, held=self._held)
        log = self.get_logger()
        line = f"trial {k}: {describe(choice)}"
        # one severity per call site: rclpy refuses a call site whose severity changes between calls
        if choice.status == PLAYED:
            log.info(line)
        elif choice.status == REFUSED:
            log.error(line)
        else:
            log.warning(line)
        self._choice, self._fallback = choice, choice.fallback or "none"
        self._held = choice.memory if choice.status == PLAYED else None
        self._memory_stamp_ns = self.get_clock().now().nanoseconds
        self._memory_publisher.publish(build_memory_message(choice.memory, MESSAGE_CLASSES,
                                                            split_nanoseconds(self._memory_stamp_ns)))
        self._reset()

    def _reset(self) -> None:
        """The trial takes the robot from the hold once the last command sent is answered."""
        self._between.stop()
        self._awaiting_hand_over = True
        self._reset_when_handed_over()

    def _reset_when_handed_over(self) -> None:
        if self._awaiting_hand_over and self._between.handed_over():
            self._awaiting_hand_over = False
            self._reset_now()

    def _reset_now(self) -> None:
        s, start = self.settings, self.reference.position[0]
        latest, self._latest = self._latest, None
        if s.reset_mode == "service":
            self.phase, self._during_reset = Phase.RESETTING, []
            request = ResetJoints.Request(joint_names=list(s.joints), positions=[float(v) for v in start])
            self._call(self._reset_client, request, s.reset_timeout, self._on_reset_response,
                       lambda: self._abort(f"reset service {self._reset_client.srv_name} did not answer within "
                                           f"{s.reset_timeout:g} s"))
        elif s.reset_mode == "move":
            self.phase, self._reset_stamp_ns = Phase.MOVING, None
            self._watchdog.feed()
            if latest is not None:  # start from where the arm is now (a lockstep robot waits for a command)
                self._on_joint_state(latest[1])
        else:
            self._begin_running(None, latest[1] if latest is not None else None)

    def _on_reset_response(self, response) -> None:
        if not response.success:
            self._abort(f"reset failed: {response.message}")
            return
        stamp = response.state.header.stamp
        # Sample 0 is the state the reset returns. The same stamp on joint_states may also be a state
        # from before the reset (the simulator republishes its waiting state when a subscriber matches).
        self._begin_running(to_nanoseconds(stamp.sec, stamp.nanosec), serialize_message(response.state))
        # A robot that steps on its own clock (the simulator in realtime) went on while the answer
        # travelled: the states after the reset's copy are the trial's next samples.
        received, self._during_reset = self._during_reset, []
        for _, raw in received:
            if self.phase is not Phase.RUNNING:
                break
            self._on_joint_state(raw)

    def _begin_running(self, reset_stamp_ns: Optional[int], first_state: Optional[bytes] = None) -> None:
        s, k = self.settings, self.next_trial_index
        excitation = excitation_of_trial(s.excitation, k)
        if excitation is not None:
            self.get_logger().info(f"trial {k}: {describe_excitation(excitation, s.injection)}")
        self.loop = TrialLoop(self.law, self.reference, self._choice, k, s.max_position_error, excitation=excitation)
        self.phase, self._reset_stamp_ns = Phase.RUNNING, None
        self._running_since = time.monotonic()
        self._watchdog.feed()
        self._latest = None
        if first_state is not None:
            self._on_joint_state(first_state)
        self._reset_stamp_ns = reset_stamp_ns  # from now on, wait for the topic's copy of the reset state

    # ------------------------------------------------------------------ per state
    def _on_joint_state(self, data: bytes) -> None:
        sec, nanosec = read_stamp(data)
        stamp_ns = sec * NANOSECONDS + nanosec
        phase = self.phase
        if phase is Phase.MOVING:
            self._watchdog.feed()
            if self.loop is None:
                _, names, (positions, _, _) = self._reader.read(data, fields=(0,))
                self.loop = repositioning_loop(self.law, self.reference, names, positions, self.settings.move_duration,
                                               self.settings.settle_time)
            self._step(data, stamp_ns, (sec, nanosec), record=False)
            if self.loop.finished:
                self.loop = None
                self._begin_running(None)
            return
        if phase is not Phase.RUNNING:
            self._latest = (stamp_ns, data)
            if phase is Phase.RESETTING and len(self._during_reset) < MAX_STATES_DURING_RESET:
                self._during_reset.append((stamp_ns, data))
            _, names, (positions, velocities, _) = self._reader.read(data, fields=(0, 1))
            command = self._between.answer(stamp_ns, names, positions, velocities)
            if command is not None:
                self._command_publisher.publish(self._command_encoder.encode((sec, nanosec), command))
            self._reset_when_handed_over()
            return
        if self._reset_stamp_ns is not None:
            # The simulator publishes the reset state (stamp = the reset's) before it answers: what came
            # before that copy on the topic is from before the reset, whatever its stamp (the clock restarts).
            if stamp_ns != self._reset_stamp_ns:
                return
            self._reset_stamp_ns = None
        self._watchdog.feed()
        try:
            self._step(data, stamp_ns, (sec, nanosec), record=True)
        except TrialAborted as error:
            self._abort(str(error), release=error.release)
            return
        if self.loop.finished:
            self._finish(OUTCOME_COMPLETE, "")

    def _step(self, data: bytes, stamp_ns: int, stamp, record: bool) -> None:
        _, names, (positions, velocities, _) = self._reader.read(data, fields=(0, 1))
        loop = self.loop
        n = loop.count
        command = loop.step(stamp_ns, names, positions, velocities, data if record else None)
        if command is None:
            return
        self._command_publisher.publish(self._command_encoder.encode(stamp, command))
        self._between.commanded(stamp_ns)
        if record and self._signals is not None:
            self._signals.publish(loop, n, *stamp)

    # ------------------------------------------------------------------ ending a trial
    def _abort(self, reason: str, release: bool = False) -> None:
        """End the trial as aborted. ``release``: the feedback cannot be trusted (the watchdog), so the
        arm gets one zero command and is not held after it (between_trials.py)."""
        commanding = self.phase in (Phase.RUNNING, Phase.MOVING) and self.loop is not None
        zero = commanding and (release or self._between.mode is not BetweenTrialsMode.HOLD)
        self.get_logger().error(f"trial {self.next_trial_index} aborted: {reason}" + (
            "; commanding zero effort" if zero else "; holding the arm where it stopped" if commanding else ""))
        if zero:
            last = int(self.loop.stamps_ns[max(self.loop.count - 1, 0)])
            self._command_publisher.publish(self._command_encoder.encode(
                split_nanoseconds(last), np.zeros(len(self.settings.actuated_joints))))
            self._between.commanded(last)
        self.trials_to_run = 0  # an aborted trial stops the automatic sequence: someone should look
        self._finish(OUTCOME_ABORTED, reason, release)

    def _finish(self, outcome: str, reason: str, release: bool = False) -> None:
        """Hold the arm, hand the recording to the bag writer; the trial is announced once it is written."""
        s, k = self.settings, self.next_trial_index
        self._pending, self._awaiting_hand_over = None, False
        self._hold_after_trial(outcome, release)
        if self.loop is None or self._choice is None or self.phase is not Phase.RUNNING:
            loop = TrialLoop(self.law, self.reference, self._choice or zero_memory(
                s.joints, s.sample_period, self.reference.n_samples, s.injection, k, "none", reason), k)
        else:
            loop = self.loop
        recording = loop.hand_over(outcome, reason, {
            "ilc.controller": s.controller_type, "ilc.node": self.get_fully_qualified_name(),
            "ilc.reference": self.reference.description or str(self._built.values["reference.type"]),
            "ilc.learner_fallback": self._fallback})
        recording.memory_stamp_ns = self._memory_stamp_ns
        loop_wall = time.monotonic() - self._running_since if self._running_since is not None else 0.0
        self.loop, self._choice, self.phase, self._running_since = None, None, Phase.WRITING, None
        self._bag_writer.submit(BagJob(recording, s.directory, s.storage, loop_wall))

    def _hold_after_trial(self, outcome: str, release: bool) -> None:
        phase, loop, law = self.phase, self.loop, self.law
        if release:
            self._between.release()
        elif phase is Phase.RUNNING and outcome == OUTCOME_COMPLETE:
            self._between.hold(law, self.reference.position[-1])
        elif phase in (Phase.RUNNING, Phase.MOVING) and loop is not None:
            self._between.hold(law, loop.last_position)  # None: where the arm is at the next state
        elif phase is Phase.RESETTING:
            self._between.hold(law, None)  # the reset may have moved it, or not: where it is
        else:
            self._between.resume()  # not moved since the hold stopped for the hand-over

    def _on_bags_written(self) -> None:
        """In the executor's thread (the tick): announce each trial whose bag is written."""
        for written in self._bag_writer.collect():
            self._announce(written)

    def _announce(self, written: WrittenBag) -> None:
        s, recording, path = self.settings, written.job.recording, written.path
        k = recording.trial_index
        if written.failure is not None:  # a full disk must not take the node down, nor pass for a trial
            recording = self._not_recorded(recording, written.failure)
        count = recording.n_recorded
        self.last_timing = {"samples": count, "simulated_s": count * s.sample_period,
                            "loop_wall_s": written.job.loop_wall_s, "bag_write_s": written.write_seconds}
        message = finished_message(TrialFinished, duration_message, recording, path, self.get_clock().now().to_msg())
        self._finished_publisher.publish(message)
        self.finished.append(message)
        self.finished_count += 1
        timing = self.last_timing
        self.get_logger().info(
            f"trial {k} {recording.outcome}{': ' + recording.abort_reason if recording.abort_reason else ''} "
            f"({count} of {recording.n_samples} samples, {timing['simulated_s']:.3f} s simulated in "
            f"{timing['loop_wall_s']:.3f} s wall, bag {'not written' if written.failure else 'written'} in "
            f"{timing['bag_write_s']:.3f} s) -> {path}")
        self.phase, self.next_trial_index = Phase.IDLE, k + 1
        requested, self._start_requested = self._start_requested, False
        if self.trials_to_run:
            self.trials_to_run -= 1
            if self.trials_to_run:
                self.start_trial()
                return
        if requested:
            self.start_trial()

    def _not_recorded(self, recording, error: BagNotWritten):
        """The trial whose bag could not be written, as announced: aborted, saying why (a trial learned
        from nothing would be lost); the automatic sequence stops like after an abort."""
        log = self.get_logger()
        if error.is_a_bug:
            log.error(f"trial {recording.trial_index}: {error}:\n{''.join(traceback.format_exception(error.cause))}")
        else:
            log.error(f"trial {recording.trial_index}: {error}; the trial sequence stops (free space, then "
                      "~/run_trial)")
        self.trials_to_run = 0
        reason = str(error) if recording.outcome == OUTCOME_COMPLETE else f"{recording.abort_reason}; {error}"
        return dataclasses.replace(recording, outcome=OUTCOME_ABORTED, abort_reason=reason)

    def on_shutdown(self) -> None:
        """Called by node_main before the node is destroyed (SIGINT, SIGTERM): a trial under way is
        aborted, what it recorded is written as its ``_aborted`` bag, and every bag handed to the
        writer is written and announced before the node goes."""
        self._auto_start_at, self.trials_to_run, self._start_requested = None, 0, False
        if self.phase not in (Phase.IDLE, Phase.WRITING):
            # release: nothing will hold the arm once the node is gone (one zero command, as before)
            self._abort(f"the node was shut down while the trial was {self.phase.value}", release=True)
        self._bag_writer.close()  # joined: the writes under way end
        self._on_bags_written()   # the executor no longer spins: announced from here, its thread

    def destroy_node(self):
        writer = getattr(self, "_bag_writer", None)
        if writer is not None:
            writer.close()  # no thread left writing into a node that is gone
        return super().destroy_node()

    # ------------------------------------------------------------------ services, timers
    def _call(self, client, request, timeout: float, on_response, on_timeout) -> None:
        """Call when the service is ready, asking again while it is silent (service_call.py)."""
        self._pending = PendingCall.start(client, request, timeout, on_response, on_timeout)
        self._on_tick()

    def _on_tick(self) -> None:
        self._on_bags_written()
        pending = self._pending
        if pending is not None and pending.poll(time.monotonic(), self._on_service_answer) == "timeout":
            self._pending = None  # not there, or silent: a late answer is ignored
            pending.on_timeout()
        if self.phase in (Phase.RUNNING, Phase.MOVING):
            expired = self._watchdog.expired()
            if expired:
                self._abort(expired, release=True)
        self._reset_when_handed_over()  # (the robot went silent: not answered within the timeout)
        if self._auto_start_at is not None and time.monotonic() >= self._auto_start_at:
            self._auto_start_at = None
            self.start_trial()

    def _on_service_answer(self, future) -> None:
        pending = self._pending
        if pending is None or not pending.owns(future):
            return  # answered after its deadline, or the trial was aborted meanwhile
        self._pending = None
        pending.on_response(future.result())

    def _on_memory_topic(self, message: FeedforwardMemory) -> None:
        self._topic_memory = message
        self.get_logger().info(f"memory for trial {message.trial_index} received on "
                               f"{self.resolve_topic_name(topics.FEEDFORWARD.name)}")

    def _on_run_trial(self, request, response):
        try:
            response.message, response.success = self.start_trial(), True
        except RuntimeError as error:
            response.message, response.success = str(error), False
        return response

    def _on_abort_trial(self, request, response):
        if self.phase in (Phase.IDLE, Phase.WRITING):
            response.success, response.message = False, "no trial is running"
        else:
            k = self.next_trial_index
            self._abort("aborted by the operator (~/abort_trial)")
            response.success, response.message = True, f"trial {k} aborted"
        return response


PROGRAM = NodeProgram(
    "controller",
    "The ILC trial runner: a PD controller (joint_pd or motor_pd) with a learned feedforward input. Before\n"
    "each trial it asks the learner for the memory, resets the robot, plays the reference answering every\n"
    "joint state with a command, writes the trial's bag and announces it on trial_finished; between\n"
    "trials it holds the arm (between_trials.mode). It has no robot of its own: joints, sample_period,\n"
    "reference.type and the gains are required (params/controller_<robot>.yaml give them for the\n"
    "simulator's robots).",
    (ControllerNode,), (PARAMETERS,))
main = main_for(PROGRAM)
