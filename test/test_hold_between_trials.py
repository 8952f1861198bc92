"""Between trials (issue 18): the controller holds the arm, and writes the bag off the control
path.

The simulator and the controller in one process, as in test_controller_on_simulator.py; a probe on
its own executor thread hears every joint state and effort command. In realtime (the simulator
steps on its clock, here at half speed for slack on a busy machine) the oh_1988 arm, with gravity,
is held near the reference's last sample after a trial, or where an aborted trial stopped, and
falls without the hold; a bag write that takes long (held back by the test) does not stop the
commands, and the next trial starts only once the bag is announced. In lockstep the trials stay
bit for bit what they were, and after a watchdog abort nothing more is commanded."""

import threading

import numpy as np
import pytest
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from ilc_controller import controller_node
from ilc_controller.bags import write_bag
from ilc_controller.trial_loop import Phase
from ilc_core.trial_bag import read_trial_bag

import controller_rig as rig
import test_controller_on_simulator
from test_controller_on_simulator import bag_messages, direct_recording, stamp_ns

# The simulator and controller of test_controller_on_simulator, a fixture: pytest finds it among
# this module's names (bound here, not imported, so that the tests' argument does not redefine it).
pair = test_controller_on_simulator.pair

REALTIME = {"stepping_mode": "realtime", "realtime_factor": 0.5}  # a step every 5 ms of wall time
WATCHED_NS = 500_000_000  # simulation time watched after a trial
JOINTS = ("joint1", "joint2")


