"""The controller's trial sequence without ROS: TrialRunner driven through a fake port (what the
node would publish, request and log) against a lockstep robot of two unit inertias, which steps one
period each time a command answers its state. Every reset mode runs a whole trial; a silent learner
under wait, hold and zero (and with a memory on the topic), a refused memory, a reset that fails
or stays silent, the watchdog, the operator, the shutdown and a bag that cannot be written end the
trial the way the node announces it; states received during the reset are the next samples; and a
call in a phase that has no transition for it raises."""

import dataclasses
import errno
import os
import pathlib
import time
import types
from collections import defaultdict
from typing import Optional

import numpy as np
import pytest

from ilc_controller.bag_writer import BagWriter, WrittenBag
from ilc_controller.bags import BagNotWritten, write_bag
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.trial_loop import Phase
from ilc_controller.trial_phases import TRANSITIONS, IllegalTransition, PhaseMachine
from ilc_controller.trial_port import Answer, Severity
from ilc_controller.trial_runner import TrialRunner
from ilc_core import trajectories
from ilc_core.memory_message import build_memory_message
from ilc_core.trial import Memory, MemoryProvenance
from ilc_core.trial_bag import OUTCOME_ABORTED, OUTCOME_COMPLETE, read_trial_bag
from ilc_formats.joint_state_cdr import JointStateWriter
from ilc_formats.stamps import split_nanoseconds, to_nanoseconds

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 0.01, 10_000_000
START, FINAL = np.array([0.0, -0.8]), np.array([0.2, -0.6])
REFERENCE = trajectories.quintic_point_to_point(JOINTS, START, FINAL, 0.15, 0.2, PERIOD)  # 21
N = REFERENCE.n_samples
NODE = "/test/ilc_controller"
LEARNER, RESET = "/ilc_learner/get_next_memory", "/sim_bridge/reset"
ROBOT_START_NS = 7_000_000_000  # the robot's clock before the reset (which restarts it at 0)
# plain Python objects for the message types: the packing does not care (no ROS here)
PLAIN_MESSAGES = defaultdict(lambda: types.SimpleNamespace)


@dataclasses.dataclass(frozen=True)
class Settings:
    """The ControllerSettings fields the runner reads (settings.py builds the node's)."""

    joints: tuple = JOINTS
    actuated_joints: tuple = JOINTS
    sample_period: float = PERIOD
    injection: str = "effort"
    controller_type: str = "joint_pd"
    trial_count: int = 0
    first_index: int = 1
    start_delay: float = 0.0
    directory: str = "/nowhere/trials"
    storage: str = "mcap"
    publish_signals: bool = True
    reset_mode: str = "service"
    reset_timeout: float = 5.0
    move_duration: float = 0.2
    settle_time: float = 0.1
    learner_timeout: float = 0.3
    learner_fallback: str = "zero"
    state_timeout: float = 0.5
    max_position_error: Optional[np.ndarray] = None
    excitation: object = None
    between_trials: str = "hold"


@dataclasses.dataclass(frozen=True)
class Built:
    """What settings.build_controller gives the node: settings, law, reference, values."""

    settings: Settings
    law: FeedbackLaw
    reference: trajectories.Reference = REFERENCE
    values: dict = dataclasses.field(default_factory=lambda: {"reference.type": "quintic"})


class Clock:
    def __init__(self):
        self.now = 1000.0

    def __call__(self):
        return self.now


class LockstepRobot:
    """Two unit inertias: a command stamped with the current state's stamp steps them one period
    (semi-implicit Euler); until then the same state is published again."""

    def __init__(self, position=START):
        self.q, self.qd = np.array(position, dtype=float), np.zeros(2)
        self.t_ns = ROBOT_START_NS
        self.lockstep = True
        self.last_command = np.zeros(2)
        self._writer = JointStateWriter(JOINTS, (2, 2, 0))

    def state(self) -> bytes:
        return self._writer.write(*split_nanoseconds(self.t_ns), self.q, self.qd)

    def reset(self, positions):
        """(stamp ns, serialized state) of the reset: at rest at ``positions``, the clock at 0."""
        self.q, self.qd, self.t_ns = np.array(positions, dtype=float), np.zeros(2), 0
        return self.t_ns, self.state()

    def command(self, stamp_ns: int, effort) -> None:
        self.last_command = np.array(effort, dtype=float)
        if self.lockstep and stamp_ns == self.t_ns:
            self.step()

    def step(self) -> None:
        self.qd = self.qd + self.last_command * PERIOD
        self.q = self.q + self.qd * PERIOD
        self.t_ns += PERIOD_NS


