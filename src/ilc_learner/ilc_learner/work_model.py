"""How the learner node's two threads share its work (no rclpy here: testable without ROS).

Threads
  E, the executor's thread: every ROS callback of the node (the trial_finished subscription, the
      services, the timers). The parameter callbacks run there too, or in the thread of whoever
      calls ``Node.set_parameters`` directly (a test).
  W, the learning worker (``learning_worker.LearningWorker``): one thread, learning trials in
      order. Reading a bag and certifying a law take seconds; E goes on meanwhile.

Who may touch what
  1. The ``LearningSession`` (its store, law, guard, scenario) is used by both, and only inside
     ``with shared_session as session:`` (``SharedSession``), which holds its lock: W while it
     learns one trial, E while it serves a memory, rolls back, resets, retunes or sets the guard.
     Uses never nest, and nobody waits for the other thread while holding the lock.
  2. E decides without waiting for a learning in progress (whether a request must wait, whether an
     announcement is a repeat) on ``SharedSession.latest_state``: the store's state (an immutable
     ``StoreState``) as the last use of the session left it, published as that use ends.
  3. W tells E what it did through one queue, ``HandOff``, as typed events (``TrialLearned``,
     ``BagAnswered``, ``StoreProblem``), in the order it did it. Posting wakes E; E takes them all
     at once (``HandOff.take_all``) and acts on them in order. E's timer takes them too, so a lost
     wake-up only delays them.
  4. E gives W work only through ``LearningWorker``'s methods, which queue it on W.
  5. Everything else belongs to one thread. W's: the trials pending in order, the store problem.
     E's: ``InFlight`` (the trials handed to W and not reported back), ``WaitingRequests``, the
     last report, the diagnostics figures, the publishers and services. E learns of the store
     problem only from ``StoreProblem`` events.
"""

from __future__ import annotations

import collections
import dataclasses
import queue
import threading
import time
from typing import Any, Callable, Counter, List, Union

from ilc_core.learning import LearningReport, LearningSession, StoreState


class SharedSession:
    """The learning session both threads use: ``with shared as session:`` holds its lock.

    Parameters
    ----------
    session : LearningSession
        The session; nobody keeps another reference to it for use outside ``with``.
    """

    def __init__(self, session: LearningSession):
        self._session = session
        self._lock = threading.Lock()
        self._latest_lock = threading.Lock()  # held only to swap or read one reference
        self._latest: StoreState = session.store.state

    def __enter__(self) -> LearningSession:
        self._lock.acquire()
        return self._session

    def __exit__(self, *exception) -> None:
        try:
            with self._latest_lock:
                self._latest = self._session.store.state
        finally:
            self._lock.release()

    @property
    def unlocked(self) -> LearningSession:
        """The session without its lock: only for a caller that knows the worker is idle (a test
        looking at a node, the node's set-up before any work is queued)."""
        return self._session

    @property
    def latest_state(self) -> StoreState:
        """The store's state as the last use of the session left it (no wait for one in
        progress)."""
        with self._latest_lock:
            return self._latest


@dataclasses.dataclass(frozen=True)
class TrialLearned:
    """W learned from a trial (or recorded it as rejected): E publishes its report and memory."""

    report: LearningReport


@dataclasses.dataclass(frozen=True)
class BagAnswered:
    """W is done with a learn_from_bag request: E answers it with ``report``."""

    ticket: Any
    trial_index: int  # as requested (0: the trial the bag records)
    dry_run: bool
    report: LearningReport


@dataclasses.dataclass(frozen=True)
class StoreProblem:
    """Why the store holds trials back (``reason``), or "" once it takes them again."""

    reason: str


Event = Union[TrialLearned, BagAnswered, StoreProblem]


