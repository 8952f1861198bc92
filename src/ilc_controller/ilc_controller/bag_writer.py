"""A trial's bag written off the control path: one worker thread, one bag at a time, in order.

Writing a 9 s trial's bag takes 0.5-1.2 s. Written in the executor's thread it would leave the
robot without commands for that long (between_trials.py holds the arm meanwhile), so the node
hands the trial's recording over whole (``TrialLoop.hand_over``: its buffers read-only, nothing
shared that either side changes) and announces the trial from its own thread once ``collect``
returns the written bag. The node polls ``collect`` on its 20 ms timer (rclpy's EventsExecutor,
which ``ilc run`` composes the simulator and the controller on, supports no guard conditions);
``on_written``, called on the worker's thread after each bag, is for a caller that can be woken.

The writing is CPU-bound Python (rosbags serializes every message) and holds the interpreter lock;
the executor's thread gets it back only once it has waited the interpreter's switch interval (5 ms
by default), and it waits again at every release in a callback (rcl's wait, take, publish). A
writer therefore lowers that interval to SWITCH_INTERVAL: measured with the 9 s trial of the 1989
arm (22,501 samples, a 3 s write on this busy 2-core machine) and the simulator stepping in
realtime every 4 ms in the same process, the interval between two commands during the write was
12 ms median, 130 ms at most at 5 ms; 5.4 ms median, 28 ms at most at 0.5 ms (the trial's own:
4.1 ms, 27 ms), the write about as fast (3.0 s, 2.9 s). No rclpy here.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import pathlib
import sys
import threading
import time
from typing import Callable, List, Optional

from ilc_core.trial_bag import TrialRecording

from .bags import BagNotWritten, write_bag

# s, the longest the executor's thread waits for the interpreter lock (see above)
SWITCH_INTERVAL = 0.0005


@dataclasses.dataclass(frozen=True)
class BagJob:
    """A trial's recording to write in ``directory`` (``storage``); ``loop_wall_s``, the trial
    loop's wall time, is carried for the announcement's log."""

    recording: TrialRecording
    directory: str
    storage: str
    loop_wall_s: float = 0.0


@dataclasses.dataclass(frozen=True)
class WrittenBag:
    """What became of a job: its bag at ``path``, or ``failure`` (nothing left at ``path``)."""

    job: BagJob
    path: pathlib.Path
    failure: Optional[BagNotWritten]
    write_seconds: float


class BagWriter:
    """Writes the jobs submitted, one at a time in submission order, on a thread of its own."""

    def __init__(self, on_written: Callable[[], None] = lambda: None, write=write_bag,
                 clock=time.monotonic):
        self._on_written, self._write, self._clock = on_written, write, clock
        # lowered, never raised (the whole process's setting)
        if sys.getswitchinterval() > SWITCH_INTERVAL:
            sys.setswitchinterval(SWITCH_INTERVAL)
        self._worker = concurrent.futures.ThreadPoolExecutor(max_workers=1,
                                                             thread_name_prefix="bag_writer")
        self._lock = threading.Lock()
        # in submission order, until collected
        self._futures: collections.deque = collections.deque()

    @property
    def busy(self) -> bool:
        """A job submitted and not yet collected."""
        with self._lock:
            return bool(self._futures)

    def submit(self, job: BagJob) -> None:
        """Queue ``job``; returns at once."""
        with self._lock:
            future = self._worker.submit(self._run, job)
            self._futures.append(future)
        future.add_done_callback(lambda _: self._on_written())

    def _run(self, job: BagJob) -> WrittenBag:
        began = self._clock()
        try:
            path, failure = self._write(job.directory, job.recording, job.storage), None
        except BagNotWritten as error:
            # write_bag's every failure: a full disk, or ours (is_a_bug)
            path, failure = error.path, error
        except Exception as error:
            # another write function's: never lost in the future, nor announced as a bag
            path = pathlib.Path(job.directory)
            failure = BagNotWritten(path, error)
        return WrittenBag(job, pathlib.Path(path), failure, self._clock() - began)

    def collect(self) -> List[WrittenBag]:
        """The bags written since the last call, in submission order (a job still being written
        holds back the ones after it)."""
        done = []
        with self._lock:
            while self._futures and self._futures[0].done():
                done.append(self._futures.popleft().result())
        return done

    def close(self) -> None:
        """Write what was submitted, then stop the thread (joined); ``collect`` still returns
        it."""
        self._worker.shutdown(wait=True)
