"""The controller's update loop over a direct hardware port, without ROS: a lockstep robot of two
unit inertias driven by DirectDrive (read the state, the runner's command written, one step)
records the same trial, to the last bit, as the same robot answered state by state over
serialized joint states (the topics' path), its joint_states bytes included; a paused robot is
not stepped, a reset it refuses aborts the trial; hardware.port direct is refused without a
robot in the process."""

import types

import numpy as np
import pytest

from ilc_controller.direct_drive import DirectDrive
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.hardware_port import (HardwarePortKind, JointReading, ResetOutcome,
                                          hardware_port_kind)
from ilc_controller.trial_loop import Phase
from ilc_controller.trial_runner import TrialRunner
from ilc_core import trajectories
from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE
from ilc_formats.joint_state_cdr import JointStateWriter
from ilc_formats.parameter_files import ParameterError

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 0.01, 10_000_000
START = np.array([0.0, -0.8])
REFERENCE = trajectories.quintic_point_to_point(JOINTS, START, np.array([0.2, -0.6]), 0.15, 0.2,
                                                PERIOD)
N = REFERENCE.n_samples


class Robot:
    """Two unit inertias stepped one period per step (semi-implicit Euler); efforts = the
    command. As a HardwarePort (direct) or as serialized states (topics)."""

    def __init__(self):
        self.q, self.qd, self.effort = np.array([0.1, -0.7]), np.zeros(2), np.zeros(2)
        self.t_ns, self.steps, self.paused, self.refuse = 5 * PERIOD_NS, 0, False, ""
        self.commands = []
        self._writer = JointStateWriter(JOINTS, (2, 2, 2))

    # HardwarePort
    def read_state(self):
        return JointReading(self.t_ns, JOINTS, self.q.copy(), self.qd.copy(), self.effort.copy())

    def write_command(self, stamp_ns, names, efforts):
        assert list(names) == list(JOINTS) and stamp_ns == self.t_ns  # the state it answers
        self.commands.append(stamp_ns)
        self.effort = np.array(efforts, dtype=float)

    def step(self):
        self.qd = self.qd + self.effort * PERIOD
        self.q = self.q + self.qd * PERIOD
        self.t_ns += PERIOD_NS
        self.steps += 1

    def can_step(self):
        return not self.paused

    def reset(self, names, positions):
        if self.refuse:
            return ResetOutcome(False, self.refuse, self.read_state())
        self.q, self.qd, self.effort, self.t_ns = (np.array(positions, dtype=float), np.zeros(2),
                                                   np.zeros(2), 0)
        return ResetOutcome(True, "reset", self.read_state())

    # topics
    def message(self):
        return self._writer.write(*divmod(self.t_ns, 10 ** 9), self.q, self.qd, self.effort)


class Port:
    """The node's side: commands to the drive (direct) or to the robot, then a step (topics)."""

    def __init__(self, controller, robot):
        self.controller, self.robot, self.drive = controller, robot, None
        self.finished, self.reset_requests = [], []

    def controller_for_trial(self, k):
        return self.controller

    def request_memory(self, k, names, timeout):
        pass

    def request_reset(self, names, positions, timeout):
        self.reset_requests.append((list(names), list(positions)))
        if self.drive is not None:
            self.drive.request_reset(names, positions)

    def cancel_request(self):
        if self.drive is not None:
            self.drive.cancel_reset()

    def publish_command(self, stamp, command):
        if self.drive is not None:
            self.drive.write_command(stamp, command)
        else:
            self.robot.write_command(stamp[0] * 10 ** 9 + stamp[1], JOINTS, command)
            self.robot.step()

    def publish_signals(self, loop, n, stamp):
        pass

    def publish_memory_played(self, memory, stamp_ns):
        pass

    def publish_trial_finished(self, recording, path):
        self.finished.append(recording)

    def log(self, severity, text):
        pass

    def ros_time_ns(self):
        return 1


class Writer:
    def __init__(self):
        self.jobs = []

    def submit(self, job):
        self.jobs.append(job)

    def collect(self):
        return []

    def close(self):
        pass


