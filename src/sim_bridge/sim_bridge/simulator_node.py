"""ROS 2 node around ``ArmSimulator``: effort commands in, joint states and /clock out.

Topics
  effort_commands (sub, sensor_msgs/JointState): name + effort, any order, any subset of the
      actuated joints; position/velocity are ignored. A bad command (unknown joint, NaN/inf,
      lengths that differ, a joint twice) is rejected whole with a throttled warning; the held
      command stays.
  joint_states (pub, sensor_msgs/JointState): every joint of the robot in a fixed order (an
      elastic arm: links joint1, joint2, then motors motor1, motor2), measured position and
      velocity, the effort that really acted; header.stamp = simulation time.
  /clock (pub, rosgraph_msgs/Clock): simulation time, every step or every ``clock_publish_period``
      (not serialized at all while nobody subscribes).
  /diagnostics (pub, diagnostic_msgs/DiagnosticArray): once a wall second: steps, steps per
      second, real time factor, wall time per step in the stepping callback, overruns, rejected
      commands.
Services
  ~/reset (ilc_msgs/srv/ResetJoints): exact reset to a configuration; returns the state after it.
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
from typing import Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from ilc_msgs.srv import ResetJoints
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rosgraph_msgs.msg import Clock as ClockMessage
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from ilc_formats import topics
from ilc_formats.joint_state_cdr import CdrFormatError, JointStateReader
from ilc_formats.stamps import serialized_clock, stamp_to_seconds
from ilc_ros.joint_states import JointStateEncoder
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force, unknown_overrides
from ilc_ros.qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS, topic_qos

from .errors import SimulatorInputError
from .node_parameters import (DEFAULT_ROBOT, NODE_NAME, PARAMETERS, SIMULATOR_KEYS,
                              values_in_force)
from .parameters import simulator_from_parameters
from .perturbation import describe as describe_perturbation

WARNING_THROTTLE_SEC = 1.0
DIAGNOSTICS_PERIOD_SEC = 1.0
FUTURE_STAMP_TOLERANCE = 1e-6  # s: header stamps are rounded to ns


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
        show_values_in_force(self, PARAMETERS, values_in_force(simulator))
        self.stepping_mode: str = values["stepping_mode"]
        self.executor_kind: str = values["executor"]
        self.busy_wait: bool = values["busy_wait"]
        self._lockstep = self.stepping_mode == "lockstep"
        self._clock_publish_period = values["clock_publish_period"]
        self._restart_clock_on_reset = values["restart_clock_on_reset"]
        self._overrun_warning_period = values["overrun_warning_period"]
        self._realtime_factor = values["realtime_factor"]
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
        self._next_tick: Optional[float] = None
        self._state_subscribers = 0

        self._encoder = JointStateEncoder(simulator.joint_names)
        self._command_reader = JointStateReader()
        self._state_publisher = self.create_publisher(
            JointState, topics.JOINT_STATES.name, STATE_QOS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_state_subscriber_matched))
        self._clock_publisher = self.create_publisher(ClockMessage, topics.CLOCK.name, CLOCK_QOS)
        self._diagnostics_publisher = self.create_publisher(DiagnosticArray,
                                                            topics.DIAGNOSTICS.name,
                                                            topic_qos(topics.DIAGNOSTICS))
        # raw: the bytes, read by _command_reader, instead of a JointState object per command
        self._command_subscription = self.create_subscription(
            JointState, topics.EFFORT_COMMANDS.name, self._on_effort_command, COMMAND_QOS,
            raw=True)
        self._reset_service = self.create_service(ResetJoints, "~/reset", self._on_reset)
        self._pause_service = self.create_service(SetBool, "~/pause", self._on_pause)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diagnostics_timer = self.create_timer(DIAGNOSTICS_PERIOD_SEC,
                                                    self._publish_diagnostics, clock=steady)
        self._diagnostics_window = (time.monotonic(), 0.0, 0, 0.0)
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
    def _on_effort_command(self, data: bytes) -> None:
        begin = time.perf_counter()
        try:
            stamp, names, (_, _, efforts) = self._command_reader.read(data, fields=(2,))
            self._simulator.set_efforts_by_name(names, efforts, self._command_stamp(stamp))
        except (SimulatorInputError, CdrFormatError) as error:
            self.rejected_command_count += 1
            self.get_logger().warning(f"effort command rejected: {error}",
                                      throttle_duration_sec=WARNING_THROTTLE_SEC)
        if self._lockstep and not self._paused:
            self._step_and_publish()
            self._callback_seconds += time.perf_counter() - begin

    def _command_stamp(self, header_stamp) -> Optional[float]:
        """Simulation time a command counts as sent at; None = on arrival.

        Lockstep: the header stamp, so a command computed from an old state goes stale as it would
        on a real bus; unstamped (0) or future stamps (a controller not on /clock) count as
        arrival. Realtime: always arrival, so the timeout is a watchdog on commands that stop
        coming.
        """
        if not self._lockstep:
            return None
        stamp = stamp_to_seconds(header_stamp)
        if stamp == 0.0:
            return None
        stamp -= self._clock_offset
        if stamp > self._simulator.time + FUTURE_STAMP_TOLERANCE:
            self.future_stamp_count += 1
            self.get_logger().warning(
                f"effort command stamped {stamp + self._clock_offset:.6f} s, "
                f"ahead of simulation time {self.published_time:.6f} s "
                "(is the controller on /clock, use_sim_time?): taken as sent now",
                throttle_duration_sec=WARNING_THROTTLE_SEC)
            return None
        return stamp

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
        self._state_publisher.publish(self._encoder.encode(now, sample))

    def _on_state_subscriber_matched(self, info) -> None:
        # The count, not current_count_change: the EventsExecutor reports the change as 0.
        joined = info.current_count > self._state_subscribers
        self._state_subscribers = info.current_count
        # Only while the loop waits for its first command: later, an extra state would put a second
        # command/state pair in flight for good.
        if joined and self._lockstep and not self._paused and not self._stepped_since_reset:
            self._publish_state(force_clock=True)

    # ---------------------------------------------------------------- services
    def _on_reset(self, request: ResetJoints.Request,
                  response: ResetJoints.Response) -> ResetJoints.Response:
        names = list(request.joint_names)
        try:
            if len(request.positions) != len(names):
                raise SimulatorInputError(f"reset: {len(names)} joint_names "
                                          f"but {len(request.positions)} positions")
            if len(request.velocities) not in (0, len(names)):
                raise SimulatorInputError(f"reset: {len(names)} joint_names "
                                          f"but {len(request.velocities)} "
                                          "velocities (give none for zero)")
            positions = dict(zip(names, request.positions))
            velocities = dict(zip(names, request.velocities)) if len(request.velocities) else None
            if len(set(names)) != len(names):
                raise SimulatorInputError(f"reset: a joint is named twice in {names}")
            elapsed = self._simulator.time
            self._simulator.reset(positions or None, velocities)
        except SimulatorInputError as error:
            response.success = False
            response.message = str(error)
            response.state = self._encoder.message(self.published_time, self._simulator.state())
            self.get_logger().warning(str(error))
            return response
        if not self._restart_clock_on_reset:
            # One period on, so that the reset state's stamp is new to a controller deduplicating
            # by stamp.
            self._clock_offset += elapsed + self._simulator.time_step
        self._last_clock = -math.inf
        self._stepped_since_reset = False
        state = self._simulator.state()
        response.success = True
        response.message = f"reset to {dict(zip(state.names, state.positions.tolist()))} at t = " \
                           f"{self.published_time:g} s"
        response.state = self._encoder.message(self.published_time, state)
        if not self._paused:
            self._publish_state(force_clock=True)
        return response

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
        wall, sim_time, steps, busy = (time.monotonic(), self.published_time, self.step_count,
                                       self._callback_seconds)
        last_wall, _, last_steps, last_busy = self._diagnostics_window
        self._diagnostics_window = (wall, sim_time, steps, busy)
        rate = (steps - last_steps) / max(wall - last_wall, 1e-9)
        # Wall time per step in the stepping callback (command read, step, publish): with the rate,
        # what share of a lockstep loop the simulator itself takes.
        callback_micros = ((busy - last_busy) / (steps - last_steps) * 1e6 if steps > last_steps
                           else 0.0)
        status = DiagnosticStatus(name=f"{self.get_name()}: stepping",
                                  hardware_id=self._simulator.spec.name)
        status.level = DiagnosticStatus.WARN if self.overrun_count else DiagnosticStatus.OK
        status.message = "paused" if self._paused else f"{self.stepping_mode}, {rate:.0f} steps/s"
        values = {"stepping_mode": self.stepping_mode, "paused": self._paused,
                  "sim_time": sim_time, "steps": steps, "steps_per_wall_second": round(rate, 1),
                  "real_time_factor": round(rate * self._simulator.time_step, 4),
                  "callback_us_per_step": round(callback_micros, 1),
                  "overruns": self.overrun_count, "missed_ticks": self.missed_tick_count,
                  "rejected_commands": self.rejected_command_count}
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