class HandOff:
    """W -> E: the events of the learning, in the order they were posted.

    Parameters
    ----------
    wake : callable
        Called (on the posting thread) after each post: asks E to take the events soon.
    """

    def __init__(self, wake: Callable[[], None]):
        self._events: "queue.SimpleQueue[Event]" = queue.SimpleQueue()
        self._wake = wake

    def post(self, event: Event) -> None:
        """Any thread: hand ``event`` to E."""
        self._events.put(event)
        self._wake()

    def take_all(self) -> List[Event]:
        """E: every event posted so far, oldest first (none twice)."""
        taken = []
        while True:
            try:
                taken.append(self._events.get_nowait())
            except queue.Empty:
                return taken


class InFlight:
    """E's own: the trials handed to W whose reports (or answers) have not come back yet."""

    def __init__(self):
        self.announced: "collections.OrderedDict[int, str]" = collections.OrderedDict()  # k -> bag
        self._requested: Counter[int] = collections.Counter()  # learn_from_bag, not a dry run

    def announce(self, k: int, bag: str) -> None:
        self.announced[k] = bag

    def request(self, k: int) -> None:
        self._requested[k] += 1

    def answered(self, k: int) -> None:
        self._requested[k] -= 1
        if self._requested[k] <= 0:
            del self._requested[k]

    def reported(self, k: int) -> None:
        self.announced.pop(k, None)

    def __contains__(self, k: int) -> bool:
        return k in self.announced or k in self._requested


@dataclasses.dataclass(eq=False)  # each request is itself: compared by identity
class Waiter:
    """A get_next_memory request for trial ``trial_index``, waiting for the trial before."""

    trial_index: int
    ticket: Any
    deadline: float  # time.monotonic()
    # Trial k-1 was seen in flight: once it is not, its learning ended (learned, or held back by
    # the store) and the request is answered. Never seen: its announcement is still on its way.
    saw_trial_before: bool


class WaitingRequests:
    """E's own: the get_next_memory requests that wait for the trial before theirs.

    Parameters
    ----------
    in_flight : InFlight
        The trials handed to W, which a request for the trial after waits for.
    wait_timeout : float
        Seconds a request waits at most (then it is answered with the memory in force).
    clock : callable
        Seconds, monotonic.
    """

    def __init__(self, in_flight: InFlight, wait_timeout: float,
                 clock: Callable[[], float] = time.monotonic):
        self._in_flight = in_flight
        self._wait_timeout = wait_timeout
        self._clock = clock
        self._waiting: List[Waiter] = []  # in arrival order

    def must_wait(self, k: int, state: StoreState) -> bool:
        """Whether a request for trial k (0: the latest) waits: trial k-1 is in flight, or it is
        the next trial to learn and its announcement may still be on its way."""
        return k != 0 and (k - 1 in self._in_flight or k == state.next_trial_index + 1)

    def add(self, k: int, ticket) -> None:
        deadline = self._clock() + self._wait_timeout
        self._waiting.append(Waiter(k, ticket, deadline, k - 1 in self._in_flight))

    def due(self, state: StoreState) -> List[Waiter]:
        """The requests to answer now (removed from those waiting): trial k-1 was in flight and
        no longer is, or is learned, or the wait timed out."""
        now = self._clock()
        ready = [waiter for waiter in self._waiting
                 if now >= waiter.deadline or self._over(waiter, state)]
        self._waiting = [waiter for waiter in self._waiting if waiter not in ready]
        return ready

    def _over(self, waiter: Waiter, state: StoreState) -> bool:
        if waiter.trial_index - 1 in self._in_flight:
            waiter.saw_trial_before = True
            return False
        # not (or no longer) in flight: wait on only for an announcement that may be on its way
        return waiter.saw_trial_before or waiter.trial_index != state.next_trial_index + 1

    def learned(self, state: StoreState) -> List[Waiter]:
        """The requests whose memory is learned (removed): at shutdown the others stay
        unanswered."""
        ready = [waiter for waiter in self._waiting
                 if waiter.trial_index <= state.next_trial_index]
        self._waiting = [waiter for waiter in self._waiting if waiter not in ready]
        return ready

    def __len__(self) -> int:
        return len(self._waiting)
