"""ROS 2 node: the PD controller with a learned feedforward input, and the trial runner.

Topics (names and QoS from ilc_formats.topics)
  joint_states (sub, sensor_msgs/JointState, raw): the robot's state; header.stamp = the robot's
      time.
  effort_commands (pub, sensor_msgs/JointState): name + effort for the actuated joints; or, with
      command.interface forward_command_controller, <command.controller>/commands (pub,
      std_msgs/Float64MultiArray): the efforts in command.joints order, as ros2_control's
      forward_command_controller takes them (command_output.py). joint_states may then be a
      joint_state_broadcaster's: any order, extra joints, no velocities (joint_state_input.py).
  feedforward_memory (sub, ilc_msgs/FeedforwardMemory, latched): a memory pushed by the learner;
      played on the trial it names (or on the next one, trial_index 0) when the learner's service
      gives none.
  ~/reference, ~/feedback_effort, ~/applied_feedforward, ~/tracking_error (pub,
      sensor_msgs/JointState, when trial.publish_signals, at trial.signals_publish_rate): q_d /
      qdot_d, u', v_k as applied, q_d - q / qdot_d - qdot.
  ~/memory_played (pub, ilc_msgs/FeedforwardMemory, latched): the memory of each trial (zeros,
      with the reason in its provenance, when there is none or it was refused).
  trial_finished (pub, ilc_msgs/TrialFinished, transient local, depth 10): bag path (absolute) and
      outcome.
  With hardware.port direct (composed with the simulator, ilc_bringup sim_and_controller) neither
  joint_states nor the command topic: the loop reads and steps the simulator itself
  (hardware_port.py, direct_drive.py); the rest as above.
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
multisine added to the memory on chosen trials, recorded as the bag's ilc.excitation) may be
changed at run time (ros2 param set); a change is checked at once and applied at the next trial
start. On shutdown (SIGINT, SIGTERM) during a trial, what was recorded is written as that trial's
``_aborted`` bag. A bag that cannot be written (a full disk) is removed, and its trial announced
aborted with the reason (never as a trial to learn from); the automatic sequence stops. Parameters:
node_parameters.py (`controller --help` lists them).

The node only wires ROS to the logic, which lives in the rclpy-free modules next to this one: the
trial sequence is trial_runner.py's TrialRunner (its phases and transitions: trial_phases.py), and
the node is the runner's port (trial_port.py: commands, memories played, announcements, service
requests, the log, the clock); the rest is settings, feedback_law, feedforward, trial_loop,
between_trials, bag_writer and service_call.
"""

from __future__ import annotations

import collections
import functools
from typing import Callable, Dict, Optional, Sequence, Tuple

import numpy as np
from ilc_msgs.msg import FeedforwardMemory, TrialFinished
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_core.memory_message import build_memory_message
from ilc_core.trial_bag.mcap_bulk import shared_typestore
from ilc_formats import topics
from ilc_formats.stamps import split_nanoseconds
from ilc_ros.messages import MESSAGE_CLASSES, duration_message
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force, unknown_overrides
from ilc_ros.qos import STATE_QOS, topic_qos

from .bag_writer import BagWriter
from .bags import finished_message, write_bag
from .command_publisher import command_publisher
from .direct_drive import TICK_SECONDS, DirectDrive
from .hardware_port import (HardwarePort, HardwarePortKind, hardware_port_kind, samples_between,
                            signals_rate)
from .node_parameters import (NODE_NAME, PARAMETERS, configuration_table, configuration_tables,
                              ignored_message)
from .runtime_parameters import RuntimeParameters
from .settings import Controller, build_controller
from .signals import SignalPublishers
from .trial_loop import Phase, TrialLoop
from .trial_port import Severity, log_line
from .trial_runner import TrialRunner
from .trial_services import TrialServiceClients, answer_trigger

TICK_SEC = 0.02  # steady timer: watchdog, service deadlines, bags written
FINISHED_HISTORY = 100  # TrialFinished messages kept in ``finished``


