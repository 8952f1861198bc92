"""The trajectory trial runner without ROS: the points of q_d + mu, the states resampled onto the
grid, and whole trials (TrajectoryTrials) through a fake port against a fake position-controlled
arm that follows the JointTrajectory it is sent with JTC's cubic (Hermite) interpolation and a
first-order servo lag. Every reset mode runs a whole trial whose bag holds the reference, the
resampled states, the memory served and the trajectory sent; silence, a non-finite state, a
missing joint, a silent learner and a move that does not settle abort with the reason."""

import dataclasses
import types
from collections import defaultdict

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from scipy.interpolate import CubicHermiteSpline

from ilc_controller.bag_writer import BagWriter
from ilc_controller.trajectory_parameters import TrajectoryResetMode, build_runner_config
from ilc_controller.trajectory_points import (StateLog, move_trajectory, resample,
                                              samples_per_point, trajectory_cdr,
                                              trial_trajectory)
from ilc_controller.trajectory_trial import TrajectoryPhase, TrajectoryTrials
from ilc_core.memory_message import build_memory_message
from ilc_core.trial import ILCInputError, Memory, MemoryProvenance
from ilc_core.trial_bag import (JOINT_TRAJECTORY, OUTCOME_ABORTED, OUTCOME_COMPLETE,
                                read_trial_bag, typestore)
from ilc_formats.stamps import NANOSECONDS

JOINTS = ("joint1", "joint2")
PERIOD = 0.01
PARAMETERS = {"joints": list(JOINTS), "sample_period": PERIOD, "reference.type": "quintic",
              "reference.start": [0.0, -0.8], "reference.final": [0.3, -0.5],
              "reference.move_time": 0.3, "reference.duration": 0.4,
              "trajectory.point_period": 0.02, "trajectory.start_lead": 0.05,
              "trajectory.settle_time": 0.05,
              "learner.timeout": 1.0, "reset.move_duration": 0.1, "reset.settle_time": 0.03,
              "reset.tolerance": 1e-3, "reset.timeout": 0.5}
PLAIN = defaultdict(lambda: types.SimpleNamespace)
STORE = typestore()


def config(tmp_path, **changes):
    given = dict(PARAMETERS, **{"trial.directory": str(tmp_path / "trials")})
    given.update({key.replace("__", "."): value for key, value in changes.items()})
    return build_runner_config(given, "test")


def memory_message(values, trial_index=1):
    memory = Memory(JOINTS, PERIOD, np.asarray(values, float), trial_index=trial_index,
                    injection="position_reference",
                    provenance=MemoryProvenance(law="test", source_trial_index=trial_index - 1))
    return build_memory_message(memory, PLAIN)


# ------------------------------------------------------------------ the points and the grid
def test_the_points_run_along_the_spline_and_end_on_the_last_sample():
    reference = config_reference()
    played = reference.position + 0.01 * np.sin(np.arange(reference.n_samples) * 0.3)[:, None]
    planned = trial_trajectory(JOINTS, PERIOD, played, 0.02)
    assert samples_per_point(0.02, PERIOD) == 2
    np.testing.assert_allclose(planned.times, np.arange(0, 41, 2) * PERIOD)
    np.testing.assert_array_equal(planned.positions, played[::2])  # points on samples: exact
    assert planned.times[-1] == pytest.approx(0.4)
    # the velocities are the spline's: the quintic's own velocity where mu is smooth
    plain = trial_trajectory(JOINTS, PERIOD, reference.position, 0.02,
                             reference.velocity[[0, -1]])
    np.testing.assert_allclose(plain.velocities, reference.velocity[::2], atol=2e-3)
    assert np.all(plain.velocities[[0, -1]] == 0.0)  # from rest, to rest
    assert np.all(planned.velocities[-1] == 0.0)  # JTC takes only a trajectory ending at rest
    with pytest.raises(ILCInputError, match="whole number"):
        trial_trajectory(JOINTS, PERIOD, played, 0.015)
    with pytest.raises(ILCInputError, match="non-finite"):
        trial_trajectory(JOINTS, PERIOD, played * np.nan, 0.02)


def config_reference():
    import tempfile
    import pathlib
    return config(pathlib.Path(tempfile.gettempdir())).reference


