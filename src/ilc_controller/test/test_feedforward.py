"""Which memory a trial plays: a fitting memory re-ordered by name, anything else refused with a
reason."""

import math

import numpy as np

from ilc_controller.feedforward import NONE, PLAYED, REFUSED, choose_memory
from ilc_core.memory_message import build_memory_message
from ilc_ros.messages import MESSAGE_CLASSES
from ilc_core.trial import Memory, MemoryProvenance

JOINTS, PERIOD, N = ("joint2", "joint3"), 4e-4, 50


def message(names=JOINTS, period=PERIOD, n=N, injection="effort", trial_index=3, values=None):
    data = np.column_stack([np.full(n, 1.0 + i) for i in range(len(names))]) \
        if values is None else values
    memory = Memory(tuple(names), period, data, trial_index=trial_index, injection=injection,
                    provenance=MemoryProvenance(law="test", source_trial_index=2))
    return build_memory_message(memory, MESSAGE_CLASSES)


def choose(**kwargs):
    return choose_memory(3, JOINTS, PERIOD, N, "effort", **kwargs)


def test_no_learner_gives_zeros_and_says_so():
    choice = choose(service_problem="learner service x did not answer within 1 s")
    assert choice.status == NONE and "did not answer" in choice.reason \
        and "zero feedforward" in choice.reason
    assert choice.values.shape == (N, 2) and not np.any(choice.values)
    assert choice.memory.provenance.details["status"] == NONE and choice.memory.trial_index == 3


def test_a_memory_in_another_joint_order_is_reordered_by_name():
    choice = choose(service_message=message(names=("joint3", "joint2")))
    assert choice.status == PLAYED and choice.source == "service"
    np.testing.assert_array_equal(choice.values[0], [2.0, 1.0])  # joint3 had 1.0, joint2 had 2.0
    assert choice.memory.joint_names == JOINTS and choice.memory.provenance.law == "test"


def test_memories_that_do_not_fit_are_refused_naming_the_problem():
    with_nan = message()
    data = np.array(with_nan.values.data)
    # joint3, sample 7: a learner's bug, not something Memory would let through
    data[N + 7] = math.nan
    with_nan.values.data = data.tolist()
    for bad, problem in ((message(names=("joint2", "joint4")), "not the trial's joints"),
                         (message(names=("joint2",), values=np.ones((N, 1))),
                          "not the trial's joints"),
                         (message(period=1e-3), "sample period"),
                         (message(n=N - 1), "49 samples"),
                         (message(injection="position_reference"),
                          "'position_reference' injection"),
                         (with_nan, "non-finite")):
        choice = choose(service_message=bad)
        assert choice.status == REFUSED and problem in choice.reason, choice.reason
        assert not np.any(choice.values)


def test_a_topic_memory_counts_only_for_its_own_trial_or_any_trial_when_its_index_is_zero():
    assert choose(topic_message=message(trial_index=2)).status == NONE
    assert "is for trial 2" in choose(topic_message=message(trial_index=2)).reason
    for index in (3, 0):
        choice = choose(topic_message=message(trial_index=index))
        assert choice.status == PLAYED and choice.source == "topic"
    # the service wins over the topic
    assert choose(service_message=message(trial_index=3),
                  topic_message=message(trial_index=0)).source == "service"


def test_a_silent_learner_with_fallback_hold_replays_the_last_memory_else_zeros_saying_why():
    held = Memory(JOINTS, PERIOD, np.full((N, 2), 0.5), trial_index=2,
                  provenance=MemoryProvenance(law="test"))
    silent = "learner service x did not answer within 10 s"
    choice = choose(service_problem=silent, fallback="hold", held=held)
    assert choice.status == PLAYED and choice.source == "held" and choice.fallback == "hold"
    assert choice.memory is held and "holding the memory of trial 2 played last" in choice.reason
    nothing = choose(service_problem=silent, fallback="hold", held=None)
    assert nothing.status == NONE and nothing.fallback == "hold" \
        and "no memory was played before" in nothing.reason
    zero = choose(service_problem=silent, fallback="zero", held=held)
    assert zero.status == NONE and zero.fallback == "zero" and not np.any(zero.values)
    # a memory pushed on the topic for this trial still wins over the fallback
    topic = choose(service_problem=silent, fallback="hold", held=held,
                   topic_message=message(trial_index=3))
    assert topic.status == PLAYED and topic.source == "topic" and topic.fallback == ""


def test_a_pending_call_is_sent_when_ready_again_while_silent_and_ends_with_any_of_its_answers():
    from ilc_controller.service_call import PendingCall

    class Future:
        def __init__(self):
            self.callbacks = []

        def add_done_callback(self, callback):
            self.callbacks.append(callback)

    class Client:
        ready, sent = False, []

        def service_is_ready(self):
            return self.ready

        def call_async(self, request):
            self.sent.append(Future())
            return self.sent[-1]

    now, client = [0.0], Client()
    call = PendingCall.start(client, "request", 10.0, None, None, clock=lambda: now[0])
    # not there yet
    assert call.resend_after == 2.0 and call.poll(0.0, print) == "wait" and not client.sent
    client.ready = True
    assert call.poll(0.1, print) == "send" and len(client.sent) == 1
    assert call.poll(1.0, print) == "wait"
    assert call.poll(2.2, print) == "send" and len(client.sent) == 2  # silent: asked again
    assert call.owns(client.sent[0]) and call.owns(client.sent[1]) and not call.owns(Future())
    assert call.poll(10.1, print) == "timeout"