class ControllerNode(Node):
    """``hardware``: gives a robot in this process (hardware_port.HardwarePort), handed over by
    the composing executable; called only with hardware.port direct (the default then)."""

    def __init__(self, node_name: str = NODE_NAME,
                 hardware: Optional[Callable[[], HardwarePort]] = None,
                 **node_options):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **node_options)  # how ilc_ros.parameters sees the overrides
        self._ready = False
        self._drive: Optional[DirectDrive] = None
        self._hardware = hardware
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()  # bad parameters: leave nothing half-made on the graph
            raise

    def _set_up(self) -> None:
        self._source = f"node {self.get_fully_qualified_name()}"
        values = declare_table(self, PARAMETERS, on_change=self._on_parameter_change)
        # then the entries of the configured model term and reference type, and only those
        configured = configuration_table(values, self._source)
        values.update(declare_table(self, configured))
        table = PARAMETERS + configured
        self.ignored_parameters = unknown_overrides(self, table)
        if self.ignored_parameters:  # another configuration's keys named with it, then typos
            self.get_logger().warning(ignored_message(self.ignored_parameters, values))
        self._built = build_controller(values, self._source, checked=True)
        port = hardware_port_kind(values.get("hardware.port") or "", self._hardware is not None,
                                  self._source)
        rate = signals_rate(values.get("trial.signals_publish_rate"), port)
        self._built.in_force.update({"hardware.port": port.value,
                                     "trial.signals_publish_rate": rate})
        self._signals_every = samples_between(rate, self._built.settings.sample_period)
        show_values_in_force(self, table, self._built.in_force, replace_overrides=True)
        self._runtime = RuntimeParameters(self, self._source)
        s = self.settings
        if port is HardwarePortKind.DIRECT:
            self._drive = DirectDrive(self._hardware(), s.actuated_joints)
            self._command_description = "written to the simulator directly, stepped in this loop"
        else:
            self._command_publisher, self._encode_command, self._command_description = (
                command_publisher(self, s, self._source))
        self._memory_publisher = self.create_publisher(
            FeedforwardMemory, topics.MEMORY_PLAYED.name, topic_qos(topics.MEMORY_PLAYED))
        self._finished_publisher = self.create_publisher(
            TrialFinished, topics.TRIAL_FINISHED_TOPIC.name,
            topic_qos(topics.TRIAL_FINISHED_TOPIC))
        self._signals = (SignalPublishers(self, s.joints, s.injection) if s.publish_signals
                         else None)
        # the TrialFinished messages sent, the last FINISHED_HISTORY
        self.finished: collections.deque = collections.deque(maxlen=FINISHED_HISTORY)
        # collected on the tick: EventsExecutor has no guard conditions
        self._bag_writer = BagWriter(write=functools.partial(write_bag, compression=s.compression))
        self._trial_services = TrialServiceClients(
            self, s.learner_service,
            s.reset_service if s.reset_mode == "service" and self._drive is None else None,
            reset_state=lambda state: (serialize_message(state),))
        self._runner = TrialRunner(self._built, self, self._bag_writer,
                                   self.get_fully_qualified_name())
        self._trial_services.serve(self._runner)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        if self._drive is None:
            self.create_subscription(JointState, topics.JOINT_STATES.name, self._runner.on_state,
                                     STATE_QOS, raw=True)
        else:  # the update loop (direct_drive.py): no joint_states subscription, no commands out
            self._drive.attach(self._runner)
            self.create_timer(TICK_SECONDS, self._drive.run, clock=steady)
        self.create_subscription(FeedforwardMemory, topics.FEEDFORWARD.name, self._on_memory_topic,
                                 topic_qos(topics.FEEDFORWARD))
        self.create_service(Trigger, "~/run_trial", self._on_run_trial)
        self.create_service(Trigger, "~/abort_trial", self._on_abort_trial)
        self.create_timer(TICK_SEC, self._on_tick, clock=steady)
        self._ready = True
        self.get_logger().info(
            f"{s.controller_type} on {list(s.joints)} -> commands to {list(s.actuated_joints)} "
            f"{self._commands_to()} ({self._command_description}), "
            f"feedforward added to the {s.injection.replace('_', ' ')}; kp {list(s.kp)} N m/rad, "
            f"kd {list(s.kd)} N m s/rad; reference: "
            f"{self.reference.description or values['reference.type']} "
            f"({self.reference.n_samples} samples at {s.sample_period:g} s); "
            f"reset: {s.reset_mode}; between trials: {s.between_trials}; learner "
            f"{s.learner_service} (timeout {s.learner_timeout:g} s, fallback "
            f"{s.learner_fallback}); bags in "
            f"{s.directory} ({s.storage}); {s.trial_count} trial(s) from start-up")
        # rosbags parses every .msg file into the bags' type store once a process (~0.4 s): done
        # now, while trial.start_delay runs, not when the first trial's bag is written, on the
        # way from trial 1 to trial 2
        shared_typestore()

    def _commands_to(self) -> str:
        if self._drive is not None:
            return "through the direct hardware port (hardware.port direct)"
        return f"on {self._command_publisher.topic_name}"

    @property
    def drive(self) -> Optional[DirectDrive]:
        """The update loop over the direct hardware port (None: hardware.port topics)."""
        return self._drive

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
        if changed is None:
            return
        self._built = changed
        s, applied = changed.settings, self._runtime.applied
        self.get_logger().info(
            f"trial {self.next_trial_index}: now kp {list(s.kp)}, kd {list(s.kd)}, effort limit "
            f"{list(s.effort_limit)}, max position error "
            f"{applied['watchdog.max_position_error']}, excitation {applied['excitation.kind']} "
            f"on trials {applied['excitation.trials']} ([0]: every trial)")

    # ------------------------------------------------------------------ the trial runner's state
    @property
    def phase(self) -> Phase:
        return self._runner.phase

    @property
    def next_trial_index(self) -> int:
        return self._runner.next_trial_index

    @property
    def trials_to_run(self) -> int:
        return self._runner.trials_to_run

    @property
    def finished_count(self) -> int:
        return self._runner.finished_count

    @property
    def loop(self) -> Optional[TrialLoop]:
        return self._runner.loop

    @property
    def last_timing(self) -> Dict[str, float]:
        return self._runner.last_timing

    @property
    def _topic_memory(self) -> Optional[FeedforwardMemory]:
        return self._runner.topic_memory

    def start_trial(self) -> str:
        """Begin the next trial; returns what happens, or raises RuntimeError if one is running.
        While the last trial's bag is written, the next starts once it is announced."""
        return self._runner.start_trial()

    def on_shutdown(self) -> None:
        """Called by node_main before the node is destroyed (SIGINT, SIGTERM): a trial under way is
        aborted, what it recorded is written as its ``_aborted`` bag, and every bag handed to the
        writer is written and announced before the node goes."""
        self._runner.shutdown()

    def destroy_node(self):
        writer = getattr(self, "_bag_writer", None)
        if writer is not None:
            writer.close()  # no thread left writing into a node that is gone
        return super().destroy_node()

    # ------------------------------------------------------------------ the runner's port
    def controller_for_trial(self, trial_index: int) -> Controller:
        self._apply_runtime_values()
        return self._built

    def request_memory(self, trial_index: int, joint_names: Sequence[str], timeout: float) -> None:
        self._trial_services.request_memory(trial_index, joint_names, timeout)

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float],
                      timeout: float) -> None:
        if self._drive is not None:  # a direct call, at the loop's next batch
            self._drive.request_reset(joint_names, positions)
            return
        self._trial_services.request_reset(joint_names, positions, timeout)

    def cancel_request(self) -> None:
        self._trial_services.cancel()  # a late answer is ignored
        if self._drive is not None:
            self._drive.cancel_reset()

    def publish_command(self, stamp: Tuple[int, int], command: np.ndarray) -> None:
        if self._drive is not None:
            self._drive.write_command(stamp, command)
            return
        self._command_publisher.publish(self._encode_command(stamp, command))

    def publish_signals(self, loop: TrialLoop, n: int, stamp: Tuple[int, int]) -> None:
        if self._signals is not None and n % self._signals_every == 0:
            self._signals.publish(loop, n, *stamp)

    def publish_memory_played(self, memory, stamp_ns: int) -> None:
        self._memory_publisher.publish(build_memory_message(memory, MESSAGE_CLASSES,
                                                            split_nanoseconds(stamp_ns)))

    def publish_trial_finished(self, recording, path) -> None:
        message = finished_message(TrialFinished, duration_message, recording, path,
                                   self.get_clock().now().to_msg())
        self._finished_publisher.publish(message)
        self.finished.append(message)

    def log(self, severity: Severity, text: str) -> None:
        log_line(self.get_logger(), severity, text)

    def ros_time_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    # ------------------------------------------------------------------ services, timers
    def _on_tick(self) -> None:
        self._trial_services.poll()
        self._runner.tick()

    def _on_memory_topic(self, message: FeedforwardMemory) -> None:
        self._runner.topic_memory_received(message)
        self.get_logger().info(f"memory for trial {message.trial_index} received on "
                               f"{self.resolve_topic_name(topics.FEEDFORWARD.name)}")

    def _on_run_trial(self, request, response):
        return answer_trigger(response, self.start_trial)

    def _on_abort_trial(self, request, response):
        answer = self._runner.abort_by_operator()
        response.success = answer.success
        response.message = answer.message
        return response


PROGRAM = NodeProgram(
    "controller",
    "The ILC trial runner: a PD controller (joint_pd or motor_pd) with a learned feedforward "
    "input. Before\n"
    "each trial it asks the learner for the memory, resets the robot, plays the reference "
    "answering every\n"
    "joint state with a command, writes the trial's bag and announces it on trial_finished; "
    "between\n"
    "trials it holds the arm (between_trials.mode). It has no robot of its own: joints, "
    "sample_period,\n"
    "reference.type and the gains are required (params/controller_<robot>.yaml give them for the\n"
    "simulator's robots).",
    (ControllerNode,), (PARAMETERS, *configuration_tables()))
main = main_for(PROGRAM)