class FakePort:
    """The node's side of the runner: records everything, passes commands on to the robot."""

    def __init__(self, controller: Built, robot: LockstepRobot):
        self.controller, self.robot = controller, robot
        self.memory_requests, self.reset_requests = [], []
        self.cancelled = 0
        self.commands, self.signals, self.memories, self.finished, self.logs = [], [], [], [], []
        self._ros_ns = 1_700_000_000_000_000_000

    def controller_for_trial(self, trial_index):
        return self.controller

    def request_memory(self, trial_index, joint_names, timeout):
        self.memory_requests.append((trial_index, list(joint_names), timeout))

    def request_reset(self, joint_names, positions, timeout):
        self.reset_requests.append((list(joint_names), list(positions), timeout))

    def cancel_request(self):
        self.cancelled += 1

    def publish_command(self, stamp, command):
        self.commands.append((to_nanoseconds(*stamp), np.array(command)))
        self.robot.command(to_nanoseconds(*stamp), command)

    def publish_signals(self, loop, n, stamp):
        self.signals.append((n, to_nanoseconds(*stamp)))

    def publish_memory_played(self, memory, stamp_ns):
        self.memories.append((memory, stamp_ns))

    def publish_trial_finished(self, recording, path):
        self.finished.append((recording, path))

    def log(self, severity, text):
        self.logs.append((severity, text))

    def ros_time_ns(self):
        self._ros_ns += 1_000_000
        return self._ros_ns

    def said(self, severity):
        return [text for level, text in self.logs if level is severity]


class FakeWriter:
    """A bag writer that 'writes' each job when collected (on the runner's tick), or fails it."""

    def __init__(self, failure=None):
        self.failure, self.jobs, self._pending, self.closed = failure, [], [], False

    def submit(self, job):
        self.jobs.append(job)
        self._pending.append(job)

    def collect(self):
        written = []
        for job in self._pending:
            path = pathlib.Path(job.directory) / f"trial_{job.recording.trial_index:04d}"
            failure = self.failure(path) if self.failure else None
            written.append(WrittenBag(job, path, failure, 0.25))
        self._pending = []
        return written

    def close(self):
        self.closed = True


def memory_message(trial_index, value, names=JOINTS):
    memory = Memory(tuple(names), PERIOD, np.tile(np.asarray(value, dtype=float), (N, 1)),
                    trial_index=trial_index, injection="effort",
                    provenance=MemoryProvenance(law="constant_test", source_trial_index=0))
    return build_memory_message(memory, PLAIN_MESSAGES)


class Rig:
    """A runner, its fake port and writer, the robot and the clock, and the steps of a trial."""

    def __init__(self, writer=None, robot_at=START, **settings):
        self.clock, self.robot = Clock(), LockstepRobot(robot_at)
        law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[400.0, 400.0], kd=[40.0, 40.0])
        self.controller = Built(Settings(**settings), law)
        self.port, self.writer = FakePort(self.controller, self.robot), writer or FakeWriter()
        self.runner = TrialRunner(self.controller, self.port, self.writer, NODE, self.clock)

    def states(self, count=1):
        """The robot publishes ``count`` states, one period of the clock apart."""
        for _ in range(count):
            self.runner.on_state(self.robot.state())
            self.clock.now += PERIOD

    def until(self, condition, limit=500):
        for _ in range(limit):
            if condition():
                return
            self.states()
        raise AssertionError("the condition never held")

    def reset(self):
        """The robot answers the reset request: it publishes the reset state, then answers."""
        _, positions, _ = self.port.reset_requests[-1]
        stamp_ns, state = self.robot.reset(positions)
        self.runner.on_state(state)
        self.runner.reset_done(stamp_ns, state)

    def run(self):
        """From the memory chosen to the announcement; the announced (recording, path)."""
        self.until(lambda: self.runner.phase is not Phase.HANDING_OVER)  # the hold's answer
        if self.controller.settings.reset_mode == "service":
            self.reset()
        self.until(lambda: self.runner.phase is Phase.WRITING)
        self.runner.tick()
        return self.port.finished[-1]

    def trial(self, memory=None):
        """A whole trial, the learner answering with ``memory`` (None: it has none)."""
        self.runner.start_trial()
        self.runner.learner_answered(memory is not None, memory, "" if memory else "nothing yet")
        return self.run()

    def commands_since(self, count):
        return self.port.commands[count:]


