"""ROS 2 node: the learner. Each trial's bag in, the next trial's memory out.

The learning itself is ``ilc_core.learning.LearningSession`` (the same as ``ilc learn`` offline);
this node wires it to the graph. Learning runs on a worker thread, so the node answers services
and parameter requests while a bag is read; results come back to the executor's thread.

Topics
  trial_finished (sub, ilc_msgs/TrialFinished, reliable + transient local): each trial's bag; learned
      from in order (an aborted trial's bag is reported REJECTED and never learned from). A trial the
      store cannot take (a full disk) is logged, stays pending with the memory in force unchanged, and
      is learned again, in order, before the next trial and every RETRY_PERIOD_SEC until it is.
  ~/trial_report (pub, ilc_msgs/TrialReport, reliable + transient local, depth 10): what was done with
      each trial; a late subscriber (or one after a restart) gets the last ten.
  feedforward_memory (pub, ilc_msgs/FeedforwardMemory, latched): the memory for the next trial, for
      controllers that take it from the topic.
  /diagnostics (pub): trials learned, last action, store size, time per update.
Services
  ~/get_next_memory (ilc_msgs/GetNextMemory): the memory for trial k, learned from trial k-1, in the
      caller's joint order, with its certificate. If trial k-1 is being learned (or not yet announced:
      the announcement and the request travel separately), the answer waits for it, at most
      service.wait_timeout; an older memory is only ever served with a message (and a log line)
      saying why. trial_index 0: the latest.
  ~/learn_from_bag (ilc_msgs/LearnFromBag): learn from (or, dry_run, only report on) a bag in trial.directory.
  ~/rollback (ilc_msgs/Rollback): the memory in force for an earlier trial back in force.
  ~/reset_memory (std_srvs/Trigger): empty the store; the next trial plays zeros.
Stamps: every message carries the node's ROS clock.
"""

from __future__ import annotations

import collections
import concurrent.futures
import dataclasses
import pathlib
import threading
import time
import traceback
from typing import Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from ilc_msgs.msg import FeedforwardMemory, TrialFinished, TrialReport
from ilc_msgs.srv import GetNextMemory, LearnFromBag, Rollback
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from ilc_core.learning import Action, LawMayDiverge, LearningReport, LearningSession, RetentionPolicy
from ilc_core.learning.store import StoreWriteError
from ilc_core.memory_message import build_memory_message, memory_from_message
from ilc_core.scenario import scenario_from_parameters
from ilc_core.trial import ILCInputError
from ilc_formats import topics
from ilc_formats.parameter_table import ParameterTable
from ilc_ros.deferred_service import DeferredService, Ticket
from ilc_ros.messages import MESSAGE_CLASSES
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force
from ilc_ros.qos import qos_profile, topic_qos

from .node_parameters import (GUARD_KEYS, LEARNER_PARAMETERS, NODE_NAME, guard_settings, scenario_parameter)
from .report_messages import certificate_message, report_message

REPORTS_KEPT = topics.ANNOUNCEMENTS.depth
RETRY_PERIOD_SEC = 5.0  # a trial the store could not take is learned again this often (and before the next)


@dataclasses.dataclass(frozen=True)
class PendingTrial:
    """A trial to learn from (or, aborted, to note as rejected without reading its bag), in order."""

    trial_index: int
    bag_path: str
    abort_reason: Optional[str] = None


@dataclasses.dataclass
class Waiter:
    """A get_next_memory request waiting for trial ``trial_index - 1`` to be learned."""

    trial_index: int
    ticket: Ticket
    deadline: float


class LearnerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, **node_options)
        self._worker = concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="learning")
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()
            raise

    # ------------------------------------------------------------------ set-up
    def _set_up(self) -> None:
        log = self.get_logger()
        values = declare_table(self, LEARNER_PARAMETERS, on_change=self._on_own_parameter)
        given = {name: parameter.value for name, parameter in getattr(self, "_parameter_overrides", {}).items()
                 if name not in LEARNER_PARAMETERS and parameter.value is not None
                 and name not in ("use_sim_time", "start_type_description_service")}
        self._scenario_table = ParameterTable(NODE_NAME, [scenario_parameter(name, value)
                                                          for name, value in sorted(given.items())])
        self._scenario_values = declare_table(self, self._scenario_table, on_change=self._on_scenario_parameter)
        if not self._scenario_values:
            raise ILCInputError("the learner needs its scenario's parameters: start it with --ros-args --params-file "
                                "params/<scenario>.yaml (the files ilc analyze takes)")
        scenario = scenario_from_parameters(self._scenario_values, f"node {self.get_fully_qualified_name()}",
                                            default_name=NODE_NAME)
        cwd = pathlib.Path.cwd()
        store = pathlib.Path(values.get("store.directory", cwd / "ilc_learner_store")).expanduser().absolute()
        trials = pathlib.Path(values.get("trial.directory", cwd / "ilc_trials")).expanduser().absolute()
        show_values_in_force(self, LEARNER_PARAMETERS, {"store.directory": str(store), "trial.directory": str(trials)})
        self._guard_values = {key: values[key] for key in GUARD_KEYS if key in values}  # guard.max_abs: FROM_NODE
        self.session = LearningSession(scenario, store, guard_settings(self._guard_values),
                                       learner=self.get_fully_qualified_name(), trial_directory=trials,
                                       require_digest=values["trial.require_digest"],
                                       retention=RetentionPolicy(values["retention.keep_last"],
                                                                 values["retention.keep_every"],
                                                                 values["retention.prune_bags"]))
        self._lock = threading.Lock()  # the session: the worker learns, the executor serves
        if "guard.max_abs" not in values:  # the scenario's default, shown as in force (ros2 param get)
            show_values_in_force(self, LEARNER_PARAMETERS, {"guard.max_abs": list(self.session.envelope.max_abs)})
        self._wait_timeout = values["service.wait_timeout"]
        self._watch = values["trial.watch"]
        self._announced: collections.OrderedDict = collections.OrderedDict()  # trial -> bag, not learned yet
        self._learning: Optional[int] = None
        self._pending: collections.deque = collections.deque()  # PendingTrial, in order (worker thread)
        self._store_problem = ""  # why the first of them is not learned yet ("": none is held back)
        self._retry: Optional[concurrent.futures.Future] = None
        self._finished: collections.deque = collections.deque()  # reports from the worker, for the executor
        self._results: collections.deque = collections.deque()   # what _in_worker calls hand back
        self._waiters: List[Waiter] = []
        self._last_report: Optional[LearningReport] = None
        self._update_seconds: List[float] = []
        self._seen_bags: Dict[str, float] = {}

        self._report_publisher = self.create_publisher(TrialReport, topics.TRIAL_REPORTS.name,
                                                       topic_qos(topics.TRIAL_REPORTS))
        self._memory_publisher = self.create_publisher(FeedforwardMemory, topics.FEEDFORWARD.name,
                                                       topic_qos(topics.FEEDFORWARD))
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                                  topic_qos(topics.DIAGNOSTICS))
        self.create_subscription(TrialFinished, topics.TRIAL_FINISHED_TOPIC.name, self._on_trial_finished,
                                 qos_profile(topics.ANNOUNCEMENTS))
        self._get_next_memory = DeferredService(self, GetNextMemory, "~/get_next_memory", self._on_get_next_memory)
        self._learn_from_bag = DeferredService(self, LearnFromBag, "~/learn_from_bag", self._on_learn_from_bag)
        self.create_service(Rollback, "~/rollback", self._on_rollback)
        self.create_service(Trigger, "~/reset_memory", self._on_reset_memory)
        self._wake = self.create_guard_condition(self._collect_finished)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self._expire_waiters, clock=steady)
        self.create_timer(RETRY_PERIOD_SEC, self._retry_pending, clock=steady)
        self.create_timer(values["diagnostics_period"], self._publish_diagnostics, clock=steady)
        if self._watch:
            self.create_timer(values["trial.watch_period"], self._look_at_trial_directory, clock=steady)

        for report in self.session.store.reports()[-REPORTS_KEPT:]:  # a late subscriber gets these
            self._report_publisher.publish(report_message(report, self.get_clock().now().to_msg()))
        self._publish_memory()
        state, certificate = self.session.store.state, self.session.certificate(self.session.store.state.narrowings)
        log.info(f"{scenario.name}: law {scenario.law.name} on {list(scenario.plant.joint_names)}, "
                 f"{scenario.plant.reference.n_samples} samples at {scenario.plant.sample_period:g} s; store {store} "
                 f"(next trial {state.next_trial_index}, {len(state.learned)} learned); bags from {trials}"
                 f"{' (watched)' if self._watch else ''}; certificate: {certificate.summary}")
        if certificate.verdict == "may_diverge":
            log.warning(f"the law as configured may diverge: {certificate.summary}")

    # ------------------------------------------------------------------ learning (worker thread)
    def _on_trial_finished(self, message: TrialFinished) -> None:
        k, bag = int(message.trial_index), message.bag_path
        if k in self.session.store.state.learned or k in self._announced or k == self._learning:
            return  # a repeated announcement (transient local: a restart hears the last ten again)
        self._announced[k] = bag
        if message.outcome == TrialFinished.OUTCOME_ABORTED:
            self.get_logger().warning(f"trial {k} aborted ({message.abort_reason}): not learned from")
            self._worker.submit(self._note_aborted, k, bag, message.abort_reason)
            return
        self.get_logger().info(f"trial {k} complete: learning from {bag}")
        self._worker.submit(self._learn, k, bag)

    def _note_aborted(self, k: int, bag: str, reason: str) -> None:
        self._pending.append(PendingTrial(k, bag, reason or "no reason given"))
        self._learn_pending()

    def _learn(self, k: int, bag: str, dry_run: bool = False) -> LearningReport:
        """Learn from trial k's bag, after any trial the store could not take yet (in order: learning k
        first would leave that one behind for good). A dry run commits nothing and waits for nothing."""
        if dry_run:
            return self._learn_one(PendingTrial(k, bag), dry_run=True)
        self._pending.append(PendingTrial(k, bag))
        report = self._learn_pending()
        if report is None:  # held back with the trials before it; what the service caller is told
            report = LearningReport(trial_index=k, bag_path=bag, action=Action.REJECTED,
                                    reason=f"not learned yet: {self._store_problem}")
        return report

    def _learn_pending(self) -> Optional[LearningReport]:
        """On the worker: the pending trials in order, each report for the executor to publish, until
        the store refuses one. The report of the last one learned; None when one is still held back."""
        report = None
        while self._pending:
            report = self._learn_one(self._pending[0])
            if report is None:
                return None
            self._pending.popleft()
            if self._store_problem:
                self.get_logger().info(f"trial {report.trial_index}: the memory store takes trials again")
                self._store_problem = ""
            self._finished.append(report)
            self._wake.trigger()
        return report

    def _learn_one(self, trial: PendingTrial, dry_run: bool = False) -> Optional[LearningReport]:
        """The report of ``trial``; None when the store could not take it (it stays pending)."""
        k = trial.trial_index
        self._learning = k
        try:
            with self._lock:
                if trial.abort_reason is not None:
                    return self.session.note_aborted(k, trial.bag_path, trial.abort_reason)
                return self.session.learn_bag(trial.bag_path, trial_index=k, dry_run=dry_run)
        except StoreWriteError as error:  # a full disk: nothing committed moved, the trial is tried again
            self._hold_back(trial, error)
            return None
        except Exception as error:  # a damaged store, or a bug: the trial is rejected, the store as it was
            if not isinstance(error, ILCInputError):
                self.get_logger().error(f"trial {k}: learning failed:\n{traceback.format_exc()}")
            return LearningReport(trial_index=k, bag_path=trial.bag_path, action=Action.REJECTED,
                                  reason=f"learning failed: {type(error).__name__}: {error}")
        finally:
            self._learning = None

    def _hold_back(self, trial: PendingTrial, error: StoreWriteError) -> None:
        """Trial ``trial`` was learned but not committed. The estimate of a law that keeps one goes back
        to the committed one, so that learning the trial again moves it once, not twice."""
        with self._lock:
            law = self.session.scenario.law
            if law.has_state:
                committed = self.session.store.law_state()
                if committed is not None:
                    law.load_state(committed)
                else:  # nothing committed yet: the estimate the law starts from
                    law.reset()
            in_force = self.session.describe_memory(self.session.store.state.memory_in_force)
        first, k = not self._store_problem, trial.trial_index
        self._store_problem = f"the memory store could not take trial {k}: {error}"
        if first:  # one line, not one per retry
            done = "learned" if trial.abort_reason is None else "recorded as rejected"
            self.get_logger().error(f"trial {k} not {done}: {error}; {in_force} stays in force, and trial {k} is "
                                    f"{done} once the store can be written (free space; tried every "
                                    f"{RETRY_PERIOD_SEC:g} s and before the next trial)")

    def _retry_pending(self) -> None:
        """Timer: a trial held back by the store is tried again (someone may have freed space)."""
        if self._pending and (self._retry is None or self._retry.done()):
            self._retry = self._worker.submit(self._learn_pending)

    def _in_worker(self, function) -> None:
        """Run ``function`` on the worker; what it returns is called in the executor's thread."""
        def run():
            self._results.append(function())
            self._wake.trigger()
        self._worker.submit(run)

    def _collect_finished(self) -> None:
        """In the executor's thread: publish what the worker learned, answer who waited for it."""
        while self._results:
            self._results.popleft()()
        while self._finished:
            report = self._finished.popleft()
            self._announced.pop(report.trial_index, None)
            self._last_report = report
            self._update_seconds.append(report.update_seconds)
            self._report_publisher.publish(report_message(report, self.get_clock().now().to_msg()))
            log = self.get_logger()
            summary = (f"trial {report.trial_index}: {report.action.value} ({report.reason}); next trial plays "
                       f"{self.session.describe_memory(report.memory_in_force)}"
                       + "".join(f"; note: {note}" for note in report.notes))
            if report.action == Action.UPDATED:  # (rclpy wants one severity per call site)
                log.info(summary)
            else:
                log.warning(summary)
            self._publish_memory()
        for waiter in list(self._waiters):
            if not self._still_pending(waiter.trial_index):
                self._release(waiter)

    def _look_at_trial_directory(self) -> None:
        """Watch mode: complete bags (rosbag2 writes metadata.yaml last) not seen yet, in trial order."""
        directory = self.session.trial_directory
        if directory is None or not directory.is_dir():
            return
        for metadata in sorted(directory.glob("*/metadata.yaml")):
            bag, mtime = str(metadata.parent), metadata.stat().st_mtime
            if self._seen_bags.get(bag) == mtime:
                continue
            self._seen_bags[bag] = mtime
            self._worker.submit(self._learn_recording, bag)

    def _learn_recording(self, bag: str) -> None:
        with self._lock:
            reports = self.session.learn_recording(bag)
        self._finished.extend(reports)
        if reports:
            self._wake.trigger()

    # ------------------------------------------------------------------ serving
    def _still_pending(self, k: int) -> bool:
        """Whether trial k - 1 is announced (or being learned) and not learned yet."""
        previous = k - 1
        return previous in self._announced or previous == self._learning

    def _on_get_next_memory(self, request, response):
        k = int(request.trial_index)
        state = self.session.store.state
        waits = k != 0 and (self._still_pending(k) or k == state.next_trial_index + 1)
        if waits:  # trial k-1 is being learned, or its announcement is still on its way
            ticket = self._get_next_memory.defer(request, response)
            self._waiters.append(Waiter(k, ticket, time.monotonic() + self._wait_timeout))
            return ticket.placeholder
        return self._answer(k, request, response)

    def _release(self, waiter: Waiter) -> None:
        self._waiters.remove(waiter)
        request = waiter.ticket.request
        self._get_next_memory.answer(waiter.ticket, self._answer(waiter.trial_index, request,
                                                                 GetNextMemory.Response()))

    def _expire_waiters(self) -> None:
        now = time.monotonic()
        for waiter in list(self._waiters):
            state = self.session.store.state
            if now >= waiter.deadline or (waiter.trial_index <= state.next_trial_index
                                          and not self._still_pending(waiter.trial_index)):
                self._release(waiter)

    def _answer(self, k: int, request, response):
        try:
            with self._lock:
                served = self.session.memory_for(k)
            memory = served.memory
            if list(request.joint_names):
                memory = memory_from_message(build_memory_message(memory, MESSAGE_CLASSES), list(request.joint_names))
        except ILCInputError as error:
            response.success, response.message = False, str(error)
            self.get_logger().error(f"get_next_memory({k}): {error}")
            return response
        stamp = self.get_clock().now().to_msg()
        message = served.message
        if message and self._store_problem:  # why the trial before is not learned
            message = f"{message} ({self._store_problem})"
        response.success, response.message = True, message
        response.memory = build_memory_message(memory, MESSAGE_CLASSES, (stamp.sec, stamp.nanosec))
        response.certificate = certificate_message(served.certificate)
        if message:  # never an older memory without saying so
            self.get_logger().warning(f"get_next_memory({k}): {message}")
        return response

    def _publish_memory(self) -> None:
        with self._lock:
            served = self.session.memory_for(0)
        stamp = self.get_clock().now().to_msg()
        self._memory_publisher.publish(build_memory_message(served.memory, MESSAGE_CLASSES, (stamp.sec, stamp.nanosec)))

    # ------------------------------------------------------------------ services
    def _on_learn_from_bag(self, request, response):
        # on the one worker, behind any announced trial: trials are learned in order
        ticket = self._learn_from_bag.defer(request, response)
        self._in_worker(lambda: self._answer_learn_from_bag(ticket, self._learn(
            int(request.trial_index), request.bag_path, bool(request.dry_run))))
        return ticket.placeholder

    def _answer_learn_from_bag(self, ticket, report: LearningReport):
        def answer():
            response = LearnFromBag.Response(report=report_message(report, self.get_clock().now().to_msg()),
                                             success=report.action != Action.REJECTED, message=report.reason)
            self._learn_from_bag.answer(ticket, response)
        return answer

    def _on_rollback(self, request, response):
        try:
            with self._lock:
                response.message = self.session.rollback(int(request.trial_index))
                response.memory_trial_index = self.session.store.state.memory_in_force
            response.success = True
            self.get_logger().warning(f"rollback: {response.message}")
            self._publish_memory()
        except ILCInputError as error:
            response.success, response.message = False, str(error)
        return response

    def _on_reset_memory(self, request, response):
        try:
            with self._lock:
                response.message = self.session.reset()
        except ILCInputError as error:  # e.g. a full disk: the store as it was
            response.success, response.message = False, str(error)
            self.get_logger().error(f"reset_memory: {error}")
            return response
        response.success = True
        self.get_logger().warning(f"reset_memory: {response.message}")
        self._publish_memory()
        return response

    # ------------------------------------------------------------------ parameters at run time
    def _on_own_parameter(self, name: str, value) -> Optional[str]:
        if name in GUARD_KEYS:
            values = dict(self._guard_values, **{name: value})
            try:  # e.g. a guard.max_* list of another length than the joints: refused, the guard as it was
                with self._lock:
                    self.session.set_guard(guard_settings(values))
            except ILCInputError as error:
                return str(error)
            self._guard_values = values
        return None

    def _on_scenario_parameter(self, name: str, value) -> Optional[str]:
        values = dict(self._scenario_values, **{name: value})
        try:
            scenario = scenario_from_parameters(values, f"node {self.get_fully_qualified_name()}",
                                                default_name=NODE_NAME)
            with self._lock:  # a law that may diverge is refused (unless guard.allow_may_diverge), nothing changed
                message = self.session.retune(scenario)
        except LawMayDiverge as error:
            self.get_logger().warning(f"{name} = {value!r} {error}")
            return f"{name} = {value!r} {error}"
        except ILCInputError as error:
            return str(error)
        self._scenario_values = values
        self.get_logger().warning(f"{name} = {value!r}: {message}")
        return None

    # ------------------------------------------------------------------ diagnostics, shutdown
    def _publish_diagnostics(self) -> None:
        state = self.session.store.state
        status = DiagnosticStatus(name=f"{self.get_name()}: learning", hardware_id=self.session.scenario.name)
        last = self._last_report
        status.level = DiagnosticStatus.OK if last is None or last.action == Action.UPDATED else DiagnosticStatus.WARN
        status.message = "no trial yet" if last is None else f"trial {last.trial_index}: {last.action.value}"
        values = {"trials_learned": len(state.learned), "next_trial": state.next_trial_index,
                  "memory_in_force": state.memory_in_force, "memories_stored": len(state.memories),
                  "last_action": last.action.value if last else "", "narrowings": state.narrowings,
                  "rollbacks": state.rollbacks, "frozen": state.frozen,
                  "mean_update_s": round(sum(self._update_seconds) / len(self._update_seconds), 4)
                  if self._update_seconds else 0.0, "pending": len(self._announced)}
        status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(message)

    def on_shutdown(self) -> None:
        """Let a learning in progress finish (its commit is atomic either way), stop the worker, then
        answer the requests whose memory is learned. One whose trial before is not learned is left
        unanswered, not served an older memory that its caller would play as this trial's: the
        caller asks again (the controller does while it waits), and a learner started again answers."""
        self._worker.shutdown(wait=True, cancel_futures=True)
        next_trial = self.session.store.state.next_trial_index
        for waiter in list(self._waiters):
            if waiter.trial_index <= next_trial:
                self._release(waiter)

    def destroy_node(self):
        self._worker.shutdown(wait=True, cancel_futures=True)
        return super().destroy_node()


PROGRAM = NodeProgram(
    "learner",
    "The learner node: learns from each trial's bag (announced on trial_finished) with the scenario's\n"
    "law under its convergence certificate and a divergence guard, keeps every memory in a crash-safe\n"
    "store, and serves the next trial's memory on ~/get_next_memory. Give it the scenario's parameter\n"
    "file(s), e.g. --ros-args --params-file params/deluca_paesano_ulivi_1989.yaml (the files `ilc analyze`\n"
    "takes); every other parameter of those files is a scenario parameter, law.* settable at run time.",
    (LearnerNode,), (LEARNER_PARAMETERS,))
main = main_for(PROGRAM)