def test_states_at_their_own_rate_and_clock_are_resampled_onto_the_grid():
    log = StateLog(JOINTS)
    start_ns = 3 * NANOSECONDS
    for k in range(-5, 140):  # 3 ms apart, not on the 10 ms grid, extra joint first
        stamp = start_ns + k * 3_000_000
        t = k * 0.003
        log.add(stamp, ["extra", "joint2", "joint1"], [9.0, -t, 2 * t], [0.0, -1.0, 2.0])
    states = resample(log, start_ns, PERIOD, 50)
    assert states.count == 42  # the log ends at 0.417 s
    grid = np.arange(42) * PERIOD
    np.testing.assert_allclose(states.position, np.column_stack([2 * grid, -grid]), atol=1e-12)
    np.testing.assert_allclose(states.velocity, [[2.0, -1.0]] * 42)
    assert states.stamps_ns[1] - states.stamps_ns[0] == 10_000_000


# ------------------------------------------------------------------ whole trials
@dataclasses.dataclass
class FakeArm:
    """Follows the trajectory in force (JTC: Hermite between points, held after the last; starts
    at its header stamp, at once when 0) through a first-order servo lag of ``lag`` s."""

    position: np.ndarray
    period: float = 0.005
    lag: float = 0.0
    now_ns: int = 5 * NANOSECONDS
    trajectory: object = None
    hold: np.ndarray = None

    def receive(self, planned):
        start = planned.start_ns or self.now_ns
        times = np.concatenate([[0.0], planned.times])
        positions = np.vstack([self.position, planned.positions])
        velocities = np.vstack([np.zeros_like(self.position), planned.velocities])
        if planned.times[0] == 0.0:
            times, positions, velocities = planned.times, planned.positions, planned.velocities
        self.trajectory = (start, CubicHermiteSpline(times, positions, velocities, axis=0),
                           times[-1], positions[-1])

    def step(self):
        self.now_ns += int(self.period * NANOSECONDS)
        setpoint = self.position
        if self.trajectory is not None:
            start, spline, end, last = self.trajectory
            t = (self.now_ns - start) / NANOSECONDS
            setpoint = self.position if t < 0 else (spline(t) if t <= end else last)
        blend = 1.0 if self.lag == 0 else 1.0 - np.exp(-self.period / self.lag)
        velocity = (setpoint - self.position) * blend / self.period
        self.position = self.position + blend * (setpoint - self.position)
        return self.now_ns, velocity


class FakePort:
    def __init__(self, arm):
        self.arm, self.sent, self.stops, self.finished, self.lines = arm, [], 0, [], []
        self.memory_requests, self.reset_requests, self.cancelled = [], [], 0

    def request_memory(self, trial_index, joint_names, timeout):
        self.memory_requests.append((trial_index, list(joint_names)))

    def request_reset(self, joint_names, positions, timeout):
        self.reset_requests.append((list(joint_names), list(positions)))

    def cancel_request(self):
        self.cancelled += 1

    def send_trajectory(self, planned):
        self.sent.append(planned)
        self.arm.receive(planned)
        return trajectory_cdr(planned)

    def stop_trajectory(self):
        self.stops += 1
        self.arm.trajectory = None

    def publish_trial_finished(self, recording, path):
        self.finished.append((recording, path))

    def log(self, severity, text):
        self.lines.append((severity, text))


class Clock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def rig(tmp_path, arm_start=(0.0, -0.8), lag=0.0, **changes):
    cfg = config(tmp_path, **changes)
    arm = FakeArm(np.asarray(arm_start, float), lag=lag)
    port, clock = FakePort(arm), Clock()
    runner = TrajectoryTrials(cfg, port, BagWriter(), "/test/ilc_trajectory_trials", clock)
    return runner, port, arm, clock


def publish(runner, arm, clock, steps=1, names=("joint1", "joint2", "extra"), value=None):
    for _ in range(steps):
        stamp, velocity = arm.step()
        clock.now += 0.001
        positions = list(arm.position) + [7.0] if value is None else value
        runner.on_state(stamp, list(names), positions, list(velocity) + [0.0])


def run_until(runner, arm, clock, phase, limit=5000):
    for _ in range(limit):
        if runner.phase is phase:
            return
        publish(runner, arm, clock)
    raise AssertionError(f"still {runner.phase} after {limit} states")


def announced(runner, port):
    runner._bag_writer.close()
    runner.tick()
    return port.finished[-1]