# ------------------------------------------------------------------ a whole trial
@pytest.mark.parametrize("reset_mode", ["service", "move", "none"])
def test_a_trial_runs_to_its_end_and_is_announced_with_each_reset_mode(reset_mode):
    rig = Rig(reset_mode=reset_mode, robot_at=[0.1, -0.7] if reset_mode == "move" else START)
    rig.states(3)  # before the first trial: nothing is commanded
    assert rig.port.commands == [] and rig.runner.phase is Phase.IDLE
    assert rig.runner.start_trial() == "trial 1: fetching memory"
    assert rig.port.memory_requests == [(1, list(JOINTS), 0.3)]
    assert rig.runner.phase is Phase.FETCHING
    before = len(rig.port.commands)
    rig.runner.learner_answered(True, memory_message(1, [0.5, -0.25]), "")
    (memory, stamp_ns), = rig.port.memories
    if reset_mode == "service":
        assert rig.runner.phase is Phase.RESETTING
        assert rig.port.reset_requests == [(list(JOINTS), START.tolist(), 5.0)]
    else:
        assert rig.runner.phase is (Phase.MOVING if reset_mode == "move" else Phase.RUNNING)
        assert rig.port.reset_requests == []
    recording, path = rig.run()
    assert recording.outcome == OUTCOME_COMPLETE and recording.abort_reason == ""
    assert recording.n_recorded == N and recording.memory_status == "played"
    np.testing.assert_array_equal(recording.memory.values, np.tile([0.5, -0.25], (N, 1)))
    assert recording.memory_stamp_ns == stamp_ns and memory.trial_index == 1
    assert recording.extra_custom_data == {
        "ilc.controller": "joint_pd", "ilc.node": NODE, "ilc.reference": "quintic",
        "ilc.learner_fallback": "none", "ilc.velocity_source": "measured"}
    steps = np.diff(recording.stamps_ns)
    assert np.all(steps == PERIOD_NS) and len(recording.joint_states_raw) == N
    if reset_mode == "service":
        assert recording.stamps_ns[0] == 0  # sample 0: the reset's own state
    if reset_mode == "move":  # the repositioning move's commands came first, unrecorded
        assert len(rig.commands_since(before)) > N
        assert abs(recording.position[0] - START).max() < 0.02
    trial_commands = [c for s, c in rig.commands_since(before) if s in set(recording.stamps_ns)]
    np.testing.assert_array_equal(np.array(trial_commands[-N:]), recording.command)
    assert [n for n, _ in rig.port.signals] == list(range(N))
    assert path == pathlib.Path("/nowhere/trials/trial_0001")
    assert rig.runner.phase is Phase.IDLE and rig.runner.next_trial_index == 2
    assert rig.runner.finished_count == 1 and rig.runner.last_timing["samples"] == N
    assert rig.port.said(Severity.INFO)[-1].startswith(f"trial 1 complete ({N} of {N} samples")
    # afterwards the arm is held at the reference's last sample: every state is answered
    held_from = len(rig.port.commands)
    rig.states(5)
    assert len(rig.commands_since(held_from)) == 5
    assert all(np.any(command) for _, command in rig.commands_since(held_from))


def test_the_next_trial_takes_the_robot_once_the_hold_s_last_command_is_answered():
    rig = Rig()
    rig.trial(memory_message(1, [0.0, 0.0]))
    rig.states(2)  # held: the robot stepped on the last command, its answer not yet received
    rig.runner.start_trial()
    rig.runner.learner_answered(False, None, "nothing learned yet")
    assert rig.runner.phase is Phase.HANDING_OVER and len(rig.port.reset_requests) == 1
    rig.states()  # the answer: the trial takes over
    assert rig.runner.phase is Phase.RESETTING and len(rig.port.reset_requests) == 2
    assert "learner has no memory: nothing learned yet" in rig.port.said(Severity.WARNING)[-1]


