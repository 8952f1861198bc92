"""ROS 2 node: the learner. Each trial's bag in, the next trial's memory out.

The learning itself is ``ilc_core.learning.LearningSession`` (the same as ``ilc learn`` offline);
this node wires it to the graph. Learning runs on a worker thread, so the node hears announcements
and queues requests while a bag is read; results come back to the executor's thread. Which thread
may touch what, and how they hand work over: ``ilc_learner.work_model``. The node runs on either
executor of ``ilc_ros.node_main`` (its ``executor`` parameter).

Topics
  trial_finished (sub, ilc_msgs/TrialFinished, reliable + transient local): each trial's bag;
      learned from in order (an aborted trial's bag is reported REJECTED and never learned from).
      A trial the store cannot take (a full disk) is logged, stays pending with the memory in force
      unchanged, and is learned again, in order, before the next trial and every RETRY_PERIOD_SEC
      until it is.
  ~/trial_report (pub, ilc_msgs/TrialReport, reliable + transient local, depth 10): what was done
      with each trial; a late subscriber (or one after a restart) gets the last ten.
  feedforward_memory (pub, ilc_msgs/FeedforwardMemory, latched): the memory for the next trial, for
      controllers that take it from the topic.
  /diagnostics (pub): trials learned, last action, store size, time per update.
Services
  ~/get_next_memory (ilc_msgs/GetNextMemory): the memory for trial k, learned from trial k-1, in
      the caller's joint order, with its certificate. If trial k-1 is being learned (or not yet
      announced: the announcement and the request travel separately), the answer waits for it, at
      most service.wait_timeout; an older memory is only ever served with a message (and a log
      line) saying why. trial_index 0: the latest.
  ~/learn_from_bag (ilc_msgs/LearnFromBag): learn from (or, dry_run, only report on) a bag in
      trial.directory.
  ~/rollback (ilc_msgs/Rollback): the memory in force for an earlier trial back in force.
  ~/reset_memory (std_srvs/Trigger): empty the store; the next trial plays zeros.
Stamps: every message carries the node's ROS clock.
"""

from __future__ import annotations

import concurrent.futures
import pathlib
from typing import Dict, List, Optional

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from ilc_msgs.msg import FeedforwardMemory, TrialFinished, TrialReport
from ilc_msgs.srv import GetNextMemory, LearnFromBag, Rollback
from rclpy.clock import Clock
from rclpy.clock_type import ClockType
from rclpy.node import Node
from std_srvs.srv import Trigger

from ilc_core.certificate import Verdict
from ilc_core.learning import (Action, LawMayDiverge, LearningReport, LearningSession,
                               RetentionPolicy)
from ilc_core.memory_message import build_memory_message, memory_from_message
from ilc_core.scenario import scenario_from_parameters
from ilc_core.trial import ILCInputError
from ilc_formats import topics
from ilc_formats.parameter_table import ParameterTable
from ilc_ros.deferred_service import DeferredService
from ilc_ros.messages import MESSAGE_CLASSES
from ilc_ros.node_main import NodeProgram, main_for
from ilc_ros.parameters import declare_table, show_values_in_force
from ilc_ros.qos import qos_profile, topic_qos

from .learning_worker import LearningWorker
from .node_parameters import (GUARD_KEYS, LEARNER_PARAMETERS, NODE_NAME, guard_settings,
                              scenario_parameter)
from .report_messages import certificate_message, report_message
from .work_model import (BagAnswered, HandOff, InFlight, SharedSession, StoreProblem, TrialLearned,
                         Waiter, WaitingRequests)

REPORTS_KEPT = topics.ANNOUNCEMENTS.depth
# a trial the store could not take is learned again this often (and before the next)
RETRY_PERIOD_SEC = 5.0
COLLECT_PERIOD_SEC = 0.05  # the hand-off is taken at least this often (a wake-up takes it at once)


