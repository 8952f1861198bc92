"""The simulator node's reports without ROS: the /diagnostics window, the ~/reset request checks
and when an effort command counts as sent."""

import pytest

from sim_bridge.commands import command_time
from sim_bridge.errors import SimulatorInputError
from sim_bridge.stepping_report import SteppingWindow, reset_targets, stepping_values


def test_the_window_gives_the_rate_and_the_callback_time_per_step():
    values, window = stepping_values(SteppingWindow(10.0, 100, 0.5), steps=2600,
                                     callback_seconds=0.75, overruns=2, missed_ticks=5,
                                     rejected_commands=3, stepping_mode="realtime", paused=False,
                                     sim_time=1.0, time_step=4e-4, now=11.0)
    assert values["steps_per_wall_second"] == 2500.0 and values["real_time_factor"] == 1.0
    assert values["callback_us_per_step"] == 100.0  # 0.25 s over 2500 steps
    assert (values["overruns"], values["missed_ticks"], values["rejected_commands"]) == (2, 5, 3)
    assert window == SteppingWindow(11.0, 2600, 0.75)
    idle, _ = stepping_values(window, steps=2600, callback_seconds=0.75, overruns=2,
                              missed_ticks=5, rejected_commands=3, stepping_mode="realtime",
                              paused=True, sim_time=1.0, time_step=4e-4, now=12.0)
    assert idle["steps_per_wall_second"] == 0.0 and idle["callback_us_per_step"] == 0.0


def test_a_reset_request_is_checked_and_keyed_by_joint():
    assert reset_targets(["a", "b"], [0.1, 0.2], []) == ({"a": 0.1, "b": 0.2}, None)
    assert reset_targets(["a"], [0.1], [1.0]) == ({"a": 0.1}, {"a": 1.0})
    with pytest.raises(SimulatorInputError, match="2 joint_names but 1 positions"):
        reset_targets(["a", "b"], [0.1], [])
    with pytest.raises(SimulatorInputError, match="give none for zero"):
        reset_targets(["a", "b"], [0.1, 0.2], [1.0])
    with pytest.raises(SimulatorInputError, match="named twice"):
        reset_targets(["a", "a"], [0.1, 0.2], [])


def test_a_command_counts_as_sent_at_its_stamp_in_lockstep_only():
    assert command_time(0.5, lockstep=True, clock_offset=0.25,
                        simulation_time=0.3).sent == pytest.approx(0.25)
    assert command_time(0.5, lockstep=False, clock_offset=0.0, simulation_time=1.0).sent is None
    assert command_time(0.0, lockstep=True, clock_offset=0.0, simulation_time=1.0).sent is None
    ahead = command_time(2.0, lockstep=True, clock_offset=0.0, simulation_time=1.0)
    assert ahead.sent is None and "ahead of simulation time 1.000000 s" in ahead.future_warning