# ------------------------------------------------------------------ the learner
@pytest.mark.parametrize("fallback", ["wait", "hold", "zero"])
def test_a_silent_learner_is_handled_as_learner_fallback_says(fallback):
    rig = Rig(learner_fallback=fallback)
    rig.trial(memory_message(1, [0.5, -0.25]))
    rig.runner.start_trial()
    rig.runner.learner_silent(LEARNER)
    problem = f"learner service {LEARNER} did not answer within 0.3 s"
    if fallback == "wait":
        rig.runner.tick()
        recording, _ = rig.port.finished[-1]
        assert recording.trial_index == 2 and recording.outcome == OUTCOME_ABORTED
        assert recording.abort_reason == (f"{problem} (learner.fallback wait): not played without "
                                          "its memory")
        assert recording.extra_custom_data["ilc.learner_fallback"] == "wait"
        assert recording.n_recorded == 0
        assert len(rig.port.reset_requests) == 1  # trial 2's robot never reset
        assert rig.port.said(Severity.ERROR) == [f"trial 2 aborted: {recording.abort_reason}"]
        assert rig.runner.trials_to_run == 0 and rig.runner.phase is Phase.IDLE
        return
    recording, _ = rig.run()
    assert recording.trial_index == 2 and recording.outcome == OUTCOME_COMPLETE
    assert recording.extra_custom_data["ilc.learner_fallback"] == fallback
    if fallback == "hold":  # the memory of trial 1, played again
        assert recording.memory_status == "played" and recording.memory.trial_index == 1
        np.testing.assert_array_equal(recording.feedforward, np.tile([0.5, -0.25], (N, 1)))
        assert any("holding the memory of trial 1 played last" in line
                   for line in rig.port.said(Severity.INFO))
    else:
        assert recording.memory_status == "none" and not np.any(recording.feedforward)
        assert rig.port.said(Severity.WARNING) == [
            f"trial 2: {problem}; learner.fallback zero: zero feedforward"]


def test_a_memory_on_the_topic_for_the_trial_plays_when_the_learner_is_silent_even_under_wait():
    rig = Rig(learner_fallback="wait")
    rig.runner.topic_memory_received(memory_message(0, [0.1, 0.2]))  # 0: for the next trial
    rig.runner.start_trial()
    rig.runner.learner_silent(LEARNER)
    recording, _ = rig.run()
    assert recording.outcome == OUTCOME_COMPLETE and recording.memory_status == "played"
    assert "from the topic" in recording.memory_reason
    np.testing.assert_array_equal(recording.feedforward, np.tile([0.1, 0.2], (N, 1)))
    assert recording.extra_custom_data["ilc.learner_fallback"] == "none"


def test_a_memory_that_does_not_fit_is_refused_saying_why_and_the_trial_plays_zeros():
    rig = Rig()
    recording, _ = rig.trial(memory_message(1, [1.0, 1.0], names=("joint1", "joint9")))
    assert recording.outcome == OUTCOME_COMPLETE and recording.memory_status == "refused"
    assert not np.any(recording.feedforward)
    (refused,) = rig.port.said(Severity.ERROR)
    assert refused.startswith("trial 1: memory from the service refused: memory joints")


# ------------------------------------------------------------------ the reset
def test_a_reset_that_fails_or_stays_silent_aborts_the_trial_and_commands_nothing():
    rig = Rig(trial_count=3)
    rig.clock.now += 0.1
    rig.runner.tick()  # trial.count 3 from start-up: the first starts at once (start_delay 0)
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.runner.reset_failed("joint1 is beyond its limit")
    rig.runner.tick()
    recording, _ = rig.port.finished[-1]
    assert recording.outcome == OUTCOME_ABORTED and recording.abort_reason == (
        "reset failed: joint1 is beyond its limit")
    assert rig.runner.trials_to_run == 0 and rig.runner.phase is Phase.IDLE  # the sequence stopped
    assert rig.port.memory_requests == [(1, list(JOINTS), 0.3)] and rig.port.cancelled == 1
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(2, [0.0, 0.0]), "")
    rig.runner.reset_silent(RESET)
    rig.runner.tick()
    recording, _ = rig.port.finished[-1]
    assert recording.trial_index == 2 and recording.abort_reason == (
        f"reset service {RESET} did not answer within 5 s")
    assert rig.port.commands == [] and rig.port.said(Severity.ERROR) == [
        "trial 1 aborted: reset failed: joint1 is beyond its limit",
        f"trial 2 aborted: reset service {RESET} did not answer within 5 s"]


def test_states_received_while_the_reset_is_answered_are_the_trial_s_next_samples():
    rig = Rig()
    rig.robot.lockstep = False  # a robot on its own clock: it steps whether commanded or not
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.states()  # a state from before the reset (stamped 7 s): not a sample
    stamp_ns, reset_state = rig.robot.reset(START)
    rig.runner.on_state(reset_state)  # the reset's copy on the topic
    for _ in range(3):  # the robot went on while the answer travelled
        rig.robot.step()
        rig.states()
    rig.runner.reset_done(stamp_ns, reset_state)
    loop = rig.runner.loop
    assert rig.runner.phase is Phase.RUNNING and loop.count == 4
    assert loop.stamps_ns[:4].tolist() == [0, PERIOD_NS, 2 * PERIOD_NS, 3 * PERIOD_NS]
    assert [stamp for stamp, _ in rig.port.commands] == loop.stamps_ns[:4].tolist()