def test_a_trial_with_the_reset_service_sends_q_d_plus_mu_stamped_ahead_and_records_it(tmp_path):
    runner, port, arm, clock = rig(tmp_path)
    mu = 0.01 * np.column_stack([np.linspace(0, 1, 41), np.linspace(1, 0, 41)])
    runner.start_trial()
    assert port.memory_requests == [(1, list(JOINTS))]
    runner.learner_answered(True, memory_message(mu), "")
    assert runner.phase is TrajectoryPhase.RESETTING
    assert port.reset_requests == [(list(JOINTS), [0.0, -0.8])]
    publish(runner, arm, clock, 3)  # states from before the reset
    arm.now_ns = 0  # the simulator's clock restarts at the reset
    runner.reset_done(arm.now_ns + int(arm.period * NANOSECONDS))
    publish(runner, arm, clock)  # the reset's own state, on the topic after the answer
    assert not port.sent
    publish(runner, arm, clock)
    planned = port.sent[0]
    assert planned.start_ns == arm.now_ns + int(0.05 * NANOSECONDS)  # last stamp + lead
    np.testing.assert_allclose(planned.positions, (runner.reference.position + mu)[::2])
    # the first point, sample 0, after the settle segment: the arm settles at q_d(0) + mu(0)
    assert planned.times[0] == pytest.approx(0.05)
    assert planned.trial_start_ns == planned.start_ns + 50_000_000
    run_until(runner, arm, clock, TrajectoryPhase.WRITING)
    recording, path = announced(runner, port)
    assert recording.outcome == OUTCOME_COMPLETE and recording.n_recorded == 41
    record = read_trial_bag(path)
    np.testing.assert_array_equal(record.memory.values, mu)
    np.testing.assert_allclose(record.trial.feedforward, mu)
    np.testing.assert_allclose(record.trial.reference, runner.reference.position)
    # an ideal servo: the arm is where the JTC's interpolation of q_d + mu says, sample by sample
    np.testing.assert_allclose(record.trial.position, runner.reference.position + mu, atol=2e-4)
    assert record.trial.feedback_effort is None  # the JTC's effort is not known here
    with AnyReader([path], default_typestore=STORE) as reader:
        connections = [c for c in reader.connections if c.msgtype == JOINT_TRAJECTORY]
        assert [c.topic for c in connections] == ["/joint_trajectory_controller/joint_trajectory"]
        (connection, log_ns, raw), = reader.messages(connections=connections)
        sent = reader.deserialize(raw, JOINT_TRAJECTORY)
    assert log_ns == planned.start_ns
    assert sent.header.stamp.sec * NANOSECONDS + sent.header.stamp.nanosec == planned.start_ns
    np.testing.assert_allclose([p.positions for p in sent.points], planned.positions)
    np.testing.assert_allclose([p.velocities for p in sent.points], planned.velocities)
    assert record.custom_data["ilc.controller"] == "joint_trajectory_controller"
    assert runner.phase is TrajectoryPhase.IDLE and runner.next_trial_index == 2


def test_the_reset_state_seen_before_the_answer_starts_the_trial_at_the_next_state(tmp_path):
    runner, port, arm, clock = rig(tmp_path)
    runner.start_trial()
    runner.learner_answered(False, None, "")
    arm.now_ns = -int(arm.period * NANOSECONDS)
    publish(runner, arm, clock, 4)  # the reset's state (stamp 0) and three more, then the answer
    runner.reset_done(0)
    assert not port.sent
    publish(runner, arm, clock)
    assert port.sent[0].start_ns == arm.now_ns + int(0.05 * NANOSECONDS)


def test_a_trial_with_the_reset_move_waits_until_settled(tmp_path):
    runner, port, arm, clock = rig(tmp_path, arm_start=(0.2, -0.3), lag=0.01,
                                   reset__mode="trajectory")
    runner.start_trial()
    runner.learner_answered(False, None, "nothing learned yet")
    assert runner.phase is TrajectoryPhase.MOVING
    publish(runner, arm, clock)
    move = port.sent[0]
    np.testing.assert_array_equal(move.positions, [[0.0, -0.8]])
    assert move.start_ns == 0 and move.duration == pytest.approx(0.1)
    run_until(runner, arm, clock, TrajectoryPhase.RUNNING)
    assert np.max(np.abs(arm.position - [0.0, -0.8])) < 1e-3
    assert arm.now_ns >= port.sent[0].duration * NANOSECONDS  # not before the move ended
    run_until(runner, arm, clock, TrajectoryPhase.WRITING)
    recording, path = announced(runner, port)
    assert recording.outcome == OUTCOME_COMPLETE
    assert recording.memory_status == "none"  # zeros, saying why
    record = read_trial_bag(path)
    error = np.abs(record.trial.reference - record.trial.position).max(axis=0)
    assert np.all(error > 1e-3) and np.all(error < 0.05)  # the 10 ms lag: the error to learn