class LearnerNode(Node):
    def __init__(self, node_name: str = NODE_NAME, **node_options):
        super().__init__(node_name, automatically_declare_parameters_from_overrides=True,
                         **node_options)  # how ilc_ros.parameters sees the overrides
        self._worker: Optional[LearningWorker] = None  # W (work_model), started by _set_up
        try:
            self._set_up()
        except BaseException:
            self.destroy_node()
            raise

    # ------------------------------------------------------------------ set-up
    def _set_up(self) -> None:
        log = self.get_logger()
        values = declare_table(self, LEARNER_PARAMETERS, on_change=self._on_own_parameter)
        # Overrides the table does not name (rclpy declared every override: see ilc_ros.parameters)
        given = {name: parameter.value
                 for name, parameter in self.get_parameters_by_prefix("").items()
                 if name not in LEARNER_PARAMETERS and parameter.value is not None
                 and name not in ("use_sim_time", "start_type_description_service")}
        self._scenario_table = ParameterTable(NODE_NAME, [
            scenario_parameter(name, value) for name, value in sorted(given.items())])
        self._scenario_values = declare_table(self, self._scenario_table,
                                              on_change=self._on_scenario_parameter)
        if not self._scenario_values:
            raise ILCInputError("the learner needs its scenario's parameters: start it with "
                                "--ros-args --params-file params/<scenario>.yaml "
                                "(the files ilc analyze takes)")
        scenario = scenario_from_parameters(self._scenario_values,
                                            f"node {self.get_fully_qualified_name()}",
                                            default_name=NODE_NAME)
        cwd = pathlib.Path.cwd()
        store = pathlib.Path(values.get("store.directory",
                                        cwd / "ilc_learner_store")).expanduser().absolute()
        trials = pathlib.Path(values.get("trial.directory",
                                         cwd / "ilc_trials")).expanduser().absolute()
        show_values_in_force(self, LEARNER_PARAMETERS, {"store.directory": str(store),
                                                        "trial.directory": str(trials)})
        # guard.max_abs: FROM_NODE
        self._guard_values = {key: values[key] for key in GUARD_KEYS if key in values}
        session = LearningSession(scenario, store, guard_settings(self._guard_values),
                                  learner=self.get_fully_qualified_name(), trial_directory=trials,
                                  require_digest=values["trial.require_digest"],
                                  retention=RetentionPolicy(values["retention.keep_last"],
                                                            values["retention.keep_every"],
                                                            values["retention.prune_bags"]))
        # The threads and what each may touch: work_model. E below is the executor's thread.
        self._shared = SharedSession(session)  # from here on used only under its lock
        self._hand_off = HandOff(self._wake_executor)
        self._worker = LearningWorker(self._shared, self._hand_off, self.get_logger(),
                                      RETRY_PERIOD_SEC)
        self._in_flight = InFlight()
        self._waiters = WaitingRequests(self._in_flight, values["service.wait_timeout"])
        with self._shared as session:  # (what stays fixed: read once)
            max_abs = list(session.envelope.max_abs)
            self._trial_directory = session.trial_directory
            reports = session.store.reports()[-REPORTS_KEPT:]
            certificate = session.certificate(session.store.state.narrowings)
        self._scenario_name = scenario.name
        # the scenario's default, shown as in force (ros2 param get)
        if "guard.max_abs" not in values:
            show_values_in_force(self, LEARNER_PARAMETERS, {"guard.max_abs": max_abs})
        self._watch = values["trial.watch"]
        self._store_problem = ""  # E's copy (StoreProblem events): why trials are held back
        self._retry: Optional[concurrent.futures.Future] = None
        self._last_report: Optional[LearningReport] = None
        self._update_seconds: List[float] = []
        self._seen_bags: Dict[str, float] = {}

        self._report_publisher = self.create_publisher(TrialReport, topics.TRIAL_REPORTS.name,
                                                       topic_qos(topics.TRIAL_REPORTS))
        self._memory_publisher = self.create_publisher(FeedforwardMemory, topics.FEEDFORWARD.name,
                                                       topic_qos(topics.FEEDFORWARD))
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS.name,
                                                  topic_qos(topics.DIAGNOSTICS))
        self.create_subscription(TrialFinished, topics.TRIAL_FINISHED_TOPIC.name,
                                 self._on_trial_finished, qos_profile(topics.ANNOUNCEMENTS))
        self._get_next_memory = DeferredService(self, GetNextMemory, "~/get_next_memory",
                                                self._on_get_next_memory)
        self._learn_from_bag = DeferredService(self, LearnFromBag, "~/learn_from_bag",
                                               self._on_learn_from_bag)
        self.create_service(Rollback, "~/rollback", self._on_rollback)
        self.create_service(Trigger, "~/reset_memory", self._on_reset_memory)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(COLLECT_PERIOD_SEC, self._collect, clock=steady)
        self.create_timer(RETRY_PERIOD_SEC, self._retry_pending, clock=steady)
        self.create_timer(values["diagnostics_period"], self._publish_diagnostics, clock=steady)
        if self._watch:
            self.create_timer(values["trial.watch_period"], self._look_at_trial_directory,
                              clock=steady)

        for report in reports:  # a late subscriber gets these
            self._report_publisher.publish(report_message(report, self.get_clock().now().to_msg()))
        self._publish_memory()
        state = self._shared.latest_state
        log.info(f"{scenario.name}: law {scenario.law.name} "
                 f"on {list(scenario.plant.joint_names)}, {scenario.plant.reference.n_samples} "
                 f"samples at {scenario.plant.sample_period:g} s; store {store} "
                 f"(next trial {state.next_trial_index}, {len(state.learned)} learned); "
                 f"bags from {trials}{' (watched)' if self._watch else ''}; "
                 f"certificate: {certificate.summary}")
        if certificate.verdict == Verdict.MAY_DIVERGE:
            log.warning(f"the law as configured may diverge: {certificate.summary}")

    @property
    def session(self) -> LearningSession:
        """The learning session, for a test or tool looking at a node that is not learning: the
        node itself uses it only under its lock (work_model)."""
        return self._shared.unlocked

    # ------------------------------------------------------------------ to W and back (work_model)
    def _on_trial_finished(self, message: TrialFinished) -> None:
        k, bag = int(message.trial_index), message.bag_path
        if k in self._shared.latest_state.learned or k in self._in_flight:
            return  # a repeated announcement (transient local: a restart hears the last ten again)
        self._in_flight.announce(k, bag)
        if message.outcome == TrialFinished.OUTCOME_ABORTED:
            self.get_logger().warning(f"trial {k} aborted ({message.abort_reason}): "
                                      f"not learned from")
            self._worker.note_aborted(k, bag, message.abort_reason)
            return
        self.get_logger().info(f"trial {k} complete: learning from {bag}")
        self._worker.learn(k, bag)

    def _retry_pending(self) -> None:
        """Timer: a trial held back by the store is tried again (someone may have freed space)."""
        if self._store_problem and (self._retry is None or self._retry.done()):
            self._retry = self._worker.retry()

    def _wake_executor(self) -> None:
        """W: have E take the hand-off now, not at its next timer tick. A task, not a guard
        condition: rclpy 7.1.6's EventsExecutor refuses guard conditions."""
        executor = self.executor
        if executor is None or self not in executor.get_nodes():
            return  # not spun (yet, or any more): nobody to wake
        try:
            executor.create_task(self._collect)
        except AttributeError:  # a SingleThreadedExecutor shut down meanwhile (its guard is gone)
            pass

    def _collect(self) -> None:
        """E (a wake-up, or the timer): act on what W handed over, then answer the requests whose
        wait is over."""
        self._take_hand_off()
        for waiter in self._waiters.due(self._shared.latest_state):
            self._release(waiter)

    def _take_hand_off(self) -> None:
        for event in self._hand_off.take_all():  # in the order W posted them
            if isinstance(event, TrialLearned):
                self._publish_report(event.report)
            elif isinstance(event, BagAnswered):
                self._answer_learn_from_bag(event)
            elif isinstance(event, StoreProblem):
                self._store_problem = event.reason

    def _publish_report(self, report: LearningReport) -> None:
        self._in_flight.reported(report.trial_index)
        self._last_report = report
        self._update_seconds.append(report.update_seconds)
        self._report_publisher.publish(report_message(report, self.get_clock().now().to_msg()))
        log = self.get_logger()
        summary = (f"trial {report.trial_index}: {report.action.value} ({report.reason}); next "
                   f"trial plays {LearningSession.describe_memory(report.memory_in_force)}"
                   + "".join(f"; note: {note}" for note in report.notes))
        if report.action == Action.UPDATED:  # (rclpy wants one severity per call site)
            log.info(summary)
        else:
            log.warning(summary)
        self._publish_memory()

    def _look_at_trial_directory(self) -> None:
        """Watch mode: complete bags (rosbag2 writes metadata.yaml last) not seen yet, in trial
        order."""
        directory = self._trial_directory
        if directory is None or not directory.is_dir():
            return
        for metadata in sorted(directory.glob("*/metadata.yaml")):
            bag, mtime = str(metadata.parent), metadata.stat().st_mtime
            if self._seen_bags.get(bag) == mtime:
                continue
            self._seen_bags[bag] = mtime
            self._worker.learn_recording(bag)

    # ------------------------------------------------------------------ serving
    def _on_get_next_memory(self, request, response):
        k = int(request.trial_index)
        if self._waiters.must_wait(k, self._shared.latest_state):  # k-1 in flight, or on its way
            ticket = self._get_next_memory.defer(request, response)
            self._waiters.add(k, ticket)
            return ticket.placeholder
        return self._answer(k, request, response)

    def _release(self, waiter: Waiter) -> None:
        request = waiter.ticket.request
        self._get_next_memory.answer(waiter.ticket, self._answer(waiter.trial_index, request,
                                                                 GetNextMemory.Response()))

    def _answer(self, k: int, request, response):
        try:
            with self._shared as session:
                served = session.memory_for(k)
            memory = served.memory
            if list(request.joint_names):
                memory = memory_from_message(build_memory_message(memory, MESSAGE_CLASSES),
                                             list(request.joint_names))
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
        with self._shared as session:
            served = session.memory_for(0)
        stamp = self.get_clock().now().to_msg()
        self._memory_publisher.publish(build_memory_message(served.memory, MESSAGE_CLASSES,
                                                            (stamp.sec, stamp.nanosec)))

    # ------------------------------------------------------------------ services
    def _on_learn_from_bag(self, request, response):
        # on the one worker, behind any announced trial: trials are learned in order
        ticket = self._learn_from_bag.defer(request, response)
        k, dry_run = int(request.trial_index), bool(request.dry_run)
        if not dry_run:  # in flight: a request for trial k + 1 waits for it
            self._in_flight.request(k)
        self._worker.answer(ticket, k, request.bag_path, dry_run)
        return ticket.placeholder

    def _answer_learn_from_bag(self, answered: BagAnswered) -> None:
        if not answered.dry_run:
            self._in_flight.answered(answered.trial_index)
        report = answered.report
        response = LearnFromBag.Response(
            report=report_message(report, self.get_clock().now().to_msg()),
            success=report.action != Action.REJECTED, message=report.reason)
        self._learn_from_bag.answer(answered.ticket, response)

    def _on_rollback(self, request, response):
        try:
            with self._shared as session:
                response.message = session.rollback(int(request.trial_index))
                response.memory_trial_index = session.store.state.memory_in_force
            response.success = True
            self.get_logger().warning(f"rollback: {response.message}")
            self._publish_memory()
        except ILCInputError as error:
            response.success, response.message = False, str(error)
        return response

    def _on_reset_memory(self, request, response):
        try:
            with self._shared as session:
                response.message = session.reset()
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
            # e.g. a guard.max_* list of another length than the joints:
            # refused, the guard as it was
            try:
                with self._shared as session:
                    session.set_guard(guard_settings(values))
            except ILCInputError as error:
                return str(error)
            self._guard_values = values
        return None

    def _on_scenario_parameter(self, name: str, value) -> Optional[str]:
        values = dict(self._scenario_values, **{name: value})
        try:
            scenario = scenario_from_parameters(values, f"node {self.get_fully_qualified_name()}",
                                                default_name=NODE_NAME)
            # a law that may diverge is refused (unless guard.allow_may_diverge), nothing changed
            with self._shared as session:
                message = session.retune(scenario)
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
        state = self._shared.latest_state
        status = DiagnosticStatus(name=f"{self.get_name()}: learning",
                                  hardware_id=self._scenario_name)
        last = self._last_report
        status.level = (DiagnosticStatus.OK if last is None or last.action == Action.UPDATED
                        else DiagnosticStatus.WARN)
        status.message = ("no trial yet" if last is None
                          else f"trial {last.trial_index}: {last.action.value}")
        values = {"trials_learned": len(state.learned), "next_trial": state.next_trial_index,
                  "memory_in_force": state.memory_in_force, "memories_stored": len(state.memories),
                  "last_action": last.action.value if last else "", "narrowings": state.narrowings,
                  "rollbacks": state.rollbacks, "frozen": state.frozen,
                  "mean_update_s": round(sum(self._update_seconds) / len(self._update_seconds), 4)
                  if self._update_seconds else 0.0, "pending": len(self._in_flight.announced)}
        status.values = [KeyValue(key=key, value=str(value)) for key, value in values.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(message)

    def on_shutdown(self) -> None:
        """Let a learning in progress finish (its commit is atomic either way), stop the worker,
        publish what it learned, then answer the requests whose memory is learned. One whose trial
        before is not learned is left unanswered, not served an older memory that its caller would
        play as this trial's: the caller asks again (the controller does while it waits), and a
        learner started again answers. (On E: node_main calls it once the spinning stopped.)"""
        self._worker.shutdown()
        self._take_hand_off()
        for waiter in self._waiters.learned(self._shared.latest_state):
            self._release(waiter)

    def destroy_node(self):
        if self._worker is not None:
            self._worker.shutdown()
        return super().destroy_node()


PROGRAM = NodeProgram(
    "learner",
    "The learner node: learns from each trial's bag (announced on trial_finished) with the "
    "scenario's\nlaw under its convergence certificate and a divergence guard, keeps every "
    "memory in a crash-safe\nstore, and serves the next trial's memory on ~/get_next_memory. "
    "Give it the scenario's parameter\nfile(s), e.g. --ros-args --params-file "
    "params/deluca_paesano_ulivi_1989.yaml (the files `ilc analyze`\ntakes); every other "
    "parameter of those files is a scenario parameter, law.* settable at run time.",
    (LearnerNode,), (LEARNER_PARAMETERS,))
main = main_for(PROGRAM)