class Probe:
    """Every joint state and effort command, in the order they arrive (a deep reliable queue: none
    lost)."""

    def __init__(self, context):
        self.node = Node("hold_probe", context=context)
        self.states, self.commands = [], []
        everything = QoSProfile(depth=100_000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(JointState, "joint_states", self.states.append, everything)
        self.node.create_subscription(JointState, "effort_commands", self.commands.append,
                                      everything)
        self.abort = self.node.create_client(Trigger, "ilc_controller/abort_trial")


@pytest.fixture
def probe(ros_context, spin):
    made = Probe(ros_context)
    spinner = spin(made.node)
    yield made
    spinner.close()
    made.node.destroy_node()


def after(messages, last_ns):
    """The messages that arrived after the last one stamped ``last_ns`` (a trial's last sample; the
    clock restarts at the reset, so earlier states may carry later stamps)."""
    seen = list(messages)
    cut = max(i for i, message in enumerate(seen) if stamp_ns(message) == last_ns)
    return seen[cut + 1:]


def watched(probe, last_ns):
    """(states, commands) of the WATCHED_NS of simulation time after the sample stamped
    ``last_ns``."""
    rig.wait_until(lambda: any(stamp_ns(m) > last_ns + WATCHED_NS
                               for m in after(probe.states, last_ns)), 60,
                   "half a second of joint states after the trial")
    states = [m for m in after(probe.states, last_ns) if stamp_ns(m) <= last_ns + WATCHED_NS]
    commands = [m for m in after(probe.commands, last_ns)
                if stamp_ns(m) <= last_ns + WATCHED_NS]
    return states, commands


def drift(states, position):
    """Per joint, the largest |q - position| over ``states``."""
    rows = np.array([[m.position[list(m.name).index(joint)] for joint in JOINTS] for m in states])
    return np.max(np.abs(rows - position), axis=0)


def last_state_stamp(bag_path):
    return stamp_ns(bag_messages(bag_path, "/joint_states")["/joint_states"][-1])


@pytest.mark.parametrize("mode", ["hold", "none"])
def test_after_a_trial_the_arm_is_held_at_the_reference_s_last_sample_and_falls_without_the_hold(
        pair, probe, mode):
    _, controller = pair("oh_1988", sim_overrides=REALTIME, **{"between_trials.mode": mode})
    finished = rig.run_one_trial(controller)
    assert finished.outcome == finished.OUTCOME_COMPLETE, finished.abort_reason
    states, commands = watched(probe, last_state_stamp(finished.bag_path))
    moved = drift(states, controller.reference.position[-1])
    print(f"\nbetween_trials.mode {mode}: {len(commands)} commands for {len(states)} states in "
          f"0.5 s after the trial; largest drift from the reference's last sample "
          f"{moved.round(4).tolist()} rad")
    if mode == "hold":
        # the PD with the modelled gravity (Table I modelled masses, not the true ones): a small
        # offset
        assert np.all(moved < 0.05), moved
        assert len(commands) >= len(states) // 4 and all(any(m.effort) for m in commands)
    else:
        # the simulator's command timeout drops the last effort: gravity takes the arm
        assert commands == []
        assert np.max(moved) > 0.3, moved


def test_an_aborted_trial_leaves_the_arm_held_where_it_stopped(pair, probe):
    _, controller = pair("oh_1988", sim_overrides=REALTIME)
    count = controller.finished_count
    controller.executor.create_task(controller.start_trial)
    # half-way through the cubic (28), the arm moving: the operator aborts
    rig.wait_until(lambda: controller.phase is Phase.RUNNING and controller.loop is not None
                   and controller.loop.count >= 200, 60, "the trial half-way")
    aborted = probe.abort.call_async(Trigger.Request())
    rig.wait_until(lambda: aborted.done() and controller.finished_count > count, 60,
                   "the aborted trial")
    finished = controller.finished[-1]
    assert aborted.result().success and finished.outcome == finished.OUTCOME_ABORTED
    record = read_trial_bag(finished.bag_path, allow_aborted=True)
    stopped_at = record.trial.position[-1]
    # not the trial's end
    assert np.max(np.abs(stopped_at - controller.reference.position[-1])) > 0.3
    states, commands = watched(probe, last_state_stamp(finished.bag_path))
    moved = drift(states, stopped_at)
    print(f"\naborted at sample {record.trial.n_samples - 1}: {len(commands)} commands for "
          f"{len(states)} states in 0.5 s after it; largest drift from where it stopped "
          f"{moved.round(4).tolist()} rad")
    # it was moving at up to ~2.5 rad/s: the PD catches it and holds
    assert np.all(moved < 0.1), moved
    assert len(commands) >= len(states) // 4


def test_a_slow_bag_write_does_not_stop_the_commands_and_the_next_trial_waits_for_its_announcement(
        pair, probe, ros_context, monkeypatch):
    writing, release = threading.Event(), threading.Event()

    # a slow disk, as long as the test wants
    def slow_write(directory, recording, storage, compression="none"):
        writing.set()
        assert release.wait(120)
        return write_bag(directory, recording, storage, compression)

    monkeypatch.setattr(controller_node, "write_bag", slow_write)
    asked = []  # (trial asked for, trials announced by then): both read on the executor's thread
    learner = rig.MemoryServer(ros_context,
                               lambda k, names: asked.append((k, controller.finished_count)))
    _, controller = pair("oh_1988", learner=learner, sim_overrides=REALTIME)
    try:
        controller.executor.create_task(controller.start_trial)
        assert writing.wait(60), "the first trial's bag write"
        commands_before = len(probe.commands)
        queued = controller.executor.create_task(controller.start_trial)  # ~/run_trial meanwhile
        rig.wait_until(queued.done, 10, "the request for the next trial")
        assert queued.result() == "trial 2: starts once the bag of trial 1 is written"
        rig.wait_until(lambda: len(probe.commands) - commands_before >= 40, 60,
                       "commands during the bag write")
        assert (controller.phase is Phase.WRITING and controller.finished_count == 0
                and asked == [(1, 0)])
        during = probe.commands[commands_before:]
        print(f"\n{len(during)} commands while the bag write was held back, stamps "
              f"{stamp_ns(during[0]) * 1e-9:.4f} .. {stamp_ns(during[-1]) * 1e-9:.4f} s")
        assert all(any(m.effort) for m in during)  # the hold's (gravity), not zeros
    finally:
        release.set()
    rig.wait_until(lambda: controller.finished_count == 2, 60, "both trials announced")
    first, second = controller.finished
    assert first.outcome == second.outcome == first.OUTCOME_COMPLETE, (first.abort_reason,
                                                                       second.abort_reason)
    assert asked == [(1, 0), (2, 1)]  # trial 2's memory was asked for once trial 1 was announced
    assert (read_trial_bag(first.bag_path).trial.n_samples
            == read_trial_bag(second.bag_path).trial.n_samples == 401)


def test_in_lockstep_the_hold_leaves_the_trials_bit_for_bit_what_they_were(pair):
    sim, controller = pair("oh_1988")  # between_trials.mode hold: the default
    first, second = (read_trial_bag(rig.run_one_trial(controller).bag_path).trial
                     for _ in range(2))
    expected = direct_recording("oh_1988", {})
    np.testing.assert_array_equal(first.position, expected.position)
    np.testing.assert_array_equal(second.position, expected.position)
    np.testing.assert_array_equal(second.command, expected.command)
    # nothing of the hold reached the simulator after its exact reset (it would be stamped ahead of
    # the restarted clock), and nothing it sent was refused
    assert sim.future_stamp_count == 0 and sim.rejected_command_count == 0


def test_after_a_watchdog_abort_one_zero_command_is_sent_and_nothing_after_it(pair, probe):
    _, controller = pair("oh_1988", sim_overrides=REALTIME,
                         **{"watchdog.max_position_error": 1e-6})
    finished = rig.run_one_trial(controller)
    assert (finished.outcome == finished.OUTCOME_ABORTED
            and "exceeds the bound" in finished.abort_reason)
    # the sample it aborted at: answered by the zero command alone
    last_ns = last_state_stamp(finished.bag_path)
    rig.wait_until(lambda: any(stamp_ns(m) == last_ns for m in list(probe.commands)), 10,
                   "the zero command")
    (zero,) = [m for m in probe.commands if stamp_ns(m) == last_ns]
    assert not any(zero.effort)
    # the simulator steps on: states come, nothing answers them
    states, commands = watched(probe, last_ns)
    assert len(states) > 100 and commands == []
