"""ROS 2 node: the PD controller with a learned feedforward input, and the trial runner.

Topics
  joint_states (sub, sensor_msgs/JointState, raw): the robot's state; header.stamp = simulation time.
  effort_commands (pub, sensor_msgs/JointState): name + effort for the actuated joints, stamped with
      the state it answers.
  feedforward_memory (sub, ilc_msgs/FeedforwardMemory, reliable + transient local): a memory pushed
      by the learner; played on the trial it names (or on the next one, trial_index 0).
  ~/reference, ~/feedback_effort, ~/applied_feedforward, ~/tracking_error (pub, sensor_msgs/JointState,
      every step when trial.publish_signals): q_d/qdot_d, u', v_k as applied, q_d - q / qdot_d - qdot.
  ~/memory_played (pub, ilc_msgs/FeedforwardMemory, transient local): the memory of each trial
      (zeros, with the reason in its provenance, when there is none or it was refused).
  trial_finished (pub, ilc_msgs/TrialFinished, transient local, depth 10): bag path and outcome.
Services
  ~/run_trial (std_srvs/Trigger): run the next trial. ~/abort_trial (std_srvs/Trigger): abort it.
Clients
  reset.service (ilc_msgs/ResetJoints, default sim_bridge/reset), learner.service
  (ilc_msgs/GetNextMemory, default ilc_learner/get_next_memory).

A trial: ask the learner for memory v_k (zeros after learner.timeout), reset the robot, then answer
every joint state with a command until the reference ends, record, write the bag (ilc_core.trial_bag)
and announce it. The memory is fetched before the reset so the arm is never left unattended between
the reset and the first command. The logic lives in the rclpy-free modules next to this one.
"""

from __future__ import annotations

import pathlib
import sys
import time
from typing import Dict, Optional

import numpy as np
import rclpy
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from ilc_msgs.srv import GetNextMemory, ResetJoints
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_core.memory_message import build_memory_message
from ilc_ros.messages import MESSAGE_CLASSES, duration_message, time_message
from ilc_core.trajectories import quintic_point_to_point
from ilc_formats.parameter_files import ParameterError
from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE, write_trial_bag
from ilc_formats.joint_state_cdr import JointStateReader, JointStateWriter, read_stamp
from ilc_ros.joint_states import EffortCommandEncoder

from .feedforward import PLAYED, REFUSED, choose_memory, zero_memory
from .node_parameters import declare_controller_parameters
from .settings import feedback_law_from_parameters, reference_from_parameters, settings_from_parameters
from .trial_loop import SilenceWatchdog, TrialAborted, TrialLoop

NODE_NAME = "ilc_controller"
# As the simulator's: reliable (a lost state or command stalls a lockstep loop), volatile (no old states).
STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
SIGNAL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
ANNOUNCE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
TICK_SEC = 0.02  # steady timer: watchdog, service deadlines
MAX_STATES_DURING_RESET = 1000
IDLE, FETCHING, RESETTING, MOVING, RUNNING = "idle", "fetching memory", "resetting", "repositioning", "running"


class ControllerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, **node_options)
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()  # bad parameters: leave nothing half-made on the graph
            raise

    def _set_up(self) -> None:
        source = f"node {self.get_fully_qualified_name()}"
        self._flat = declare_controller_parameters(self)
        self.declare_parameter("executor", "single", ParameterDescriptor(
            description="single: SingleThreadedExecutor | events: EventsExecutor (spin_once loop)", read_only=True))
        self.declare_parameter("busy_wait", False, ParameterDescriptor(
            description="poll for work instead of sleeping until it arrives: less latency per lockstep step "
                        "for a whole CPU core", read_only=True))
        self.settings = settings_from_parameters(self._flat, source)
        self.law = feedback_law_from_parameters(self._flat, self.settings, source)
        self.reference = reference_from_parameters(self._flat, self.settings, source)
        s = self.settings
        self._reader = JointStateReader()
        self._command_encoder = EffortCommandEncoder(s.actuated_joints)
        self._command_publisher = self.create_publisher(JointState, "effort_commands", STATE_QOS)
        self.create_subscription(JointState, "joint_states", self._on_joint_state, STATE_QOS, raw=True)
        self.create_subscription(FeedforwardMemory, "feedforward_memory", self._on_memory_topic, LATCHED_QOS)
        self._memory_publisher = self.create_publisher(FeedforwardMemory, "~/memory_played", LATCHED_QOS)
        self._finished_publisher = self.create_publisher(TrialFinished, "trial_finished", ANNOUNCE_QOS)
        n, position_field = len(s.joints), s.injection == "position_reference"
        self._signals = None
        if s.publish_signals:
            self._signals = [(self.create_publisher(JointState, f"~/{topic}", SIGNAL_QOS),
                              JointStateWriter(s.joints, sizes)) for topic, sizes in (
                ("reference", (n, n, 0)), ("feedback_effort", (0, 0, n)),
                ("applied_feedforward", (n, 0, 0) if position_field else (0, 0, n)), ("tracking_error", (n, n, 0)))]
        self._reset_client = self.create_client(ResetJoints, s.reset_service) if s.reset_mode == "service" else None
        self._learner_client = self.create_client(GetNextMemory, s.learner_service)
        self.create_service(Trigger, "~/run_trial", self._on_run_trial)
        self.create_service(Trigger, "~/abort_trial", self._on_abort_trial)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(TICK_SEC, self._on_tick, clock=steady)
        self.phase = IDLE
        self.next_trial_index = s.first_index
        self.trials_to_run = s.trial_count
        self.finished: list = []              # TrialFinished messages sent, oldest first
        self.loop: Optional[TrialLoop] = None
        self._topic_memory = None
        self._latest = None                   # (stamp ns, raw) of the last state outside a trial
        self._pending = None                  # (deadline, client, request, on_response, on_timeout, future)
        self._auto_start_at = time.monotonic() + s.start_delay if s.trial_count else None
        self._watchdog = SilenceWatchdog(s.state_timeout)
        self._choice = None
        self._reset_stamp_ns = None
        self._during_reset: list = []         # (stamp ns, raw) states received while the reset was answered
        self._running_since = None
        self.last_timing: Dict[str, float] = {}
        self._directory = pathlib.Path(s.directory).expanduser()
        self.get_logger().info(
            f"{s.controller_type} on {list(s.joints)} -> commands to {list(s.actuated_joints)}, feedforward "
            f"added to the {s.injection.replace('_', ' ')}; reference: {self.reference.description or self._flat.get('reference.type')} "
            f"({self.reference.n_samples} samples at {s.sample_period:g} s); reset: {s.reset_mode}; bags in "
            f"{self._directory} ({s.storage}); {s.trial_count} trial(s) from start-up")

    # ------------------------------------------------------------------ trial sequence
    def start_trial(self) -> str:
        """Begin the next trial; returns what happens, or raises RuntimeError if one is running."""
        if self.phase != IDLE:
            raise RuntimeError(f"trial {self.next_trial_index} is {self.phase}")
        k = self.next_trial_index
        self.phase = FETCHING
        self._call(self._learner_client, GetNextMemory.Request(trial_index=k, joint_names=list(self.settings.joints)),
                   self.settings.learner_timeout, self._on_memory_response,
                   lambda: self._memory_chosen(None, f"learner service {self._learner_client.srv_name} did not "
                                                     f"answer within {self.settings.learner_timeout:g} s"))
        return f"trial {k}: fetching memory"

    def _on_memory_response(self, response) -> None:
        if response.success:
            self._memory_chosen(response.memory, "")
        else:
            self._memory_chosen(None, f"learner has no memory: {response.message}")

    def _memory_chosen(self, message, problem: str) -> None:
        s, k = self.settings, self.next_trial_index
        choice = choose_memory(k, s.joints, s.sample_period, self.reference.n_samples, s.injection,
                               service_message=message, service_problem=problem, topic_message=self._topic_memory)
        log = self.get_logger()
        if choice.status == PLAYED:
            provenance = choice.memory.provenance
            log.info(f"trial {k}: playing memory of trial {choice.memory.trial_index} from the {choice.source} "
                     f"(law {provenance.law or '?'}, learned from trial {provenance.source_trial_index}), "
                     f"max |v| {np.max(np.abs(choice.values)):.4g}")
        elif choice.status == REFUSED:
            log.error(f"trial {k}: {choice.reason}")
        else:
            log.warning(f"trial {k}: {choice.reason}")
        self._choice = choice
        stamp = self.get_clock().now().to_msg()
        self._memory_publisher.publish(build_memory_message(choice.memory, MESSAGE_CLASSES, (stamp.sec, stamp.nanosec)))
        self._reset()

    def _reset(self) -> None:
        s, start = self.settings, self.reference.position[0]
        latest, self._latest = self._latest, None
        if s.reset_mode == "service":
            self.phase, self._during_reset = RESETTING, []
            request = ResetJoints.Request(joint_names=list(s.joints), positions=[float(v) for v in start])
            self._call(self._reset_client, request, s.reset_timeout, self._on_reset_response,
                       lambda: self._abort(f"reset service {self._reset_client.srv_name} did not answer within "
                                           f"{s.reset_timeout:g} s"))
        elif s.reset_mode == "move":
            self.phase, self._reset_stamp_ns = MOVING, None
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
        reset_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
        # Sample 0 is the state the reset returns. The same stamp on joint_states may also be a state
        # from before the reset (the simulator republishes its waiting state when a subscriber matches).
        self._begin_running(reset_ns, serialize_message(response.state))
        # A robot that steps on its own clock (the simulator in realtime) went on while the answer
        # travelled: the states after the reset's copy are the trial's next samples.
        received, self._during_reset = self._during_reset, []
        for _, raw in received:
            if self.phase != RUNNING:
                break
            self._on_joint_state(raw)

    def _begin_running(self, reset_stamp_ns: Optional[int], first_state: Optional[bytes] = None) -> None:
        s = self.settings
        self.loop = TrialLoop(self.law, self.reference, self._choice, self.next_trial_index, s.max_position_error)
        self.phase, self._reset_stamp_ns = RUNNING, None
        self._running_since = time.monotonic()
        self._watchdog.feed()
        self._latest = None
        if first_state is not None:
            self._on_joint_state(first_state)
        self._reset_stamp_ns = reset_stamp_ns  # from now on, wait for the topic's copy of the reset state

    def _start_move(self, stamp_ns: int, names, positions) -> None:
        """Move mode: a quintic from where the arm is to the reference's start, PD only, not recorded."""
        s = self.settings
        index = [list(names).index(name) for name in s.joints]
        now = np.asarray(positions, dtype=float)[index]
        move = quintic_point_to_point(s.joints, now, self.reference.position[0], s.move_duration,
                                      s.move_duration + s.settle_time, s.sample_period, description="repositioning")
        zeros = zero_memory(s.joints, s.sample_period, move.n_samples, s.injection, 0, "none", "repositioning")
        self.loop = TrialLoop(self.law, move, zeros, 0, None, keep_raw_states=False)

    # ------------------------------------------------------------------ per state
    def _on_joint_state(self, data: bytes) -> None:
        sec, nanosec = read_stamp(data)
        stamp_ns = sec * 1_000_000_000 + nanosec
        phase = self.phase
        if phase == MOVING:
            self._watchdog.feed()
            if self.loop is None:
                _, names, (positions, _, _) = self._reader.read(data, fields=(0,))
                self._start_move(stamp_ns, names, positions)
            self._step(data, stamp_ns, (sec, nanosec), record=False)
            if self.loop.finished:
                self.loop = None
                self._begin_running(None)
            return
        if phase != RUNNING:
            self._latest = (stamp_ns, data)
            if phase == RESETTING and len(self._during_reset) < MAX_STATES_DURING_RESET:
                self._during_reset.append((stamp_ns, data))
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
            self._abort(str(error))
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
        if record and self._signals is not None:
            (reference, r), (feedback, f), (feedforward, v), (error, e) = self._signals
            sec, nanosec = stamp
            reference.publish(r.write(sec, nanosec, loop.reference.position[n], loop.reference.velocity[n], ()))
            feedback.publish(f.write(sec, nanosec, (), (), loop.feedback[n]))
            applied = loop.feedforward[n]
            feedforward.publish(v.write(sec, nanosec, applied, (), ()) if self.settings.injection == "position_reference"
                                else v.write(sec, nanosec, (), (), applied))
            error.publish(e.write(sec, nanosec, loop.error[n], loop.reference.velocity[n] - loop.velocity[n], ()))

    # ------------------------------------------------------------------ ending a trial
    def _abort(self, reason: str) -> None:
        self.get_logger().error(f"trial {self.next_trial_index} aborted: {reason}; commanding zero effort")
        now = self.loop.stamps_ns[max(self.loop.count - 1, 0)] if self.loop is not None else 0
        zero = np.zeros(len(self.settings.actuated_joints))
        self._command_publisher.publish(self._command_encoder.encode(divmod(int(now), 1_000_000_000), zero))
        self.trials_to_run = 0  # an aborted trial stops the automatic sequence: someone should look
        self._finish(OUTCOME_ABORTED, reason)

    def _finish(self, outcome: str, reason: str) -> None:
        s, k = self.settings, self.next_trial_index
        self._pending = None
        if self.loop is None or self._choice is None or self.phase == MOVING:
            loop = TrialLoop(self.law, self.reference, self._choice or zero_memory(
                s.joints, s.sample_period, self.reference.n_samples, s.injection, k, "none", reason), k)
        else:
            loop = self.loop
        recording = loop.recording(outcome, reason, {"ilc.controller": s.controller_type,
                                                     "ilc.reference": self.reference.description or
                                                     str(self._flat.get("reference.type")),
                                                     "ilc.node": self.get_fully_qualified_name()})
        loop_wall = time.monotonic() - self._running_since if self._running_since is not None else 0.0
        path = self._bag_path(k, recording.outcome)
        writing = time.monotonic()
        try:
            write_trial_bag(path, recording, s.storage)
        except Exception as error:  # a full disk must not take the node down
            self.get_logger().error(f"trial {k}: could not write the bag {path}: {error}")
        self.last_timing = {"samples": loop.count, "simulated_s": loop.count * s.sample_period,
                            "loop_wall_s": loop_wall, "bag_write_s": time.monotonic() - writing}
        message = TrialFinished(trial_index=k, bag_path=str(path), joint_names=list(s.joints),
                                outcome=(TrialFinished.OUTCOME_COMPLETE if recording.outcome == OUTCOME_COMPLETE
                                         else TrialFinished.OUTCOME_ABORTED), abort_reason=recording.abort_reason,
                                memory_trial_index=(recording.memory.trial_index if recording.memory_status == PLAYED
                                                    else 0),
                                duration=duration_message(loop.count * s.sample_period))
        message.header.stamp = time_message(loop.stamps_ns[max(loop.count - 1, 0)] * 1e-9)
        self._finished_publisher.publish(message)
        self.finished.append(message)
        timing = self.last_timing
        self.get_logger().info(
            f"trial {k} {recording.outcome}{': ' + recording.abort_reason if recording.abort_reason else ''} "
            f"({loop.count} of {loop.n_samples} samples, {timing['simulated_s']:.3f} s simulated in "
            f"{timing['loop_wall_s']:.3f} s wall, bag written in {timing['bag_write_s']:.3f} s) -> {path}")
        self.loop, self._choice, self.phase, self._running_since = None, None, IDLE, None
        self.next_trial_index = k + 1
        if self.trials_to_run:
            self.trials_to_run -= 1
            if self.trials_to_run:
                self.start_trial()

    def _bag_path(self, k: int, outcome: str) -> pathlib.Path:
        base = self._directory / (f"trial_{k:04d}" + ("_aborted" if outcome == OUTCOME_ABORTED else ""))
        path, copy = base, 1
        while path.exists():  # never overwrite the bag of an earlier run
            path, copy = base.with_name(f"{base.name}.{copy}"), copy + 1
        path.parent.mkdir(parents=True, exist_ok=True)
        return path

    # ------------------------------------------------------------------ services, timers
    def _call(self, client, request, timeout: float, on_response, on_timeout) -> None:
        """Call when the service is ready; on_timeout if it is not ready or silent for ``timeout`` s.

        Both services called (the reset, the learner's memory) are idempotent, so a request left
        unanswered for a quarter of the timeout is sent again: right after discovery a server can
        receive a request before it has matched the client's response reader, and then the answer
        is lost (Fast DDS), which would otherwise cost the whole trial.
        """
        self._pending = (time.monotonic() + timeout, client, request, on_response, on_timeout, None, 0.0,
                         max(timeout / 4.0, 0.05))
        self._on_tick()

    def _on_tick(self) -> None:
        if self._pending is not None:
            deadline, client, request, on_response, on_timeout, future, sent_at, resend_after = self._pending
            now = time.monotonic()
            unanswered = future is not None and not future.done() and now - sent_at > resend_after
            if (future is None or unanswered) and now <= deadline and client.service_is_ready():
                future = client.call_async(request)
                self._pending = (deadline, client, request, on_response, on_timeout, future, now, resend_after)
                future.add_done_callback(self._on_service_answer)  # at once, not at the next tick
            elif now > deadline:  # not there, or silent: a late answer is ignored
                self._pending = None
                on_timeout()
        if self.phase in (RUNNING, MOVING):
            expired = self._watchdog.expired()
            if expired:
                self._abort(expired)
        if self._auto_start_at is not None and time.monotonic() >= self._auto_start_at:
            self._auto_start_at = None
            self.start_trial()

    def _on_service_answer(self, future) -> None:
        pending = self._pending
        if pending is None or pending[5] is not future:
            return  # answered after its deadline, or the trial was aborted meanwhile
        self._pending = None
        pending[3](future.result())

    def _on_memory_topic(self, message: FeedforwardMemory) -> None:
        self._topic_memory = message
        self.get_logger().info(f"memory for trial {message.trial_index} received on {self.resolve_topic_name('feedforward_memory')}")

    def _on_run_trial(self, request, response):
        try:
            response.message, response.success = self.start_trial(), True
        except RuntimeError as error:
            response.message, response.success = str(error), False
        return response

    def _on_abort_trial(self, request, response):
        if self.phase == IDLE:
            response.success, response.message = False, "no trial is running"
        else:
            k = self.next_trial_index
            self._abort("aborted by the operator (~/abort_trial)")
            response.success, response.message = True, f"trial {k} aborted"
        return response


def main(args=None) -> int:
    rclpy.init(args=args)
    logger = rclpy.logging.get_logger(NODE_NAME)
    try:
        node = ControllerNode()
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0
    except Exception as error:
        if not rclpy.ok():  # Ctrl-C while the node was being built (it is on the graph from the start)
            return 0
        if not isinstance(error, (ParameterError, ParameterException, ValueError)):
            raise
        logger.fatal(f"cannot start: {error}")
        rclpy.try_shutdown()
        return 1
    if node.get_parameter("executor").value == "events":
        from rclpy.experimental import EventsExecutor
        executor = EventsExecutor(context=node.context)
    else:
        executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    timeout = 0.0 if node.get_parameter("busy_wait").value else 0.1
    try:
        while node.context.ok():  # a spin_once loop: the only way the EventsExecutor works
            executor.spin_once(timeout_sec=timeout)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if node.context.ok():  # Ctrl-C in the middle of a callback is the shutdown, not an error
            raise
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
