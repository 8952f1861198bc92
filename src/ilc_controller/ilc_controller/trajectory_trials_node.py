"""ROS 2 node ``ilc_trajectory_trials``: ILC trials on a position-controlled arm through an
EXTERNAL joint_trajectory_controller (JTC), learning on its reference (De Luca & Ulivi 1992's mu).

Many arms (UR, xArm, Franka in position mode) take only a trajectory: their own servo closes the
loop, so the memory is an offset mu on the position reference, and each trial is the reference
q_d plus mu sent as ONE trajectory_msgs/JointTrajectory (trajectory_points.py: positions and
velocities of the spline of q_d + mu every trajectory.point_period s), stamped to start at an
exact time on the robot's clock (the last joint_states stamp + trajectory.start_lead).

Topics
  joint_states (sub, sensor_msgs/JointState, raw): the robot's state, stamped with its time
      (joint_state_broadcaster's order; joints beyond ``joints`` ignored).
  <trajectory.controller>/joint_trajectory (pub, trajectory_msgs/JointTrajectory, reliable,
      volatile, depth 10, as JTC subscribes): the trial's trajectory, the reset's move, and an
      empty one on an abort (JTC: stop and hold).
  trial_finished (pub, ilc_msgs/TrialFinished, transient local): the bag and the outcome.
Services
  ~/run_trial, ~/abort_trial (std_srvs/Trigger).
Clients
  learner.service (ilc_msgs/GetNextMemory), reset.service (ilc_msgs/ResetJoints, reset.mode
  service).

Each trial's bag (ilc_core.trial_bag) holds the reference q_d, the recorded joint_states resampled
onto the reference's grid (stamps on the robot's clock from the trajectory's start), the memory
mu applied, and the JointTrajectory sent, on its topic; it has no efforts (the JTC's are not
known here). The sequence is trajectory_trial.py's TrajectoryTrials (no rclpy); this node is its
port. Parameters: trajectory_parameters.py (``trajectory_trials --help``).
"""

from __future__ import annotations

import collections
import functools
from typing import Sequence

from builtin_interfaces.msg import Duration, Time
from ilc_msgs.msg import TrialFinished
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ilc_formats import topics
from ilc_formats.joint_state_cdr import JointStateReader
from ilc_formats.stamps import NANOSECONDS, split_nanoseconds, to_nanoseconds
from ilc_ros.messages import duration_message
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, unknown_overrides
from ilc_ros.qos import COMMAND_QOS, STATE_QOS, topic_qos

from .bag_writer import BagWriter
from .bags import finished_message, write_bag
from .trajectory_parameters import (NODE_NAME, PARAMETERS, build_runner_config,
                                    configuration_table, configuration_tables)
from .trajectory_points import PlannedTrajectory, trajectory_cdr
from .trajectory_trial import TrajectoryPhase, TrajectoryTrials
from .trial_services import TrialServiceClients, answer_trigger
from .trial_port import Severity, log_line

TICK_SEC = 0.02
FINISHED_HISTORY = 100
TRAJECTORY_QOS = COMMAND_QOS  # reliable, volatile, keep last 10: what JTC's subscription takes


def trajectory_message(trajectory: PlannedTrajectory) -> JointTrajectory:
    message = JointTrajectory(joint_names=list(trajectory.joint_names))
    sec, nanosec = split_nanoseconds(trajectory.start_ns)
    message.header.stamp = Time(sec=sec, nanosec=nanosec)
    for t, positions, velocities in zip(trajectory.times, trajectory.positions,
                                        trajectory.velocities):
        sec, nanosec = split_nanoseconds(int(round(float(t) * NANOSECONDS)))
        message.points.append(JointTrajectoryPoint(
            positions=positions.tolist(), velocities=velocities.tolist(),
            time_from_start=Duration(sec=sec, nanosec=nanosec)))
    return message


class TrajectoryTrialsNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **node_options)
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()
            raise

    def _set_up(self) -> None:
        source = f"node {self.get_fully_qualified_name()}"
        values = declare_table(self, PARAMETERS)
        configured = configuration_table(values, source)
        values.update(declare_table(self, configured))
        ignored = unknown_overrides(self, PARAMETERS + configured)
        if ignored:
            self.get_logger().warning(f"ignoring parameter(s) that are not {NODE_NAME}'s: "
                                      f"{ignored}")
        self.config = build_runner_config(values, source, checked=True)
        s = self.config.settings
        self._reader = JointStateReader()
        self._trajectory_publisher = self.create_publisher(JointTrajectory, s.trajectory_topic,
                                                           TRAJECTORY_QOS)
        self._finished_publisher = self.create_publisher(
            TrialFinished, topics.TRIAL_FINISHED_TOPIC.name,
            topic_qos(topics.TRIAL_FINISHED_TOPIC))
        self.finished: collections.deque = collections.deque(maxlen=FINISHED_HISTORY)
        self.sent: collections.deque = collections.deque(maxlen=FINISHED_HISTORY)
        self._bag_writer = BagWriter(write=functools.partial(write_bag,
                                                             compression=s.compression))
        self._trial_services = TrialServiceClients(
            self, s.learner_service, s.reset_service if s.reset_mode == "service" else None)
        self.runner = TrajectoryTrials(self.config, self, self._bag_writer,
                                       self.get_fully_qualified_name())
        self._trial_services.serve(self.runner)
        self.create_subscription(JointState, topics.JOINT_STATES.name, self._on_state, STATE_QOS,
                                 raw=True)
        self.create_service(Trigger, "~/run_trial", self._on_run_trial)
        self.create_service(Trigger, "~/abort_trial", self._on_abort_trial)
        self.create_timer(TICK_SEC, self._on_tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        reference = self.config.reference
        self.get_logger().info(
            f"trajectories of {list(s.joints)} to "
            f"{self.resolve_topic_name(s.trajectory_topic)} (a point every "
            f"{s.point_period:g} s, started {s.start_lead:g} s after the last joint state); "
            f"reference: {reference.description or values['reference.type']} "
            f"({reference.n_samples} samples at {s.sample_period:g} s); reset: {s.reset_mode}; "
            f"learner {s.learner_service} (fallback {s.learner_fallback}); bags in "
            f"{s.directory}; {s.trial_count} trial(s) from start-up")

    @property
    def phase(self) -> TrajectoryPhase:
        return self.runner.phase

    def on_shutdown(self) -> None:
        self.runner.shutdown()

    def destroy_node(self):
        writer = getattr(self, "_bag_writer", None)
        if writer is not None:
            writer.close()
        return super().destroy_node()

    # ------------------------------------------------------------------ the runner's port
    def request_memory(self, trial_index: int, joint_names: Sequence[str], timeout: float) -> None:
        self._trial_services.request_memory(trial_index, joint_names, timeout)

    def request_reset(self, joint_names: Sequence[str], positions: Sequence[float],
                      timeout: float) -> None:
        self._trial_services.request_reset(joint_names, positions, timeout)

    def cancel_request(self) -> None:
        self._trial_services.cancel()  # a late answer is ignored

    def send_trajectory(self, trajectory: PlannedTrajectory) -> bytes:
        message = trajectory_message(trajectory)
        self._trajectory_publisher.publish(message)
        self.sent.append(message)
        return trajectory_cdr(trajectory)

    def stop_trajectory(self) -> None:
        message = JointTrajectory(joint_names=list(self.config.settings.joints))
        self._trajectory_publisher.publish(message)  # no points: JTC stops and holds
        self.sent.append(message)

    def publish_trial_finished(self, recording, path) -> None:
        message = finished_message(TrialFinished, duration_message, recording, path,
                                   self.get_clock().now().to_msg())
        self._finished_publisher.publish(message)
        self.finished.append(message)

    def log(self, severity: Severity, text: str) -> None:
        log_line(self.get_logger(), severity, text)

    # ------------------------------------------------------------------ callbacks
    def _on_state(self, data: bytes) -> None:
        stamp, names, (positions, velocities, _) = self._reader.read(data, fields=(0, 1))
        sec, nanosec = stamp
        self.runner.on_state(to_nanoseconds(sec, nanosec), names, positions, velocities)

    def _on_tick(self) -> None:
        self._trial_services.poll()
        self.runner.tick()

    def _on_run_trial(self, request, response):
        return answer_trigger(response, self.runner.start_trial)

    def _on_abort_trial(self, request, response):
        return answer_trigger(response, self.runner.abort_by_operator)


PROGRAM = NodeProgram(
    "trajectory_trials",
    "ILC trials on a position-controlled arm through an external joint_trajectory_controller:\n"
    "before each trial it asks the learner for the memory mu (a position-reference offset),\n"
    "brings the arm to the reference's start (reset.mode), sends q_d + mu as one JointTrajectory\n"
    "stamped to start on the robot's clock, records joint_states onto the reference's grid, "
    "writes\nthe trial's bag and announces it on trial_finished. joints, sample_period and "
    "reference.type\nare required (params/trajectory_trials_<robot>.yaml).",
    (TrajectoryTrialsNode,), (PARAMETERS, *configuration_tables()))
main = main_for(PROGRAM)