def runner_on(robot, direct):
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[400.0, 400.0], kd=[40.0, 40.0])
    settings = types.SimpleNamespace(
        joints=JOINTS, actuated_joints=JOINTS, sample_period=PERIOD, injection="effort",
        controller_type="joint_pd", trial_count=0, first_index=1, start_delay=0.0,
        directory="/nowhere", storage="mcap", publish_signals=False, reset_mode="service",
        reset_timeout=5.0, learner_timeout=1.0, learner_fallback="zero", state_timeout=0.5,
        max_position_error=None, excitation=None, between_trials="hold")
    controller = types.SimpleNamespace(settings=settings, law=law, reference=REFERENCE,
                                       values={"reference.type": "quintic"})
    port, writer = Port(controller, robot), Writer()
    runner = TrialRunner(controller, port, writer, "/ilc_controller", clock=lambda: 0.0)
    drive = None
    if direct:
        drive = port.drive = DirectDrive(robot, JOINTS)
        drive.attach(runner)
    return runner, drive, writer


def direct_trial(robot):
    runner, drive, writer = runner_on(robot, direct=True)
    runner.start_trial()
    runner.learner_answered(False, None, "nothing learned yet")  # zeros
    assert runner.phase is Phase.RESETTING
    for _ in range(100):
        drive.run()
        if runner.phase is Phase.WRITING:
            break
    return runner, drive, writer


def test_the_direct_loop_records_the_trial_the_topics_record_to_the_last_bit():
    robot = Robot()
    runner, drive, writer = direct_trial(robot)
    [job] = writer.jobs
    direct = job.recording
    assert direct.outcome == OUTCOME_COMPLETE and direct.n_recorded == N
    assert robot.steps == drive.steps == N and len(robot.commands) == N  # one step per command
    # the same robot over serialized states: the reset answered with its state, then each state
    over_topics = Robot()
    runner, _, writer = runner_on(over_topics, direct=False)
    runner.start_trial()
    runner.learner_answered(False, None, "nothing learned yet")
    over_topics.reset(JOINTS, START)
    state = over_topics.message()
    runner.on_state(state)  # the reset state, published before the service answers
    runner.reset_done(0, state)
    for _ in range(2 * N):
        if runner.phase is not Phase.RUNNING:
            break
        runner.on_state(over_topics.message())
    topics = writer.jobs[0].recording
    for name in ("stamps_ns", "position", "velocity", "feedback_effort", "command"):
        np.testing.assert_array_equal(getattr(direct, name), getattr(topics, name), name)
    assert direct.joint_states_raw == topics.joint_states_raw  # serialized from the arrays
    assert direct.extra_custom_data == topics.extra_custom_data


def test_a_paused_robot_is_not_stepped_and_goes_on_when_resumed():
    robot = Robot()
    runner, drive, _ = runner_on(robot, direct=True)
    runner.start_trial()
    runner.learner_answered(False, None, "nothing learned yet")
    robot.paused = True
    drive.run()  # the reset, and sample 0's command written
    assert runner.phase is Phase.RUNNING and robot.steps == 0 and len(robot.commands) == 1
    assert drive.run() == 0 and robot.steps == 0
    robot.paused = False
    for _ in range(100):
        if runner.phase is not Phase.RUNNING:
            break
        drive.run()
    assert robot.steps == N and runner.phase is Phase.WRITING


def test_a_reset_the_robot_refuses_aborts_the_trial_and_nothing_steps():
    robot = Robot()
    robot.refuse = "reset: joint joint9 unknown"
    runner, drive, writer = direct_trial(robot)
    recording = writer.jobs[0].recording
    assert recording.outcome == OUTCOME_ABORTED and "joint9" in recording.abort_reason
    assert robot.steps == 0


def test_hardware_port_direct_needs_a_robot_in_the_process():
    assert hardware_port_kind("", composed=True, source="s") is HardwarePortKind.DIRECT
    assert hardware_port_kind("", composed=False, source="s") is HardwarePortKind.TOPICS
    assert hardware_port_kind("topics", composed=True, source="s") is HardwarePortKind.TOPICS
    with pytest.raises(ParameterError, match="sim_and_controller"):
        hardware_port_kind("direct", composed=False, source="s")
    with pytest.raises(ParameterError, match="one of"):
        hardware_port_kind("dds", composed=True, source="s")