# ------------------------------------------------------------------ aborts
def test_the_watchdog_aborts_a_silent_robot_s_trial_with_one_zero_command_and_nothing_after():
    rig = Rig(between_trials="hold")
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.reset()
    rig.states(9)
    last_ns = int(rig.runner.loop.stamps_ns[9])
    count = len(rig.port.commands)
    rig.clock.now += 0.6  # no joint_states for longer than watchdog.state_timeout
    rig.runner.tick()
    assert rig.runner.phase is Phase.WRITING
    (zero,) = rig.commands_since(count)
    assert zero[0] == last_ns and not np.any(zero[1])
    rig.runner.tick()
    recording, _ = rig.port.finished[-1]
    assert recording.outcome == OUTCOME_ABORTED and recording.n_recorded == 10
    assert recording.abort_reason.startswith("watchdog: no joint_states for 0.6")
    assert rig.port.said(Severity.ERROR)[-1].endswith("; commanding zero effort")
    rig.states(20)  # the robot is back: nothing answers it (the feedback could not be trusted)
    assert len(rig.port.commands) == count + 1


def test_the_operator_s_abort_holds_the_arm_where_it_stopped():
    rig = Rig(between_trials="hold")
    assert rig.runner.abort_by_operator() == Answer(False, "no trial is running")
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.reset()
    rig.states(9)
    stopped_at = rig.runner.loop.last_position
    count = len(rig.port.commands)
    answer = rig.runner.abort_by_operator()
    assert answer.success and answer.message == "trial 1 aborted"
    assert len(rig.port.commands) == count  # no zero command: the hold takes over
    assert rig.port.said(Severity.ERROR) == [
        "trial 1 aborted: aborted by the operator (~/abort_trial); holding the arm where it "
        "stopped"]
    rig.states(40)
    assert len(rig.commands_since(count)) == 40
    assert np.max(np.abs(rig.robot.q - stopped_at)) < 0.01


def test_a_shutdown_mid_trial_writes_and_announces_what_was_recorded():
    rig = Rig(trial_count=2)
    rig.runner.tick()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.reset()
    rig.states(4)
    count = len(rig.port.commands)
    rig.runner.shutdown()
    assert rig.writer.closed and rig.runner.phase is Phase.IDLE and rig.runner.trials_to_run == 0
    (recording, path), = rig.port.finished
    assert recording.outcome == OUTCOME_ABORTED and recording.n_recorded == 5
    assert recording.abort_reason == "the node was shut down while the trial was running"
    (zero,) = rig.commands_since(count)  # released: nothing holds the arm once the node is gone
    assert not np.any(zero[1]) and rig.port.memory_requests == [(1, list(JOINTS), 0.3)]


def test_a_shutdown_while_waiting_for_the_hand_over_says_fetching_memory_as_before():
    rig = Rig()
    rig.trial(memory_message(1, [0.0, 0.0]))
    rig.robot.lockstep = False
    rig.states()
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(2, [0.0, 0.0]), "")
    assert rig.runner.phase is Phase.HANDING_OVER
    with pytest.raises(RuntimeError, match="trial 2 is fetching memory"):
        rig.runner.start_trial()
    rig.runner.shutdown()
    recording, _ = rig.port.finished[-1]
    assert recording.abort_reason == "the node was shut down while the trial was fetching memory"


# ------------------------------------------------------------------ the sequence and the bags
def test_a_start_asked_for_while_the_bag_is_written_begins_once_it_is_announced():
    rig = Rig()
    rig.runner.start_trial()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.reset()
    rig.until(lambda: rig.runner.phase is Phase.WRITING)
    assert rig.runner.start_trial() == "trial 2: starts once the bag of trial 1 is written"
    assert len(rig.port.memory_requests) == 1 and rig.runner.finished_count == 0
    rig.runner.tick()
    assert rig.runner.finished_count == 1 and rig.runner.phase is Phase.FETCHING
    assert [k for k, _, _ in rig.port.memory_requests] == [1, 2]


