"""ROS 2 node around ``ArmSimulator``: effort commands in, joint states and /clock out.

Topics
  effort_commands (sub, sensor_msgs/JointState): name + effort, any order, any subset of the
      actuated joints; position/velocity are ignored. A bad command (unknown joint, NaN/inf,
      lengths that differ, a joint twice) is rejected whole with a throttled warning; the held
      command stays. Subscribed only with command.interface effort_commands (the default).
  <command.controller>/commands (sub, std_msgs/Float64MultiArray; command.interface
      forward_command_controller): what a ros2_control forward_command_controller takes, one
      effort per joint of command.joints in that order, layout ignored. Unstamped: it counts as
      sent on arrival (in lockstep it answers the latest state). A wrong number of values or a
      NaN/inf is rejected whole with a throttled warning, as on effort_commands.
  <command.controller>/joint_trajectory (sub, trajectory_msgs/JointTrajectory; command.interface
      joint_trajectory_controller, realtime only): sampled every step as joint_trajectory_
      controller does and followed by the arm's own position servo (servo.*); ~/reset holds
      the reset position (trajectory_servo.py).
  joint_states (pub, sensor_msgs/JointState): every joint of the robot in a fixed order (an
      elastic arm: links joint1, joint2, then motors motor1, motor2; joint_states.order another),
      measured position and velocity (none with joint_states.publish_velocity false, as a
      joint_state_broadcaster of joints without a velocity interface), the effort that really
      acted; header.stamp = simulation time. ~/reset answers with the state in the same form.
  /clock (pub, rosgraph_msgs/Clock): simulation time, every step or every ``clock_publish_period``
      (not serialized at all while nobody subscribes).
  /diagnostics (pub, diagnostic_msgs/DiagnosticArray): once a wall second: steps, steps per
      second, real time factor, wall time per step in the stepping callback, overruns, rejected
      commands; in realtime the answers to the states since the last reset, on time, late and
      missed (epoch_*, command_lateness.py).
Services
  ~/reset (ilc_msgs/srv/ResetJoints): exact reset to a configuration; returns the state after it.
      Each reset starts the next trial of noise.* (its start error added, trial_noise_source.py).
  ~/pause (std_srvs/srv/SetBool): true pauses (nothing steps; nothing is published but
      /diagnostics, which says "paused"), false resumes.
Stepping modes
  lockstep: one step per effort command message (a rejected one too, with the held command), so
      the loop never stalls; the current state is published at start, after every reset, on
      resume and whenever a subscriber matches joint_states before the first command.
  realtime: one step per tick of a steady wall-clock timer (control_period / realtime_factor); a
      tick that starts a whole period or more late is an overrun (counted, throttled warning).
Lockstep contract for a controller
  Answer each joint_states stamp once (the waiting state may arrive twice: at start and on match),
  stamped with that state's header stamp. A command is stale when its stamp is older than
  command_timeout of simulation time at the step it drives (then the effort is 0); a zero stamp or
  one ahead of simulation time counts as sent on arrival. In realtime mode staleness is always
  measured from arrival: the timeout is a watchdog on commands that stop coming.
Time
  Simulation time restarts at 0 on ~/reset (restart_clock_on_reset, default true): nodes on
  use_sim_time then see /clock jump back, as when a bag loops. Their ROS-time timers re-arm from
  the new time (an rclpy 10 ms timer fires at 0.01, 0.02, ... again), tf2 buffers clear on the
  jump, and a duration measured across the reset comes out negative. With false, published time
  runs on across resets (one control period past the last state) and only the physics restarts.
Parameters: node_parameters.py (the keys of params/sim_<robot>.yaml plus the node settings);
`simulator --help` lists them.
"""

from __future__ import annotations

import math
import time
from typing import Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from ilc_msgs.srv import ResetJoints
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool

from ilc_formats import topics
from ilc_formats.joint_state_cdr import CdrFormatError, JointStateReader
from ilc_formats.stamps import serialized_clock, split_seconds, stamp_to_seconds
from ilc_ros.joint_states import JointStateEncoder, read_float64_array
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force, unknown_overrides
from ilc_ros.qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS, topic_qos

