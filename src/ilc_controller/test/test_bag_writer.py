"""The bag writer without ROS: one bag at a time in the order handed over, the submitter never
waiting on a slow write, a failure carried to the announcement, and close() writing what is
left."""

import errno
import pathlib
import sys
import threading
import time

import numpy as np
import pytest

from ilc_controller.bag_writer import SWITCH_INTERVAL, BagJob, BagWriter
from ilc_controller.bags import BagNotWritten
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.feedforward import zero_memory
from ilc_controller.trial_loop import TrialLoop
from ilc_core import trajectories
from ilc_core.trial_bag import read_trial_bag

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 2.5e-3, 2_500_000
WAIT = 30.0  # s: generous, for a busy machine; nothing here measures pace


def played_loop(trial_index=1, n=21):
    """A trial played to its end on states that follow the reference exactly."""
    reference = trajectories.quintic_point_to_point(JOINTS, [0.0, -0.8], [0.2, -0.6], 0.04,
                                                    (n - 1) * PERIOD, PERIOD)
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[300.0, 100.0], kd=[28.0, 6.0])
    choice = zero_memory(JOINTS, PERIOD, n, "effort", trial_index, "none", "test")
    loop = TrialLoop(law, reference, choice, trial_index)
    for k in range(n):
        loop.step(k * PERIOD_NS, list(JOINTS), reference.position[k], reference.velocity[k])
    return loop


def job(trial_index, directory="unused"):
    return BagJob(played_loop(trial_index).hand_over(), str(directory), "mcap")


class Writes:
    """A write function that records which trial it writes, and how many it writes at once;
    trial k waits for ``release[k]`` when given."""

    def __init__(self, release=None, seconds=None):
        self.release, self.seconds = release or {}, seconds or {}
        self.order, self.at_once, self.most_at_once = [], 0, 0
        self.started = {k: threading.Event() for k in range(1, 10)}
        self.lock = threading.Lock()

    def __call__(self, directory, recording, storage):
        k = recording.trial_index
        with self.lock:
            self.at_once += 1
            self.most_at_once = max(self.most_at_once, self.at_once)
            self.order.append(k)
        self.started[k].set()
        if k in self.release:
            assert self.release[k].wait(WAIT)
        time.sleep(self.seconds.get(k, 0.0))
        with self.lock:
            self.at_once -= 1
        return f"{directory}/trial_{k:04d}"


def collected(writer, count):
    done = []
    deadline = time.monotonic() + WAIT
    while len(done) < count and time.monotonic() < deadline:
        done += writer.collect()
        time.sleep(0.005)
    return done


def test_bags_are_written_one_at_a_time_in_the_order_handed_over_and_collected_in_that_order():
    writes = Writes(seconds={1: 0.2, 2: 0.0, 3: 0.1})  # the first is the slowest
    woken = []
    writer = BagWriter(lambda: woken.append(1), writes)
    for k in (1, 2, 3):
        writer.submit(job(k))
    done = collected(writer, 3)
    writer.close()
    assert [written.job.recording.trial_index for written in done] == [1, 2, 3]
    assert writes.order == [1, 2, 3] and writes.most_at_once == 1
    assert [str(written.path) for written in done] == ["unused/trial_0001", "unused/trial_0002",
                                                       "unused/trial_0003"]
    assert all(written.failure is None and written.write_seconds >= 0.0 for written in done)
    assert len(woken) == 3 and not writer.busy


def test_the_submitter_never_waits_for_a_slow_write_and_a_bag_under_way_holds_back_the_next():
    release = {1: threading.Event()}
    writes, woken = Writes(release), threading.Event()
    writer = BagWriter(woken.set, writes)
    try:
        writer.submit(job(1))
        writer.submit(job(2))  # returns while trial 1 is still being written
        assert writes.started[1].wait(WAIT)
        assert writer.busy and writer.collect() == [] and not woken.is_set()
        assert writes.order == [1]  # trial 2 waits for trial 1
        release[1].set()
        assert woken.wait(WAIT)
        done = collected(writer, 2)
        assert [written.job.recording.trial_index for written in done] == [1, 2]
    finally:
        release[1].set()
        writer.close()


def test_a_write_that_fails_comes_back_as_its_failure_and_the_next_bag_is_still_written():
    def full_disk(directory, recording, storage):
        if recording.trial_index == 1:
            raise BagNotWritten(directory / "trial_0001",
                                OSError(errno.ENOSPC, "No space left on device"))
        if recording.trial_index == 2:
            raise KeyError("a bug")
        return directory / f"trial_{recording.trial_index:04d}"

    writer = BagWriter(write=full_disk)
    for k in (1, 2, 3):
        writer.submit(BagJob(played_loop(k).hand_over(), pathlib.Path("/disk"), "mcap"))
    writer.close()
    first, second, third = writer.collect()
    assert str(first.failure) == ("the trial's bag could not be written "
                                  "(/disk/trial_0001: No space left on device)")
    assert not first.failure.is_a_bug and str(first.path) == "/disk/trial_0001"
    assert second.failure.is_a_bug and "KeyError" in str(second.failure)
    assert third.failure is None and str(third.path) == "/disk/trial_0003"


def test_close_writes_what_was_handed_over_then_stops_its_thread():
    writes = Writes(seconds={1: 0.2, 2: 0.2})
    writer = BagWriter(write=writes)
    writer.submit(job(1))
    writer.submit(job(2))
    writer.close()
    assert writes.order == [1, 2] and [written.job.recording.trial_index
                                       for written in writer.collect()] == [1, 2]
    assert not [thread for thread in threading.enumerate() if thread.name.startswith("bag_writer")]


def test_the_recording_handed_over_is_written_as_the_trial_s_bag_and_the_loop_cannot_change_it(
        tmp_path):
    loop = played_loop(7)
    recording = loop.hand_over()
    with pytest.raises(ValueError, match="read-only"):
        loop.position[0, 0] = 1.0
    writer = BagWriter()
    writer.submit(BagJob(recording, str(tmp_path), "mcap"))
    writer.close()
    (written,) = writer.collect()
    assert written.failure is None and written.path == tmp_path.resolve() / "trial_0007"
    record = read_trial_bag(written.path)
    np.testing.assert_array_equal(record.trial.position, loop.reference.position)


def test_with_trial_compression_zstd_the_bag_is_written_compressed_and_reads_as_the_same_trial(
        tmp_path):
    import functools
    from ilc_controller.bags import write_bag
    loop = played_loop(3)
    # as the node builds it
    writer = BagWriter(write=functools.partial(write_bag, compression="zstd"))
    writer.submit(BagJob(loop.hand_over(), str(tmp_path), "mcap"))
    writer.close()
    (written,) = writer.collect()
    assert sorted(p.name for p in written.path.iterdir()) == ["metadata.yaml",
                                                              "trial_0003.mcap.zstd"]
    np.testing.assert_array_equal(read_trial_bag(written.path).trial.position,
                                  loop.reference.position)


def test_a_writer_lowers_the_interpreter_s_switch_interval_and_never_raises_it():
    before = sys.getswitchinterval()
    try:
        sys.setswitchinterval(0.005)
        BagWriter().close()
        assert sys.getswitchinterval() == pytest.approx(SWITCH_INTERVAL)
        sys.setswitchinterval(0.0001)
        BagWriter().close()
        assert sys.getswitchinterval() == pytest.approx(0.0001)
    finally:
        sys.setswitchinterval(before)