def test_trial_count_runs_the_trials_one_after_the_other_from_start_up_after_the_delay():
    rig = Rig(trial_count=2, start_delay=1.0)
    rig.runner.tick()
    assert rig.port.memory_requests == []
    rig.clock.now += 1.0
    rig.runner.tick()
    assert [k for k, _, _ in rig.port.memory_requests] == [1]
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.run()
    assert [k for k, _, _ in rig.port.memory_requests] == [1, 2] and rig.runner.trials_to_run == 1
    rig.runner.learner_answered(True, memory_message(2, [0.0, 0.0]), "")
    rig.run()
    assert rig.runner.finished_count == 2 and rig.runner.trials_to_run == 0
    assert rig.runner.phase is Phase.IDLE and len(rig.port.memory_requests) == 2


def test_a_bag_that_cannot_be_written_is_announced_aborted_and_the_sequence_stops():
    def full(path):
        return BagNotWritten(path, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC)))

    rig = Rig(writer=FakeWriter(failure=full), trial_count=3)
    rig.runner.tick()
    rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    recording, path = rig.run()
    assert recording.outcome == OUTCOME_ABORTED and recording.n_recorded == N
    assert recording.abort_reason == (f"the trial's bag could not be written ({path}: "
                                      "No space left on device)")
    assert rig.port.said(Severity.ERROR) == [
        f"trial 1: {recording.abort_reason}; the trial sequence stops (free space, then "
        "~/run_trial)"]
    assert "bag not written" in rig.port.said(Severity.INFO)[-1]
    assert rig.runner.trials_to_run == 0 and rig.runner.phase is Phase.IDLE
    assert len(rig.port.memory_requests) == 1


def test_the_bag_written_on_the_writer_s_thread_holds_the_trial_and_its_custom_data(tmp_path):
    writer = BagWriter(write=write_bag)
    rig = Rig(writer=writer, directory=str(tmp_path), learner_fallback="hold")
    try:
        rig.runner.start_trial()
        rig.runner.learner_silent(LEARNER)  # nothing played before to hold: zeros, saying so
        rig.reset()
        rig.until(lambda: rig.runner.phase is Phase.WRITING)
        deadline = time.monotonic() + 60.0
        while not rig.port.finished and time.monotonic() < deadline:
            rig.runner.tick()
            time.sleep(0.01)
    finally:
        writer.close()
    (recording, path), = rig.port.finished
    record = read_trial_bag(path)
    assert record.trial.n_samples == N and record.custom_data["ilc.learner_fallback"] == "hold"
    assert record.custom_data["ilc.node"] == NODE
    assert record.custom_data["ilc.controller"] == "joint_pd"
    assert "no memory was played before to hold" in record.custom_data["ilc.memory_reason"]
    np.testing.assert_array_equal(record.trial.position, recording.position)


# ------------------------------------------------------------------ the transitions
def test_a_call_with_no_transition_in_the_current_phase_raises():
    rig = Rig()
    with pytest.raises(IllegalTransition, match="a learner answer while IDLE"):
        rig.runner.learner_answered(True, memory_message(1, [0.0, 0.0]), "")
    rig.runner.start_trial()
    with pytest.raises(IllegalTransition, match="a reset answer while FETCHING"):
        rig.runner.reset_done(0, rig.robot.state())
    with pytest.raises(RuntimeError, match="trial 1 is fetching memory"):
        rig.runner.start_trial()
    assert rig.runner.phase is Phase.FETCHING  # nothing changed
    machine = PhaseMachine()
    with pytest.raises(IllegalTransition, match="no transition from IDLE to RUNNING"):
        machine.enter(Phase.RUNNING)
    for phase in Phase:  # every phase leads somewhere, and a trial always ends through WRITING
        assert TRANSITIONS[phase]
        assert phase is Phase.WRITING or Phase.IDLE not in TRANSITIONS[phase]


def test_a_bad_state_during_the_repositioning_move_aborts_the_trial_instead_of_escaping():
    rig = Rig(reset_mode="move", robot_at=[0.1, -0.7])
    rig.runner.start_trial()
    rig.runner.learner_answered(False, None, "nothing yet")
    rig.until(lambda: rig.runner.phase is Phase.MOVING)
    rig.states(3)
    rig.robot.q = np.array([np.nan, -0.7])  # a sensor fault while the arm is moved to the start
    rig.states()
    assert rig.runner.phase is Phase.WRITING
    rig.runner.tick()
    recording, _ = rig.port.finished[-1]
    assert recording.outcome == "aborted" and "finite" in recording.abort_reason
