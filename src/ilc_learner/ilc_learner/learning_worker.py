"""The learner's learning thread (W in ``work_model``): trials learned one at a time, in order.

No rclpy here. E (the executor's thread) queues work with the public methods; what W did comes
back to E as events on the ``HandOff``. The trials pending in order and the store problem are
W's alone.

A trial the store cannot take (a full disk: ``StoreWriteError``) stays pending, first in line,
with the memory in force unchanged; it is learned again before the next trial, and whenever E
asks (``retry``), until the store takes it.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import traceback
from concurrent.futures import Future
from typing import Callable, Deque, Optional, Protocol

from ilc_core.laws import StatefulLaw
from ilc_core.learning import Action, LearningReport
from ilc_core.learning.store import StoreWriteError
from ilc_core.trial_bag.mcap_bulk import shared_typestore
from ilc_core.trial import ILCInputError

from .work_model import BagAnswered, HandOff, SharedSession, StoreProblem, TrialLearned


class Log(Protocol):
    """What W logs through (the node's rclpy logger: one severity per call site)."""

    def info(self, message: str) -> None: ...
    def error(self, message: str) -> None: ...


@dataclasses.dataclass(frozen=True)
class PendingTrial:
    """A trial to learn from (or, aborted, to note as rejected without reading its bag)."""

    trial_index: int
    bag_path: str
    abort_reason: Optional[str] = None


class LearningWorker:
    """W: one thread that learns, and what only it touches.

    Parameters
    ----------
    shared : SharedSession
        The session, used under its lock.
    hand_off : HandOff
        Where W posts what it did, for E.
    log : Log
        Where W says what E will not (a failure's traceback, the store's problems).
    retry_period_sec : float
        How often E retries a trial held back (said in the log line about it).
    """

    def __init__(self, shared: SharedSession, hand_off: HandOff, log: Log,
                 retry_period_sec: float):
        self._shared, self._hand_off, self._log = shared, hand_off, log
        self._retry_period_sec = retry_period_sec
        self._pool = concurrent.futures.ThreadPoolExecutor(max_workers=1,
                                                           thread_name_prefix="learning")
        self._pending: Deque[PendingTrial] = collections.deque()
        self._store_problem = ""  # why the first pending trial is not learned ("": none held back)
        # rosbags parses every .msg file into the bags' type store once a process (~0.4 s): W
        # does it first, while the first trial runs, not when that trial's bag is read (on the
        # way from trial 1 to trial 2); a failure shows again at that read
        self._pool.submit(shared_typestore)

    # ------------------------------------------------------------------ E: queue work
    # Each returns the queued work's future (done once W is done with it), None once shut down.
    def learn(self, k: int, bag: str) -> Optional[Future]:
        """Learn from announced trial k, after any trial held back before it."""
        return self._submit(self._learn_in_order, PendingTrial(k, bag))

    def note_aborted(self, k: int, bag: str, reason: str) -> Optional[Future]:
        """Record announced trial k as rejected (aborted), in order, without reading its bag."""
        trial = PendingTrial(k, bag, reason or "no reason given")
        return self._submit(self._learn_in_order, trial)

    def answer(self, ticket, k: int, bag: str, dry_run: bool) -> Optional[Future]:
        """A learn_from_bag request, behind every trial queued before it: a BagAnswered event."""
        return self._submit(self._answer, ticket, k, bag, dry_run)

    def learn_recording(self, bag: str) -> Optional[Future]:
        """Every trial of a watched bag not learned yet."""
        return self._submit(self._learn_recording, bag)

    def retry(self) -> Optional[Future]:
        """Try the trials held back again (someone may have freed space); None once shut down."""
        return self._submit(self._learn_pending)

    def shutdown(self) -> None:
        """Let a learning in progress finish (its commit is atomic either way); drop the rest."""
        self._pool.shutdown(wait=True, cancel_futures=True)

    def _submit(self, work: Callable, *arguments) -> Optional[Future]:
        try:
            return self._pool.submit(self._logged, work, *arguments)
        except RuntimeError:  # shut down: the node is stopping, nothing more is learned
            return None

    def _logged(self, work: Callable, *arguments) -> None:
        try:
            work(*arguments)
        except Exception:  # a bug: said with its traceback, not left in a future nobody reads
            self._log.error(f"learning worker: {work.__name__} failed:\n{traceback.format_exc()}")

    # ------------------------------------------------------------------ W
    def _learn_in_order(self, trial: PendingTrial) -> None:
        self._pending.append(trial)
        self._learn_pending()

    def _answer(self, ticket, k: int, bag: str, dry_run: bool) -> None:
        try:
            report = self._learn_requested(k, bag, dry_run)
        except Exception as error:  # a bug: still answered (rejected), its traceback in the log
            report = self._failed(PendingTrial(k, bag), error)
        self._hand_off.post(BagAnswered(ticket, k, dry_run, report))

    def _learn_requested(self, k: int, bag: str, dry_run: bool) -> LearningReport:
        """Learn from trial k's bag, after any trial held back (in order: learning k first would
        leave that one behind for good). A dry run commits nothing and waits for nothing."""
        if dry_run:
            return self._learn_one(PendingTrial(k, bag), dry_run=True)
        self._pending.append(PendingTrial(k, bag))
        report = self._learn_pending()
        if report is None:  # held back with the trials before it; what the service caller is told
            report = LearningReport(trial_index=k, bag_path=bag, action=Action.REJECTED,
                                    reason=f"not learned yet: {self._store_problem}")
        return report

    def _learn_pending(self) -> Optional[LearningReport]:
        """The pending trials in order, each report posted for E, until the store refuses one. The
        report of the last one learned; None when one is still held back."""
        report = None
        while self._pending:
            report = self._learn_one(self._pending[0])
            if report is None:
                return None
            self._pending.popleft()
            if self._store_problem:
                self._log.info(f"trial {report.trial_index}: the memory store takes trials again")
                self._store_problem = ""
                self._hand_off.post(StoreProblem(""))
            self._hand_off.post(TrialLearned(report))
        return report

    def _learn_one(self, trial: PendingTrial, dry_run: bool = False) -> Optional[LearningReport]:
        """The report of ``trial``; None when the store could not take it (it stays pending)."""
        try:
            with self._shared as session:
                k, bag = trial.trial_index, trial.bag_path
                if trial.abort_reason is not None:
                    return session.note_aborted(k, bag, trial.abort_reason)
                return session.learn_bag(bag, trial_index=k, dry_run=dry_run)
        except StoreWriteError as error:  # a full disk: nothing committed moved, tried again
            self._hold_back(trial, error)
            return None
        except ILCInputError as error:  # e.g. a damaged store: rejected, the report says why
            return self._rejected(trial, error)
        except Exception as error:  # a bug: rejected, the store as it was, traceback in the log
            return self._failed(trial, error)

    def _failed(self, trial: PendingTrial, error: Exception) -> LearningReport:
        self._log.error(f"trial {trial.trial_index}: learning failed:\n{traceback.format_exc()}")
        return self._rejected(trial, error)

    @staticmethod
    def _rejected(trial: PendingTrial, error: Exception) -> LearningReport:
        return LearningReport(trial_index=trial.trial_index, bag_path=trial.bag_path,
                              action=Action.REJECTED,
                              reason=f"learning failed: {type(error).__name__}: {error}")

    def _hold_back(self, trial: PendingTrial, error: StoreWriteError) -> None:
        """Trial ``trial`` was learned but not committed. The estimate of a law that keeps one goes
        back to the committed one, so that learning the trial again moves it once, not twice."""
        with self._shared as session:
            law = session.scenario.law
            if isinstance(law, StatefulLaw):
                committed = session.store.law_state()
                if committed is not None:
                    law.load_state(committed)
                else:  # nothing committed yet: the estimate the law starts from
                    law.reset()
            in_force = session.describe_memory(session.store.state.memory_in_force)
        first, k = not self._store_problem, trial.trial_index
        problem = f"the memory store could not take trial {k}: {error}"
        if problem != self._store_problem:
            self._store_problem = problem
            self._hand_off.post(StoreProblem(problem))
        if first:  # one line, not one per retry
            done = "learned" if trial.abort_reason is None else "recorded as rejected"
            self._log.error(f"trial {k} not {done}: {error}; {in_force} stays in force, and trial "
                            f"{k} is {done} once the store can be written (free space; tried "
                            f"every {self._retry_period_sec:g} s and before the next trial)")

    def _learn_recording(self, bag: str) -> None:
        try:
            with self._shared as session:
                reports = session.learn_recording(bag)
        except ILCInputError as error:  # e.g. the store could not take it: said, store as it was
            self._log.error(f"watched bag {bag}: not learned: {error}")
            return
        for report in reports:
            self._hand_off.post(TrialLearned(report))
