"""The realtime answer counter without ROS: on time, late, missed, per epoch."""

import pytest

from ilc_formats.stamps import split_seconds
from sim_bridge.command_lateness import CommandLateness

PERIOD = 4e-4  # 2.5 kHz; the timeout of 50 ms is 125 periods


def stamp(k):
    return split_seconds(k * PERIOD)


def test_an_answer_before_the_next_step_is_on_time_and_after_it_late():
    counter = CommandLateness(PERIOD, 0.05)
    counter.state_published(stamp(0))
    counter.command_arrived(stamp(0))          # before step 1
    counter.state_published(stamp(1))
    counter.state_published(stamp(2))          # step 2 began without the answer to 1
    counter.command_arrived(stamp(1))
    counter.command_arrived(stamp(2))
    counts = counter.counts()
    assert (counts.on_time, counts.late, counts.missed, counts.samples) == (2, 1, 0, 3)
    assert counter.late_total == 1 and counter.missed_total == 0


def test_unanswered_states_inside_the_answered_span_are_missed_those_outside_are_not_samples():
    counter = CommandLateness(PERIOD, 0.05)
    for k in range(10):
        counter.state_published(stamp(k))
        if k in (2, 3, 5, 7):                  # 0-1 before a controller, 4 and 6 lost, 8-9 after
            counter.command_arrived(stamp(k))
    counts = counter.counts()
    assert counts.samples == 6 and counts.missed == 2 and counts.on_time == 4
    assert (counts.leading_unanswered, counts.trailing_unanswered, counts.states) == (2, 2, 10)
    assert counts.on_time + counts.late + counts.missed == counts.samples


def test_an_answer_older_than_the_command_timeout_is_missed_not_late():
    counter = CommandLateness(PERIOD, 0.05)
    for k in range(200):
        counter.state_published(stamp(k))
    counter.command_arrived(stamp(199 - 125))  # exactly the timeout old: still late
    counter.command_arrived(stamp(199 - 126))  # older: missed
    counts = counter.counts()
    assert (counts.late, counts.too_late, counts.missed, counts.samples) == (1, 1, 1, 2)


def test_duplicates_and_unknown_stamps_are_counted_apart():
    counter = CommandLateness(PERIOD, 0.05)
    counter.state_published(stamp(0))
    counter.command_arrived(stamp(0))
    counter.command_arrived(stamp(0))
    counter.command_arrived(stamp(7))          # never published
    counts = counter.counts()
    assert (counts.on_time, counts.duplicates, counts.unmatched, counts.samples) == (1, 1, 1, 1)


def test_a_reset_starts_an_epoch_and_keeps_the_last_one_and_the_totals():
    counter = CommandLateness(PERIOD, 0.05)
    for k in range(3):
        counter.state_published(stamp(k))
    counter.command_arrived(stamp(0))
    counter.command_arrived(stamp(2))          # 1 missed
    counter.new_epoch()
    counter.state_published(stamp(0))          # the clock restarts at the reset
    counter.state_published(stamp(1))
    counter.command_arrived(stamp(0))          # late: the stamp is this epoch's
    assert counter.last_epoch.missed == 1 and counter.last_epoch.samples == 3
    counts = counter.counts()
    assert (counts.late, counts.samples, counts.trailing_unanswered) == (1, 1, 1)
    assert (counter.late_total, counter.missed_total) == (2, 1)  # 0 came late in the first
    values = counter.diagnostic_values()
    assert values["epoch_late"] == 1 and values["missed_commands"] == 1
    assert values["epoch_samples"] == 1 and values["resets"] == 1


def test_a_bad_period_is_refused():
    with pytest.raises(ValueError, match="time_step"):
        CommandLateness(0.0, 0.05)
