"""Realtime stepping in-process: pacing against the wall clock, /clock, the command watchdog,
overruns.

Wall-clock assertions are loose (the machine is shared); the speed goals live in bench/.
"""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ilc_formats.stamps import stamp_to_seconds
from ilc_ros.qos import CLOCK_QOS, COMMAND_QOS, STATE_QOS
from sim_bridge.simulator_node import SimulatorNode

OH_PERIOD = 2.5e-3


class Recorder:
    """Every joint_states, /clock, /rosout and /diagnostics message, with the wall time it
    arrived."""

    def __init__(self, context):
        self.node = Node("test_recorder", context=context)
        self.states, self.clock, self.log, self.diagnostics = [], [], [], []
        self.node.create_subscription(JointState, "joint_states",
                                      lambda m: self.states.append((time.monotonic(), m)),
                                      STATE_QOS)
        self.node.create_subscription(Clock, "/clock",
                                      lambda m: self.clock.append(stamp_to_seconds(m.clock)),
                                      CLOCK_QOS)
        self.node.create_subscription(Log, "/rosout", self.log.append, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, 10)
        self.commands = self.node.create_publisher(JointState, "effort_commands", COMMAND_QOS)

    def wait_for(self, predicate, timeout=10.0, what="condition"):
        deadline = time.monotonic() + timeout
        while not predicate():
            assert time.monotonic() < deadline, f"timed out waiting for {what}"
            time.sleep(0.01)


@pytest.fixture
def realtime(ros_context, spin):
    made = []

    def make(**parameters):
        parameters.setdefault("stepping_mode", "realtime")
        simulator = SimulatorNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in parameters.items()])
        recorder = Recorder(ros_context)
        made.append((spin(simulator, recorder.node), simulator, recorder))
        return simulator, recorder

    yield make
    for spinner, simulator, recorder in made:
        spinner.close()
        simulator.close()
        simulator.destroy_node()
        recorder.node.destroy_node()


def test_realtime_never_runs_ahead_of_the_wall_clock_and_counts_every_lost_tick(realtime):
    """What realtime mode guarantees on a busy machine too: simulation time never runs ahead of
    wall time, every step is one control period, and a tick the executor could not serve is
    counted as lost, so steps + lost ticks account for the wall time. (How close to real time it
    runs is a figure of bench/bench_sim_bridge.py, not an assertion.)"""
    built = time.monotonic()
    simulator, recorder = realtime(robot="oh_1988")
    recorder.wait_for(lambda: len(recorder.states) > 10, what="states")

    def counters_after_a_step():
        """(wall time before waiting, sim time, lost ticks) read after a step that came later."""
        asked_at, steps = time.monotonic(), simulator.step_count
        recorder.wait_for(lambda: simulator.step_count > steps, what="a step")
        return asked_at, simulator.published_time, simulator.missed_tick_count

    start_wall, start_sim, start_lost = counters_after_a_step()
    time.sleep(1.0)
    end_wall, end_sim, end_lost = counters_after_a_step()
    assert simulator.published_time <= time.monotonic() - built + 2 * OH_PERIOD  # never ahead
    accounted = (end_sim - start_sim) + (end_lost - start_lost) * OH_PERIOD
    assert accounted >= (end_wall - start_wall) - 3 * OH_PERIOD
    steps = np.array([stamp_to_seconds(m.header.stamp)
                      for _, m in list(recorder.states)]) / OH_PERIOD
    # every step is one control period
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    # (a reader that lags may miss a state on the wire: not asserted)
    assert np.all(np.diff(steps) > 0)


def test_realtime_clock_follows_the_simulation_steps(realtime):
    simulator, recorder = realtime(robot="oh_1988")
    recorder.wait_for(lambda: len(recorder.clock) > 20, what="/clock")
    clock = np.array(recorder.clock)  # a snapshot
    assert np.all(np.diff(clock) > 0) and clock[-1] <= simulator.published_time + 1e-9
    # step times
    np.testing.assert_allclose(clock / OH_PERIOD, np.round(clock / OH_PERIOD), atol=1e-6)


def test_realtime_command_watchdog_drops_effort_to_zero_after_the_timeout(realtime):
    simulator, recorder = realtime(robot="oh_1988", command_timeout=0.05)
    recorder.wait_for(lambda: recorder.commands.get_subscription_count() > 0, what="subscriber")
    recorder.wait_for(lambda: len(recorder.states) > 5, what="states")
    recorder.commands.publish(JointState(name=["joint2", "joint1"], effort=[-1.0, 3.0]))
    recorder.wait_for(lambda: any(m.effort[0] == 3.0 for _, m in recorder.states),
                      what="the command")
    recorder.wait_for(lambda: recorder.states[-1][1].effort[0] == 0.0 and
                      any(m.effort[0] == 3.0 for _, m in recorder.states), what="the timeout")
    held = [stamp_to_seconds(m.header.stamp) for _, m in recorder.states
            if list(m.effort) == [3.0, -1.0]]
    # Held for the timeout of simulation time since it arrived (steps are one period apart),
    # then 0.
    assert held[-1] - held[0] == pytest.approx(0.05, abs=OH_PERIOD + 1e-9)
    after = [m for _, m in recorder.states if stamp_to_seconds(m.header.stamp) > held[-1]]
    assert after and all(list(m.effort) == [0.0, 0.0] for m in after)


def test_realtime_overruns_are_counted_warned_and_reported_in_diagnostics(realtime):
    # 400 us / 40 = 10 us ticks: no Python executor keeps up, so nearly every tick overruns.
    simulator, recorder = realtime(robot="deluca_1989", realtime_factor=40.0)
    recorder.wait_for(lambda: recorder.diagnostics, timeout=5.0, what="/diagnostics")
    assert simulator.overrun_count > 10 and simulator.missed_tick_count >= simulator.overrun_count
    status = recorder.diagnostics[-1].status[0]
    values = {item.key: item.value for item in status.values}
    assert status.level == status.WARN and int(values["overruns"]) > 0
    assert values["stepping_mode"] == "realtime"
    recorder.wait_for(lambda: any("realtime overrun" in entry.msg for entry in recorder.log),
                      what="warning")


def test_realtime_pause_stops_steps_and_publishing(realtime):
    simulator, recorder = realtime(robot="oh_1988")
    recorder.wait_for(lambda: len(recorder.states) > 5, what="states")
    from std_srvs.srv import SetBool
    client = recorder.node.create_client(SetBool, "sim_bridge/pause")
    assert client.wait_for_service(timeout_sec=5.0)
    future = client.call_async(SetBool.Request(data=True))
    recorder.wait_for(future.done, what="pause")
    steps, count = simulator.step_count, len(recorder.states)
    time.sleep(0.3)
    assert simulator.step_count == steps and len(recorder.states) == count
    future = client.call_async(SetBool.Request(data=False))
    recorder.wait_for(future.done, what="resume")
    recorder.wait_for(lambda: len(recorder.states) > count + 20, what="states after resume")
    stamps = [stamp_to_seconds(m.header.stamp) for _, m in recorder.states]
    # the pause is not simulated time
    np.testing.assert_allclose(np.diff(stamps), OH_PERIOD, rtol=1e-6)
