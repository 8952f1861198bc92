"""Many get_next_memory and learn_from_bag requests at once, from several clients, while the
learner learns: every answer must be the answer the same request gets when the requests come one
at a time (the memories bit for bit, the same success and message), on both executors the learner
may run on (its ``executor`` parameter: ilc_ros.node_main).

Only requests whose answer does not depend on when they arrive are sent: the memory for a trial
whose trial before is learned, being learned or the next to be (the answer waits for it), the
latest memory (one of the sequential run's), and dry runs of bags already learned from. Requests
for trial k + 2 are sent before the one that learns trial k + 1, so that they must wait for it.
Timeouts are generous; nothing here measures pace.
"""

import copy
import random
import threading

import numpy as np
import pytest

import rclpy.executors
from builtin_interfaces.msg import Time
from ilc_msgs.srv import GetNextMemory, LearnFromBag
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter

from learning_cases import SCENARIO_1989, SHORT, short_1989, simulated, write_bag
from ilc_core.memory_message import memory_from_message
from ilc_core.scenario import parse_override
from ilc_formats.parameter_files import load_parameter_file
from ilc_learner.learner_node import LearnerNode
from ilc_test_support import SpinningExecutor, call_idempotent_service, wait_until

TRIALS = 5
READERS = 3
# Requests each reader has in flight at once. The services keep rclpy's default QoS (the last 10
# requests): measured here, even a plain rclpy service on either executor drops some requests
# when 9 or more are outstanding from clients in one process, none with 6.
BURST = 2
JOINTS = ["joint2", "joint3"]
ANSWER_TIMEOUT_SEC = 120.0
EXECUTORS = {"single": rclpy.executors.SingleThreadedExecutor, "events": EventsExecutor}


def memory_request(k):
    return GetNextMemory.Request(trial_index=k, joint_names=JOINTS)


def bag_request(bag, k, dry_run=False):
    return LearnFromBag.Request(bag_path=str(bag), trial_index=k, dry_run=dry_run)


class Client:
    """A node of its own, spun in its own thread, calling the learner's two services."""

    def __init__(self, context, spin, name):
        self.node = Node(name, context=context)
        self.memories = self.node.create_client(GetNextMemory, "ilc_learner/get_next_memory")
        self.bags = self.node.create_client(LearnFromBag, "ilc_learner/learn_from_bag")
        spin(self.node)

    def warm_up(self, bag):
        """Both services answer this client: right after discovery a response can be lost (the
        server has not matched the client's reader yet), so idempotent requests, sent again."""
        call_idempotent_service(self.memories, memory_request(1), timeout=60.0)
        call_idempotent_service(self.bags, bag_request(bag, 1, dry_run=True), timeout=60.0)

    def send(self, request):
        asks_memory = isinstance(request, GetNextMemory.Request)
        return (self.memories if asks_memory else self.bags).call_async(request)

    def call(self, request):
        future = self.send(request)
        wait_until(future.done, ANSWER_TIMEOUT_SEC, "an answer")
        return future.result()


@pytest.fixture
def learner_on(ros_context, tmp_path):
    """learner_on(kind, store): a learner spun by executor ``kind`` (closed after the test)."""
    started = []

    def start(kind, store):
        flat = load_parameter_file(SCENARIO_1989, "ilc_learner")
        flat.update(dict(parse_override(text) for text in SHORT))
        flat.update({"store.directory": str(store), "trial.directory": str(tmp_path / "bags"),
                     "executor": kind})
        learner = LearnerNode(context=ros_context, parameter_overrides=[
            Parameter(name, value=value) for name, value in flat.items()])
        started.append(SpinningExecutor(ros_context, learner, destroy_nodes=True,
                                        executor=EXECUTORS[kind](context=ros_context)))
        return started[-1]

    yield start
    for spinning in started:
        spinning.close()


@pytest.fixture
def clients(ros_context, spin):
    made = []

    def make(count):
        made.extend(Client(ros_context, spin, f"stress_client_{len(made)}") for _ in range(count))
        return made[-count:]

    yield make
    for client in made:
        client.node.destroy_node()


def without_stamps(message):
    """``message`` as it would be had it been sent at another time (by another learner)."""
    message = copy.deepcopy(message)
    message.header.stamp = Time()
    if hasattr(message, "provenance"):
        message.provenance.learned_at = Time()
    return message


def sequential_answers(client, bags):
    """Trial after trial, one request at a time: the memories, the learning answers, the dry
    runs of the bags once learned from, and the bags."""
    scenario = short_1989()
    memories, learned, dry_runs, bag_paths = {}, {}, {}, {}
    client.warm_up(bags / "trial_0001")  # no such bag yet: refused, which is an answer too
    for k in range(1, TRIALS + 1):
        memories[k] = client.call(memory_request(k))
        assert memories[k].success and memories[k].message == "", memories[k].message
        played = memory_from_message(memories[k].memory, JOINTS)
        bag_paths[k] = write_bag(bags, simulated(scenario, played, k), played)
        learned[k] = client.call(bag_request(bag_paths[k], k))
        assert learned[k].success, learned[k].message
    memories[TRIALS + 1] = client.call(memory_request(TRIALS + 1))
    for k in range(1, TRIALS + 1):
        dry_runs[k] = client.call(bag_request(bag_paths[k], k, dry_run=True))
        assert not dry_runs[k].success and "already learned" in dry_runs[k].message
    return memories, learned, dry_runs, bag_paths