from .command_interface import CommandInterface, commands_topic
from .command_lateness import CommandLateness
from .commands import command_time, forward_command_efforts
from .direct_port import DirectPort, NodeHooks, open_direct_port
from .errors import SimulatorInputError
from .node_parameters import (DEFAULT_ROBOT, NODE_NAME, PARAMETERS, SIMULATOR_KEYS,
                              values_in_force)
from .parameters import interface_options, interface_values_in_force, simulator_from_parameters
from .perturbation import describe as describe_perturbation
from .stepping_report import SteppingWindow, reset_targets, stepping_values
from .trajectory_servo import trajectory_servo_port
from .trial_noise_source import describe as describe_noise

WARNING_THROTTLE_SEC = 1.0
DIAGNOSTICS_PERIOD_SEC = 1.0


class SimulatorNode(Node):
    """The simulator as a node.
    ``SimulatorNode(parameter_overrides=[Parameter(...)], context=...)``."""

    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **node_options)  # how ilc_ros.parameters sees the overrides
        self._simulator = None
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()  # bad parameters: leave nothing half-made on the graph
            raise

    # ------------------------------------------------------------------ set-up
    def _set_up(self) -> None:
        values = declare_table(self, PARAMETERS, on_change=self._on_parameter_change)
        # rclpy keeps overrides for undeclared names silently; a typo in a params file should not
        # be.
        self.ignored_parameters = unknown_overrides(self, PARAMETERS)
        if self.ignored_parameters:
            self.get_logger().warning(f"ignoring parameter(s) that are not {NODE_NAME}'s: "
                                      f"{self.ignored_parameters}")
        physics = {name: value for name, value in values.items() if name in SIMULATOR_KEYS}
        physics["stepping_mode"], physics["realtime_factor"] = (values["stepping_mode"],
                                                                values["realtime_factor"])
        self._simulator, _ = simulator_from_parameters(physics)
        simulator = self._simulator
        self.interface = interface_options(values, simulator)
        show_values_in_force(self, PARAMETERS, {**values_in_force(simulator),
                                                **interface_values_in_force(self.interface)})
        self.stepping_mode: str = values["stepping_mode"]
        self.executor_kind: str = values["executor"]
        self.busy_wait: bool = values["busy_wait"]
        self._lockstep = self.stepping_mode == "lockstep"
        self._clock_publish_period = values["clock_publish_period"]
        self._restart_clock_on_reset = values["restart_clock_on_reset"]
        self._overrun_warning_period = values["overrun_warning_period"]
        self._realtime_factor = values["realtime_factor"]
        self._direct_publish_rate = values["joint_states.publish_rate"]
        self._direct: Optional[DirectPort] = None
        if self.get_parameter("use_sim_time").value:
            self.get_logger().warning("use_sim_time is true, but this node is the clock: "
                                      "its stepping timer runs on the steady wall clock "
                                      "regardless")

        # published time = offset + simulation time (see restart_clock_on_reset)
        self._clock_offset = 0.0
        self._last_clock = -math.inf
        self._paused = False
        self._stepped_since_reset = False
        self.step_count = 0           # steps since start (not reset by ~/reset)
        self.overrun_count = 0
        self.missed_tick_count = 0
        self.rejected_command_count = 0
        self.future_stamp_count = 0
        # realtime: the answers to each state on time, late or missed (command_lateness.py)
        self.command_lateness = (None if self._lockstep else
                                 CommandLateness(simulator.time_step, simulator.command_timeout))
        self._next_tick: Optional[float] = None
        self._state_subscribers = 0

        self._encoder = JointStateEncoder(simulator.joint_names, self.interface.state_order,
                                          self.interface.publish_velocity)
        self._command_reader = JointStateReader()
        self._state_publisher = self.create_publisher(
            JointState, topics.JOINT_STATES.name, STATE_QOS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_state_subscriber_matched))
        self._clock_publisher = self.create_publisher(ClockMessage, topics.CLOCK.name, CLOCK_QOS)
        self._diagnostics_publisher = self.create_publisher(DiagnosticArray,
                                                            topics.DIAGNOSTICS.name,
                                                            topic_qos(topics.DIAGNOSTICS))
        # command.interface joint_trajectory_controller: trajectories and the arm's own servo
        self.trajectory_servo = trajectory_servo_port(self, simulator, self.interface, values,
                                                      lambda: self._clock_offset)
        self._command_subscription = self._subscribe_commands()
        self._reset_service = self.create_service(ResetJoints, "~/reset", self._on_reset)
        self._pause_service = self.create_service(SetBool, "~/pause", self._on_pause)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD_SEC,
                                                    self._publish_diagnostics, clock=steady)
        self._diagnostics_window = SteppingWindow(time.monotonic(), 0, 0.0)
        self._callback_seconds = 0.0  # in the stepping callbacks, for /diagnostics
        self._tick_period = simulator.time_step / self._realtime_factor
        self._step_timer = (None if self._lockstep else
                            self.create_timer(self._tick_period, self._on_tick, clock=steady))
        info = simulator.robot_info()
        self.get_logger().info(
            f"{info['robot']} ({self.stepping_mode}, {self.executor_kind} executor"
            f"{', busy wait' if self.busy_wait else ''}): joints "
            f"{info['joint_names']}, commands to {info['actuated_joint_names']}, control period "
            f"{simulator.time_step:g} s x {simulator.substeps} substeps, command timeout "
            f"{simulator.command_timeout:g} s, effort limits {info['effort_limits']}")
        # the one line that says the true arm is not the nominal one
        if simulator.perturbation.active:
            self.get_logger().info(describe_perturbation(simulator.perturbation,
                                                         info["joint_inertia"],
                                                         info["viscous_damping"]))
        if simulator.trial_noise.enabled:
            self.get_logger().info(describe_noise(simulator.trial_noise))
        self._publish_state(force_clock=True)

    def _on_parameter_change(self, name: str, value) -> Optional[str]:
        if name == "clock_publish_period":
            self._clock_publish_period = value
        return None

    # --------------------------------------------------------------- accessors
    @property
    def simulator(self):
        """The physics core; not thread-safe: touch it only from the executor's thread."""
        return self._simulator

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def callback_micros_per_step(self) -> float:
        """Mean wall time of the stepping callback (command read, step, publish) since start, in
        us."""
        return self._callback_seconds / self.step_count * 1e6 if self.step_count else 0.0

    @property
    def published_time(self) -> float:
        """The time on joint_states stamps and /clock."""
        return self._clock_offset + self._simulator.time

    # ---------------------------------------------------------------- commands
    def _subscribe_commands(self):
        """The subscription of command.interface, raw: the bytes are read here instead of a
        message object made per command."""
        if self.trajectory_servo is not None:
            return self.trajectory_servo.subscription
        interface = CommandInterface(self.interface.command_interface)
        if interface is CommandInterface.FORWARD_COMMAND_CONTROLLER:
            self._forward_joints = tuple(self.interface.command_joints)
            return self.create_subscription(
                Float64MultiArray, commands_topic(self.interface.command_controller),
                self._on_forward_command, COMMAND_QOS, raw=True)
        return self.create_subscription(JointState, topics.EFFORT_COMMANDS.name,
                                        self._on_effort_command, COMMAND_QOS, raw=True)

    def _apply_effort_command(self, data: bytes) -> None:
        stamp, names, (_, _, efforts) = self._command_reader.read(data, fields=(2,))
        self._simulator.set_efforts_by_name(names, efforts, self._command_stamp(stamp))
        if self.command_lateness is not None:
            self.command_lateness.command_arrived(stamp)

    def _apply_forward_command(self, data: bytes) -> None:
        # unstamped: sent on arrival (None), in lockstep as in realtime
        joints = self._forward_joints
        efforts = forward_command_efforts(read_float64_array(data), joints)
        self._simulator.set_efforts_by_name(joints, efforts, None)

    def _on_effort_command(self, data: bytes) -> None:
        self._on_command(data, self._apply_effort_command, "effort command")

    def _on_forward_command(self, data: bytes) -> None:
        self._on_command(data, self._apply_forward_command, "forward command")

    def _on_command(self, data: bytes, apply, what: str) -> None:
        """A command of any interface: applied (or rejected whole, the held command staying),
        then, in lockstep, one step."""
        begin = time.perf_counter()
        try:
            apply(data)
        except (SimulatorInputError, CdrFormatError) as error:
            self.rejected_command_count += 1
            self.get_logger().warning(f"{what} rejected: {error}",
                                      throttle_duration_sec=WARNING_THROTTLE_SEC)
        if self._lockstep and not self._paused:
            self._step_and_publish()
            self._callback_seconds += time.perf_counter() - begin

    def _command_stamp(self, header_stamp) -> Optional[float]:
        """Simulation time a command counts as sent at; None = on arrival (command_time)."""
        when = command_time(stamp_to_seconds(header_stamp), lockstep=self._lockstep,
                            clock_offset=self._clock_offset,
                            simulation_time=self._simulator.time)
        if when.future_warning:
            self.future_stamp_count += 1
            self.get_logger().warning(when.future_warning,
                                      throttle_duration_sec=WARNING_THROTTLE_SEC)
        return when.sent

    # ---------------------------------------------------------------- stepping
    def _on_tick(self) -> None:
        if self._paused:
            return
        begin = time.perf_counter()
        now = time.monotonic()
        if self._next_tick is None:
            self._next_tick = now
        lateness = now - self._next_tick
        if lateness >= self._tick_period:
            # rcl timers skip the ticks they missed; so does simulation time, relative to wall
            # time.
            missed = int(lateness // self._tick_period)
            self.overrun_count += 1
            self.missed_tick_count += missed
            self._next_tick += (missed + 1) * self._tick_period
            self.get_logger().warning(
                f"realtime overrun: step started {lateness * 1e3:.2f} ms late "
                f"({missed} tick(s) of {self._tick_period * 1e3:.3f} ms lost; "
                f"{self.overrun_count} overruns so far)",
                throttle_duration_sec=self._overrun_warning_period or None)
        else:
            self._next_tick += self._tick_period
        self._step_and_publish()
        self._callback_seconds += time.perf_counter() - begin

    def _step_and_publish(self) -> None:
        if self.trajectory_servo is not None:
            self.trajectory_servo.before_step()  # the servo's efforts for this step
        self._simulator.step()
        self.step_count += 1
        self._stepped_since_reset = True
        self._publish_state()

    def _publish_state(self, force_clock: bool = False) -> None:
        try:
            self._publish_state_now(force_clock)
        except Exception:
            # Whoever owns the context (a test, a program embedding the node) may shut it down
            # while a callback runs: the publishers are gone with it. (The EventsExecutor would log
            # anything raised here as FATAL.)
            if self.context.ok():
                raise

    def _publish_state_now(self, force_clock: bool) -> None:
        sample = self._simulator.state()
        now = self._clock_offset + sample.time
        if force_clock or now - self._last_clock >= self._clock_publish_period - 1e-12:
            # Nobody listening, nothing to serialize: the next listener gets the next step's time.
            if self._clock_publisher.get_subscription_count():
                self._last_clock = now
                self._clock_publisher.publish(serialized_clock(now))
        if self.command_lateness is not None:
            self.command_lateness.state_published(split_seconds(now))
        # Driven directly, joint_states are for observers only: with none matched (volatile) the
        # message would reach no one, and encoding it costs the controller's loop (direct_port.py).
        if self._direct is None or self._state_publisher.get_subscription_count():
            self._state_publisher.publish(self._encoder.encode(now, sample))

    def _on_state_subscriber_matched(self, info) -> None:
        # The count, not current_count_change: the EventsExecutor reports the change as 0.
        joined = info.current_count > self._state_subscribers
        self._state_subscribers = info.current_count
        # Only while the loop waits for its first command: later, an extra state would put a second
        # command/state pair in flight for good.
        if (joined and self._lockstep and not self._paused and not self._stepped_since_reset
                and self._direct is None):
            self._publish_state(force_clock=True)

    # ---------------------------------------------------------------- services
    def _on_reset(self, request: ResetJoints.Request,
                  response: ResetJoints.Response) -> ResetJoints.Response:
        response.success, response.message = self.reset_joints(
            request.joint_names, request.positions, request.velocities)
        response.state = self._encoder.message(self.published_time, self._simulator.state())
        return response

    def reset_joints(self, names: Sequence[str], positions: Sequence[float],
                     velocities: Sequence[float] = ()) -> Tuple[bool, str]:
        """What ~/reset does (and the direct port's reset): (success, the message)."""
        try:
            targets, speeds = reset_targets(names, positions, velocities)
            elapsed = self._simulator.time
            self._simulator.reset(targets or None, speeds)
        except SimulatorInputError as error:
            self.get_logger().warning(str(error))
            return False, str(error)
        if not self._restart_clock_on_reset:
            # One period on, so that the reset state's stamp is new to a controller deduplicating
            # by stamp.
            self._clock_offset += elapsed + self._simulator.time_step
        self._last_clock = -math.inf
        self._stepped_since_reset = False
        if self.command_lateness is not None:
            self.command_lateness.new_epoch()  # the reset state is the next epoch's first
        if self.trajectory_servo is not None:
            self.trajectory_servo.hold_current()  # as the controller on activation
        state = self._simulator.state()
        if not self._paused:
            self._publish_state(force_clock=True)
        return True, (f"reset to {dict(zip(state.names, state.positions.tolist()))} at t = "
                      f"{self.published_time:g} s")

    # ---------------------------------------------------------------- a controller in-process
    @property
    def can_be_driven_directly(self) -> bool:
        """In lockstep with effort commands (not realtime, not trajectories)."""
        return self._lockstep and self.trajectory_servo is None

    def direct_port(self) -> DirectPort:
        """The simulator as the hardware of a controller in this process (direct_port.py): from
        now on it steps when that controller's loop says, and listens to no command topic."""
        if self._direct is None:
            self._direct = open_direct_port(self, NodeHooks(
                self._simulator, lambda: self.published_time, self._command_stamp,
                self._step_directly, self.reset_joints, lambda: self._paused,
                lambda: self.destroy_subscription(self._command_subscription)),
                self._direct_publish_rate)
        return self._direct

    def _step_directly(self, publish: bool) -> None:
        begin = time.perf_counter()
        self._simulator.step()
        self.step_count += 1
        self._stepped_since_reset = True
        if publish:
            self._publish_state()
        self._callback_seconds += time.perf_counter() - begin

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        was_paused, self._paused = self._paused, bool(request.data)
        response.success = True
        response.message = (f"{'paused' if self._paused else 'running'} "
                            f"at t = {self.published_time:g} s"
                            + ("" if was_paused != self._paused else " (unchanged)"))
        if was_paused and not self._paused:
            self._next_tick = None  # the pause is no overrun
            if self._lockstep:
                self._publish_state(force_clock=True)  # the loop waits for a state to answer
        return response

    # ------------------------------------------------------------- diagnostics
    def _publish_diagnostics(self) -> None:
        if not self.context.ok():
            return
        rejected = self.rejected_command_count + (
            self.trajectory_servo.rejected_count if self.trajectory_servo is not None else 0)
        values, self._diagnostics_window = stepping_values(
            self._diagnostics_window, steps=self.step_count,
            callback_seconds=self._callback_seconds, overruns=self.overrun_count,
            missed_ticks=self.missed_tick_count, rejected_commands=rejected,
            stepping_mode=self.stepping_mode, paused=self._paused,
            sim_time=self.published_time, time_step=self._simulator.time_step)
        if self.command_lateness is not None:
            values.update(self.command_lateness.diagnostic_values())
        status = DiagnosticStatus(name=f"{self.get_name()}: stepping",
                                  hardware_id=self._simulator.spec.name)
        status.level = DiagnosticStatus.WARN if self.overrun_count else DiagnosticStatus.OK
        status.message = ("paused" if self._paused else
                          f"{self.stepping_mode}, {values['steps_per_wall_second']:.0f} steps/s")
        status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        try:
            self._diagnostics_publisher.publish(message)
        except Exception:
            if self.context.ok():  # see _publish_state
                raise

    # ---------------------------------------------------------------- shutdown
    def close(self) -> None:
        """Close the PyBullet client (idempotent)."""
        if self._simulator is not None:
            self._simulator.close()

    def destroy_node(self):
        self.close()
        return super().destroy_node()


PROGRAM = NodeProgram(
    "simulator",
    "The PyBullet simulator node: applies effort commands, publishes sensor_msgs/JointState, "
    "/clock and\n"
    f"/diagnostics, resets on ~/reset. Started without parameters it simulates the default "
    "robot,\n"
    f"{DEFAULT_ROBOT} (the geared arm of De Luca, Paesano, Ulivi 1989); "
    "params/sim_<robot>.yaml choose others.",
    (SimulatorNode,), (PARAMETERS,))
main = main_for(PROGRAM)