def test_reset_none_and_a_move_that_does_not_settle(tmp_path):
    runner, port, arm, clock = rig(tmp_path, reset__mode="none")
    runner.start_trial()
    runner.learner_answered(False, None, "")
    publish(runner, arm, clock)
    assert port.sent and runner.phase is TrajectoryPhase.RUNNING
    runner, port, arm, clock = rig(tmp_path / "b", lag=10.0, arm_start=(1.0, 1.0),
                                   reset__mode="trajectory")
    runner.start_trial()
    runner.learner_answered(False, None, "")
    run_until(runner, arm, clock, TrajectoryPhase.WRITING)
    recording, _ = announced(runner, port)
    assert recording.outcome == OUTCOME_ABORTED
    assert "did not settle within 0.63 s" in recording.abort_reason
    assert port.stops == 1  # the move is stopped


@pytest.mark.parametrize("fault, reason", [
    ("missing", "joint_states has no joint(s) ['joint2']"),
    ("nan", "joint_states position of joint1 is not finite"),
    ("silence", "no joint_states for"),
])
def test_a_bad_or_silent_robot_aborts_the_running_trial_and_stops_the_jtc(
        tmp_path, fault, reason):
    runner, port, arm, clock = rig(tmp_path, reset__mode="none")
    runner.start_trial()
    runner.learner_answered(False, None, "")
    publish(runner, arm, clock, 30)
    assert runner.phase is TrajectoryPhase.RUNNING
    if fault == "missing":
        publish(runner, arm, clock, names=("joint1", "extra"), value=[0.0, 1.0])
    elif fault == "nan":
        publish(runner, arm, clock, value=[np.nan, 0.0, 0.0])
    else:
        clock.now += 0.6
        runner.tick()
    assert runner.phase is TrajectoryPhase.WRITING
    recording, path = announced(runner, port)
    assert recording.outcome == OUTCOME_ABORTED and reason in recording.abort_reason
    assert port.stops == 1 and runner.trials_to_run == 0
    assert path.name.endswith("_aborted")
    assert 0 < recording.n_recorded < 41  # what was recorded up to the abort


def test_a_silent_learner_under_wait_aborts_and_under_zero_plays_zeros(tmp_path):
    runner, port, arm, clock = rig(tmp_path)
    runner.start_trial()
    runner.learner_silent("/ilc_learner/get_next_memory")
    recording, _ = announced(runner, port)
    assert recording.outcome == OUTCOME_ABORTED and "did not answer" in recording.abort_reason
    assert not port.sent and port.stops == 0
    runner, port, arm, clock = rig(tmp_path / "z", learner__fallback="zero")
    runner.start_trial()
    runner.learner_silent("/ilc_learner/get_next_memory")
    assert runner.phase is TrajectoryPhase.RESETTING
    assert runner._choice.status == "none" and "learner.fallback zero" in runner._choice.reason


def test_a_memory_that_does_not_fit_is_refused_and_zeros_are_played(tmp_path):
    runner, port, arm, clock = rig(tmp_path, reset__mode="none")
    runner.start_trial()
    runner.learner_answered(True, memory_message(np.zeros((40, 2))), "")
    assert runner._choice.status == "refused" and "40 samples" in runner._choice.reason
    publish(runner, arm, clock)
    np.testing.assert_allclose(port.sent[0].positions, runner.reference.position[::2])


def test_the_parameters_refuse_what_does_not_fit(tmp_path):
    with pytest.raises(Exception, match="whole number of sample periods"):
        config(tmp_path, trajectory__point_period=0.015)
    with pytest.raises(Exception, match="reset.mode"):
        config(tmp_path, reset__mode="teleport")
    cfg = config(tmp_path)
    assert cfg.settings.reset_mode is TrajectoryResetMode.SERVICE
    assert cfg.settings.trajectory_topic == "joint_trajectory_controller/joint_trajectory"
    assert move_trajectory(JOINTS, [0, 0], 2.0).velocities.tolist() == [[0.0, 0.0]]
