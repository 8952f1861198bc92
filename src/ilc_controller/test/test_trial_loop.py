"""The trial loop without ROS: sample bookkeeping by stamp, the safety checks, and a whole trial on
the simulator's physics core against the PD computed from the recorded states."""

import numpy as np
import pytest

from ilc_controller.direct import play_trial
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.feedforward import zero_memory
from ilc_controller.trial_loop import SilenceWatchdog, TrialAborted, TrialLoop
from ilc_core import trajectories
from ilc_core.trial import Memory
from ilc_controller.feedforward import MemoryChoice

JOINTS = ("joint1", "joint2")
PERIOD = 2.5e-3
PERIOD_NS = 2_500_000


def make_loop(bound=None, n=41, memory_value=0.0):
    reference = trajectories.quintic_point_to_point(JOINTS, [0.0, -0.8], [0.2, -0.6], 0.08,
                                                    (n - 1) * PERIOD, PERIOD)
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[300.0, 100.0], kd=[28.0, 6.0])
    memory = Memory(JOINTS, PERIOD, np.full((reference.n_samples, 2), memory_value), trial_index=4)
    choice = MemoryChoice(memory, "played", "test") if memory_value else \
        zero_memory(JOINTS, PERIOD, reference.n_samples, "effort", 4, "none", "test")
    return TrialLoop(law, reference, choice, 4, None if bound is None else np.array(bound))


def state(loop, n, names=JOINTS, offset=0.0):
    q = loop.reference.position[n] + offset
    return n * PERIOD_NS + 7, list(names), q.tolist(), [0.0, 0.0]


def test_states_are_samples_by_stamp_duplicates_are_ignored_and_a_gap_aborts():
    loop = make_loop()
    assert loop.step(*state(loop, 0)) is not None
    # the waiting state, published twice
    assert loop.step(*state(loop, 0)) is None and loop.count == 1
    assert loop.step(*state(loop, 1)) is not None
    with pytest.raises(TrialAborted, match="expected sample 2, got sample 4"):
        loop.step(*state(loop, 4))


def test_joints_are_found_by_name_in_any_order_and_a_missing_one_aborts():
    loop = make_loop()
    stamp, _, q, qd = state(loop, 0, offset=0.01)
    command = loop.step(stamp, ["joint2", "extra", "joint1"], [q[1], 5.0, q[0]], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(command, [-3.0, -1.0])  # K_P (q_d - q), each joint its own
    with pytest.raises(TrialAborted, match=r"no joint\(s\) \['joint2'\]"):
        loop.step(stamp + PERIOD_NS, ["joint1"], [0.0], [0.0])


def test_an_error_above_the_bound_aborts_naming_joint_and_time_and_the_recording_says_aborted():
    loop = make_loop(bound=[0.05, 0.05])
    loop.step(*state(loop, 0))
    with pytest.raises(TrialAborted,
                       match=r"tracking error -0.0600 rad of joint joint2 at t = 0.0025 s"):
        stamp, names, q, qd = state(loop, 1)
        loop.step(stamp, names, [q[0], q[1] + 0.06], qd)
    recording = loop.recording("aborted", "bound")
    assert recording.outcome == "aborted" and recording.n_recorded == 2
    incomplete = make_loop()
    incomplete.step(*state(incomplete, 0))
    # "complete" with samples missing is not believed
    assert incomplete.recording().outcome == "aborted"
    assert "ended after 1 of 41 samples" in incomplete.recording().abort_reason


def test_silence_watchdog_trips_after_its_timeout():
    now = [0.0]
    watchdog = SilenceWatchdog(0.5, clock=lambda: now[0])
    now[0] = 0.4
    assert watchdog.expired() is None
    now[0] = 0.6
    assert "no joint_states for 0.600 s" in watchdog.expired()
    watchdog.feed()
    assert watchdog.expired() is None


@pytest.fixture
def oh_simulator():
    physics = pytest.importorskip("sim_bridge.physics")
    simulator = physics.ArmSimulator("oh_1988")
    yield simulator
    simulator.close()


def test_a_whole_trial_on_the_physics_core_records_the_pd_of_its_own_states(oh_simulator):
    loop = make_loop(n=161, memory_value=0.5)
    recording = play_trial(oh_simulator, loop)
    assert recording.outcome == "complete" and recording.n_recorded == 161
    np.testing.assert_allclose(np.diff(recording.stamps_ns), PERIOD_NS)
    feedback = np.array([300.0, 100.0]) * (recording.reference_position - recording.position) \
        + np.array([28.0, 6.0]) * (recording.reference_velocity - recording.velocity)
    np.testing.assert_allclose(recording.feedback_effort, feedback, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(recording.command, feedback + 0.5, rtol=1e-12, atol=1e-12)
    assert recording.memory_status == "played"
