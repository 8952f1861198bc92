"""The learner's threading model without ROS (ilc_learner.work_model, ilc_learner.learning_worker):
the hand-off keeps every event once and in order, a waiting request is answered when (and only
when) its wait is over, and the learning thread turns refusals and bugs into reports, with the
bug's traceback in the log."""

import dataclasses
import threading
import types

from ilc_core.learning import Action, LearningReport, StoreState
from ilc_core.learning.store import StoreWriteError
from ilc_core.trial import ILCInputError
from ilc_learner.learning_worker import LearningWorker
from ilc_learner.work_model import (BagAnswered, HandOff, InFlight, SharedSession, StoreProblem,
                                    TrialLearned, WaitingRequests)


class Log:
    def __init__(self):
        self.lines = []

    def info(self, message):
        self.lines.append(("info", message))

    def error(self, message):
        self.lines.append(("error", message))

    def errors(self):
        return [message for severity, message in self.lines if severity == "error"]


class FakeSession:
    """What the worker asks of a LearningSession; ``learn_bag`` does what ``outcomes`` say."""

    def __init__(self, *outcomes):
        self.store = types.SimpleNamespace(state=StoreState(), law_state=lambda: None)
        self.scenario = types.SimpleNamespace(law=object())
        self.outcomes = list(outcomes)

    def learn_bag(self, bag_path, trial_index=0, dry_run=False):
        outcome = self.outcomes.pop(0)
        if isinstance(outcome, BaseException):
            raise outcome
        if not dry_run:
            state = self.store.state
            self.store.state = dataclasses.replace(state, next_trial_index=trial_index + 1,
                                                   learned=state.learned + (trial_index,))
        return LearningReport(trial_index=trial_index, bag_path=bag_path, action=outcome,
                              reason="")

    def learn_recording(self, bag_path):
        raise KeyError("a bug")

    @staticmethod
    def describe_memory(memory_id):
        return f"memory {memory_id}"


def worker_for(session):
    hand_off, log = HandOff(lambda: None), Log()
    return LearningWorker(SharedSession(session), hand_off, log, 5.0), hand_off, log