class Traffic:
    """One updater learning the trials in order, readers asking meanwhile; every answer kept as
    (kind, trial asked for, trials learned before it was sent, response)."""

    def __init__(self, updater, readers, bags):
        self.updater, self.readers, self.bags = updater, readers, bags
        self.learned = 0  # written by the updater only
        self.done = False
        self.sent, self._sent_lock = 0, threading.Lock()
        self.answers, self.failures = [], []

    def run(self):
        threads = [threading.Thread(target=self._update)]
        threads += [threading.Thread(target=self._read, args=(seed,))
                    for seed in range(len(self.readers))]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join(timeout=600)
        assert not any(thread.is_alive() for thread in threads), "requests still unanswered"
        assert not self.failures, self.failures

    def _update(self):
        try:
            for k in range(1, TRIALS + 1):
                response = self.updater.call(bag_request(self.bags[k], k))
                self.answers.append(("learn", k, self.learned, response))
                with self._sent_lock:
                    mark = self.sent
                self.learned = k
                if k < TRIALS:  # let requests for trial k + 2 overtake the one learning k + 1
                    wait_until(lambda: self.sent >= mark + len(self.readers) * BURST,
                               ANSWER_TIMEOUT_SEC, "the readers")
        except BaseException as error:  # fails the test (run), not a thread nobody looks at
            self.failures.append(error)
        finally:
            self.done = True

    def _read(self, seed):
        chance, client = random.Random(seed), self.readers[seed]
        try:
            bursts = 0
            while not self.done or bursts < 2:
                bursts += 1
                sent = [self._send(client, chance) for _ in range(BURST)]
                with self._sent_lock:
                    self.sent += len(sent)
                for kind, k, learned, future in sent:
                    wait_until(future.done, ANSWER_TIMEOUT_SEC, f"{kind} answer for trial {k}")
                    self.answers.append((kind, k, learned, future.result()))
        except BaseException as error:
            self.failures.append(error)

    def _send(self, client, chance):
        learned = self.learned  # read before sending: the answer is fixed from here on
        if learned and chance.random() < 0.3:
            k = chance.randint(1, learned)
            return "dry", k, learned, client.send(bag_request(self.bags[k], k, dry_run=True))
        newest = min(learned + 2, TRIALS + 1)  # often: the one whose trial before is learned next
        k = newest if chance.random() < 0.4 else chance.choice([0, *range(1, newest + 1)])
        return "memory", k, learned, client.send(memory_request(k))


def check_memory(response, k, sequential, learned_before):
    """The answer for trial k (0: the latest) is the sequential run's, bit for bit."""
    assert response.success, response.message
    served = response.memory.trial_index
    if k == 0:
        assert learned_before + 1 <= served <= TRIALS + 1, (served, learned_before)
    else:
        assert served == k
    expected = sequential[served]
    assert response.message == expected.message
    np.testing.assert_array_equal(np.asarray(response.memory.values.data),
                                  np.asarray(expected.memory.values.data))
    assert without_stamps(response.memory) == without_stamps(expected.memory)
    assert response.certificate == expected.certificate


@pytest.mark.slow
@pytest.mark.parametrize("executor", sorted(EXECUTORS))
def test_concurrent_requests_during_updates_get_the_sequential_answers(executor, learner_on,
                                                                       clients, tmp_path):
    sequential = learner_on(executor, tmp_path / "sequential_store")
    memories, learned, dry_runs, bags = sequential_answers(*clients(1), tmp_path / "bags")
    sequential.close()

    learner_on(executor, tmp_path / "concurrent_store")  # the same bags, learned from scratch
    updater, *readers = clients(1 + READERS)
    for client in (updater, *readers):
        client.warm_up(bags[1])  # a dry run: commits nothing
    traffic = Traffic(updater, readers, bags)
    traffic.run()

    kinds = [kind for kind, *_ in traffic.answers]
    assert kinds.count("learn") == TRIALS and len(kinds) >= TRIALS + 2 * READERS * BURST
    for kind, k, learned_before, response in traffic.answers:
        if kind == "learn":
            assert (response.success, response.message) == (learned[k].success, learned[k].message)
            assert without_stamps(response.report) == without_stamps(learned[k].report)
        elif kind == "dry":
            assert (response.success, response.message) == (dry_runs[k].success,
                                                            dry_runs[k].message)
            assert response.report.action == dry_runs[k].report.action
        else:
            check_memory(response, k, memories, learned_before)