def test_the_hand_off_gives_every_event_once_in_the_order_each_thread_posted_it():
    wakes = []
    hand_off = HandOff(lambda: wakes.append(1))
    posters, per_poster = 4, 500
    taken, done = [], threading.Event()

    def post(poster):
        for i in range(per_poster):
            hand_off.post(StoreProblem(f"{poster}:{i}"))

    def take():
        while not done.is_set():
            taken.extend(hand_off.take_all())
        taken.extend(hand_off.take_all())

    taker = threading.Thread(target=take)
    taker.start()
    threads = [threading.Thread(target=post, args=(p,)) for p in range(posters)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    done.set()
    taker.join()
    assert len(taken) == len(wakes) == posters * per_poster
    for poster in range(posters):
        mine = [int(e.reason.split(":")[1]) for e in taken if e.reason.startswith(f"{poster}:")]
        assert mine == list(range(per_poster))


def test_the_latest_state_is_the_one_the_last_use_of_the_session_left():
    session = FakeSession(Action.UPDATED)
    shared = SharedSession(session)
    with shared as used:
        used.learn_bag("bag", trial_index=1)
        assert shared.latest_state.next_trial_index == 1  # a use in progress: the state before it
    assert shared.latest_state.next_trial_index == 2 and shared.latest_state.learned == (1,)


class Clock:
    now = 0.0

    def __call__(self):
        return self.now


def test_a_request_waits_for_its_trial_before_and_only_until_that_is_over():
    clock, in_flight = Clock(), InFlight()
    waiting = WaitingRequests(in_flight, wait_timeout=30.0, clock=clock)
    state = StoreState(next_trial_index=3, memory_for={1: 0, 2: 2, 3: 3}, learned=(1, 2))
    assert not waiting.must_wait(0, state) and not waiting.must_wait(3, state)  # learned: at once
    assert waiting.must_wait(4, state)  # trial 3's announcement may be on its way
    assert not waiting.must_wait(5, state)  # nothing in flight says trial 4 is coming
    waiting.add(4, "for trial 4")
    assert waiting.due(state) == []  # nothing else happening does not end the wait
    in_flight.announce(3, "bag 3")
    assert waiting.due(state) == []
    in_flight.reported(3)  # learned: the state says so by then
    learned = dataclasses.replace(state, next_trial_index=4, memory_for={**state.memory_for, 4: 4},
                                  learned=(1, 2, 3))
    assert [w.ticket for w in waiting.due(learned)] == ["for trial 4"] and len(waiting) == 0


def test_a_request_is_answered_once_its_trial_before_is_held_back_or_when_it_times_out():
    clock, in_flight = Clock(), InFlight()
    waiting = WaitingRequests(in_flight, wait_timeout=30.0, clock=clock)
    state = StoreState()
    in_flight.request(1)  # learn_from_bag for trial 1
    waiting.add(2, "held back")
    in_flight.answered(1)  # answered "not learned yet": the store held it back
    assert [w.ticket for w in waiting.due(state)] == ["held back"]
    waiting.add(2, "in vain")
    clock.now = 29.0
    assert waiting.due(state) == []
    clock.now = 30.0
    assert [w.ticket for w in waiting.due(state)] == ["in vain"]


def test_at_shutdown_only_the_requests_whose_memory_is_learned_are_answered():
    waiting = WaitingRequests(InFlight(), wait_timeout=30.0, clock=Clock())
    waiting.add(1, "learned")
    waiting.add(2, "not learned")
    assert [w.ticket for w in waiting.learned(StoreState())] == ["learned"] and len(waiting) == 1


def test_a_refusal_is_a_rejected_report_and_a_bug_one_with_its_traceback_in_the_log():
    session = FakeSession(ILCInputError("the store is damaged"), KeyError("a bug"))
    worker, hand_off, log = worker_for(session)
    worker.learn(1, "bag 1")
    worker.answer("ticket", 2, "bag 2", dry_run=False).result(timeout=60)
    worker.shutdown()
    learned, reported, answered = hand_off.take_all()
    assert isinstance(learned, TrialLearned) and learned.report.action == Action.REJECTED
    assert learned.report.reason == "learning failed: ILCInputError: the store is damaged"
    assert isinstance(reported, TrialLearned) and isinstance(answered, BagAnswered)
    assert answered.ticket == "ticket" and answered.report is reported.report
    assert answered.report.action == Action.REJECTED and "KeyError" in answered.report.reason
    errors = log.errors()  # the refusal: its report only; the bug: its traceback
    assert len(errors) == 1 and errors[0].startswith("trial 2: learning failed:\nTraceback")
    assert "KeyError: 'a bug'" in errors[0]


def test_a_bug_in_any_work_of_the_worker_is_logged_with_its_traceback():
    worker, hand_off, log = worker_for(FakeSession())
    worker.learn_recording("a watched bag").result(timeout=60)
    worker.shutdown()
    assert hand_off.take_all() == []
    [error] = log.errors()
    assert error.startswith("learning worker: _learn_recording failed:\nTraceback")
    assert "KeyError: 'a bug'" in error


def test_a_trial_the_store_cannot_take_is_held_back_said_once_and_learned_first_later():
    full = StoreWriteError("disk full")
    worker, hand_off, log = worker_for(FakeSession(full, full, Action.UPDATED, Action.UPDATED))
    worker.learn(1, "bag 1")
    worker.retry()
    worker.learn(2, "bag 2").result(timeout=60)  # trial 1 first, then trial 2
    worker.shutdown()
    events = hand_off.take_all()
    problem = "the memory store could not take trial 1: disk full"
    assert events == [StoreProblem(problem), StoreProblem(""), events[2], events[3]]
    assert [e.report.trial_index for e in events[2:]] == [1, 2]
    assert len(log.errors()) == 1 and "trial 1 not learned: disk full" in log.errors()[0]
    assert ("info", "trial 1: the memory store takes trials again") in log.lines


def test_nothing_is_queued_once_the_worker_is_shut_down():
    worker, hand_off, log = worker_for(FakeSession(Action.UPDATED))
    worker.shutdown()
    assert worker.retry() is None and worker.learn(1, "bag 1") is None
    assert hand_off.take_all() == [] and log.lines == []
