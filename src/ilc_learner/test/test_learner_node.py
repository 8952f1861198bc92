"""The learner node in one process with a stand-in controller (a probe node that announces trial
bags and asks for memories), each test on a ROS domain of its own. The trials are simulated on the
scenario's numpy plant and written as the controller writes them; the node must serve what the
engine's LearningSession learns from the same bags, bit for bit."""


import time

import numpy as np
import pytest

from ilc_msgs.msg import FeedforwardMemory, TrialFinished, TrialReport
from ilc_msgs.srv import GetNextMemory, LearnFromBag, Rollback
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from learning_cases import SCENARIO_1989, SHORT, short_1989, simulated, write_bag
from ilc_core.learning import LearningSession
from ilc_core.memory_message import memory_from_message
from ilc_core.scenario import parse_override
from ilc_formats.parameter_files import load_parameter_file
from ilc_learner.learner_node import LearnerNode
from ilc_ros.qos import ANNOUNCE_QOS, LATCHED_QOS
from ilc_test_support import wait_until


def scenario_parameters(*overrides):
    flat = load_parameter_file(SCENARIO_1989, "ilc_learner")
    flat.update(dict(parse_override(text) for text in (*SHORT, *overrides)))
    return flat


def parameters(tmp_path, **own):
    flat = scenario_parameters()
    flat.update({"store.directory": str(tmp_path / "store"),
                 "trial.directory": str(tmp_path / "bags")})
    flat.update({key.replace("__", "."): value for key, value in own.items()})
    return [Parameter(name, value=value) for name, value in flat.items()]


class Controller:
    """What the controller does with the learner: announce trials, ask for memories."""

    def __init__(self, context):
        self.node = Node("probe_controller", context=context)
        self.announce = self.node.create_publisher(TrialFinished, "trial_finished", ANNOUNCE_QOS)
        self.reports, self.memories = [], []
        self.node.create_subscription(TrialReport, "ilc_learner/trial_report", self.reports.append,
                                      ANNOUNCE_QOS)
        self.node.create_subscription(FeedforwardMemory, "feedforward_memory",
                                      self.memories.append, LATCHED_QOS)
        self.clients = {name: self.node.create_client(kind, f"ilc_learner/{name}")
                        for name, kind in (("get_next_memory", GetNextMemory),
                                           ("learn_from_bag", LearnFromBag),
                                           ("rollback", Rollback), ("reset_memory", Trigger))}

    def call(self, name, timeout=60.0, **fields):
        client = self.clients[name]
        assert client.wait_for_service(timeout_sec=20.0), name
        future = client.call_async(client.srv_type.Request(**fields))
        wait_until(future.done, timeout, f"{name} response")
        return future.result()

    def trial_done(self, k, bag, outcome=TrialFinished.OUTCOME_COMPLETE):
        wait_until(lambda: self.announce.get_subscription_count() > 0, 20.0,
                   "the learner's subscription")
        self.announce.publish(TrialFinished(trial_index=k, bag_path=str(bag), outcome=outcome,
                                            joint_names=["joint2", "joint3"]))


@pytest.fixture
def rig(ros_context, spin, tmp_path):
    made = []

    def make(**own):
        learner = LearnerNode(context=ros_context, parameter_overrides=parameters(tmp_path, **own))
        controller = Controller(ros_context)
        made.append((spin(learner, controller.node), learner, controller))
        return learner, controller

    yield make
    for spinner, learner, controller in made:
        spinner.close()
        learner.destroy_node()
        controller.node.destroy_node()


def play(controller, scenario, k, bags, joint_names=("joint2", "joint3")):
    """Ask for trial k's memory, play it on the numpy plant, write the bag, announce it."""
    response = controller.call("get_next_memory", trial_index=k, joint_names=list(joint_names))
    assert response.success, response.message
    memory = memory_from_message(response.memory, ["joint2", "joint3"])
    trial = simulated(scenario, memory, k)
    bag = write_bag(bags, trial, memory)
    return response, bag


def test_announced_trials_are_learned_and_the_next_memory_waits_for_them(rig, tmp_path):
    learner, controller = rig()
    scenario, bags = short_1989(), tmp_path / "bags"
    reference = LearningSession(short_1989(), tmp_path / "reference_store")
    for k in range(1, 5):
        response, bag = play(controller, scenario, k, bags)
        expected = reference.memory_for(k)
        # bit for bit what the engine learns
        np.testing.assert_array_equal(memory_from_message(response.memory,
                                                          ["joint2", "joint3"]).values,
                                      expected.memory.values)
        assert response.message == "" and response.certificate.verdict in (1, 2)
        reference.learn_bag(bag)
        controller.trial_done(k, bag)  # the next request may overtake the announcement: it waits
    response = controller.call("get_next_memory", trial_index=5, joint_names=["joint3", "joint2"])
    memory = memory_from_message(response.memory)
    assert memory.joint_names == ("joint3", "joint2") and memory.trial_index == 5
    np.testing.assert_array_equal(memory.values, reference.memory_for(5).memory.values[:, ::-1])
    assert (memory.provenance.source_trial_index == 4
            and memory.provenance.learner == "/ilc_learner")
    wait_until(lambda: len(controller.reports) >= 4, 20.0, "four trial reports")
    assert [r.trial_index for r in controller.reports] == [1, 2, 3, 4]
    assert all(r.action == TrialReport.ACTION_UPDATED for r in controller.reports)
    assert controller.reports[-1].next_memory_trial_index == 5
    wait_until(lambda: controller.memories and controller.memories[-1].trial_index == 5, 20.0,
               "the latched memory")


def test_an_aborted_trial_is_reported_and_the_memory_in_force_is_served_saying_why(rig, tmp_path):
    learner, controller = rig()
    scenario, bags = short_1989(), tmp_path / "bags"
    _, bag = play(controller, scenario, 1, bags)
    controller.trial_done(1, bag)
    response, _ = play(controller, scenario, 2, bags)
    controller.trial_done(2, bags / "trial_0002_aborted", TrialFinished.OUTCOME_ABORTED)
    response = controller.call("get_next_memory", trial_index=3)
    assert (response.success
            and "serving the memory learned for trial 2 for trial 3" in response.message)
    assert memory_from_message(response.memory).trial_index == 2
    wait_until(lambda: len(controller.reports) >= 2, 20.0, "reports")
    assert controller.reports[1].action == TrialReport.ACTION_REJECTED


def test_a_bag_outside_the_trial_directory_is_refused(rig, tmp_path):
    learner, controller = rig()
    scenario = short_1989()
    _, bag = play(controller, scenario, 1, tmp_path / "elsewhere")
    controller.trial_done(1, bag)
    wait_until(lambda: controller.reports, 20.0, "the report")
    report = controller.reports[0]
    assert (report.action == TrialReport.ACTION_REJECTED
            and "outside the trial directory" in report.action_reason)


def test_operators_can_dry_run_roll_back_and_reset(rig, tmp_path):
    learner, controller = rig()
    scenario, bags = short_1989(), tmp_path / "bags"
    for k in (1, 2):
        _, bag = play(controller, scenario, k, bags)
        controller.trial_done(k, bag)
    _, bag = play(controller, scenario, 3, bags)
    dry = controller.call("learn_from_bag", bag_path=str(bag), trial_index=3, dry_run=True)
    assert dry.success and dry.report.action == TrialReport.ACTION_UPDATED
    # unchanged by the dry run
    assert controller.call("get_next_memory", trial_index=0).memory.trial_index == 3
    rolled = controller.call("rollback", trial_index=2)
    assert rolled.success and rolled.memory_trial_index == 2
    assert controller.call("get_next_memory", trial_index=0).memory.trial_index == 2
    assert not controller.call("rollback", trial_index=99).success
    assert controller.call("reset_memory").success
    response = controller.call("get_next_memory", trial_index=0)
    assert not np.any(memory_from_message(response.memory).values)


def test_a_restarted_learner_serves_the_same_memory_and_republishes_its_reports(rig, ros_context,
                                                                                tmp_path):
    learner, controller = rig()
    scenario, bags = short_1989(), tmp_path / "bags"
    for k in range(1, 6):  # 3 settling trials, then 2: the first noise floor estimate
        _, bag = play(controller, scenario, k, bags)
        controller.trial_done(k, bag)
    before = controller.call("get_next_memory", trial_index=6)
    floor = learner.session.floor.record
    assert floor is not None and floor.trials_used == 2
    learner.destroy_node()
    again, late = rig()
    after = late.call("get_next_memory", trial_index=6)
    np.testing.assert_array_equal(np.asarray(after.memory.values.data),
                                  np.asarray(before.memory.values.data))
    # the estimator's state came back from the store with the memories
    assert again.session.floor.record == floor
    wait_until(lambda: len(late.reports) >= 5, 20.0, "the reports of the earlier trials")
    reports = {r.trial_index: r for r in late.reports}
    assert sorted(reports) == [1, 2, 3, 4, 5]
    # the measured floor in the reports: none while settling, then per joint
    assert all(len(reports[k].floor_rms) == 0 and reports[k].floor_trials == 0
               and len(reports[k].at_floor) == 0 for k in (1, 2, 3, 4))
    last = reports[5]
    assert last.floor_trials == 2 and len(last.at_floor) == 2
    np.testing.assert_allclose(last.floor_rms, floor.floor_rms)
    np.testing.assert_allclose(last.repeating_rms, floor.repeating_rms)
    assert np.all(np.asarray(last.nonrepeating_rms_low) <= np.asarray(last.nonrepeating_rms))
    assert np.all(np.asarray(last.nonrepeating_rms) <= np.asarray(last.nonrepeating_rms_high))
    assert last.floor_error_norm_spread == pytest.approx(floor.error_norm_spread)


def test_a_watched_directory_is_learned_from_in_trial_order(rig, tmp_path):
    learner, controller = rig(trial__watch=True, trial__watch_period=0.1)
    scenario, bags = short_1989(), tmp_path / "bags"
    reference = LearningSession(short_1989(), tmp_path / "reference_store")
    for k in (1, 2):
        served = reference.memory_for(k)
        bag = write_bag(bags, simulated(scenario, served.memory, k), served.memory)
        reference.learn_bag(bag)
    wait_until(lambda: len(controller.reports) >= 2, 30.0, "the watched bags' reports")
    assert [r.trial_index for r in controller.reports] == [1, 2]
    response = controller.call("get_next_memory", trial_index=3)
    np.testing.assert_array_equal(memory_from_message(response.memory).values,
                                  reference.memory_for(3).memory.values)


def test_the_law_and_the_guard_are_settable_at_run_time_and_checked(rig):
    learner, controller = rig()
    results = learner.set_parameters([Parameter("law.alpha.value", value=0.5)])
    assert results[0].successful and learner.session.scenario.law.alpha.shared.value == 0.5
    refused = learner.set_parameters([Parameter("law.beta.type", value="no_such_filter")])
    assert not refused[0].successful and "law.beta.type" in refused[0].reason
    assert not learner.set_parameters([Parameter("guard.growth_tolerance",
                                                 value=0.5)])[0].successful
    assert learner.set_parameters([Parameter("guard.growth_tolerance", value=1.5)])[0].successful
    assert learner.session.guard.growth_tolerance == 1.5
    assert learner.set_parameters([Parameter("guard.growth_spreads", value=5.0)])[0].successful
    assert learner.session.guard.growth_spreads == 5.0
    assert not learner.set_parameters([Parameter("guard.growth_spreads",
                                                 value=-1.0)])[0].successful
    # read-only
    assert not learner.set_parameters([Parameter("joints", value=["a", "b"])])[0].successful


def test_a_law_change_that_may_diverge_is_refused_with_its_certificate_unless_allowed(rig,
                                                                                      tmp_path):
    learner, controller = rig()
    expected = LearningSession(short_1989("law.alpha.value=-3.0"),
                               tmp_path / "reference_store").certificate(0)
    assert expected.verdict == "may_diverge"
    manifest = (learner.session.store.directory / "store.json").read_text()
    refused = learner.set_parameters([Parameter("law.alpha.value", value=-3.0)])[0]
    assert not refused.successful
    assert (refused.reason.startswith("law.alpha.value = -3.0 refused")
            and expected.summary in refused.reason)
    assert learner.session.scenario.law.alpha.shared.value == 0.25
    assert learner.get_parameter("law.alpha.value").value == 0.25
    # nothing committed
    assert (learner.session.store.directory / "store.json").read_text() == manifest
    assert learner.set_parameters([Parameter("guard.allow_may_diverge",
                                             value=True)])[0].successful
    assert learner.set_parameters([Parameter("law.alpha.value", value=-3.0)])[0].successful
    assert learner.session.scenario.law.alpha.shared.value == -3.0
    assert learner.session.certificate(0).summary == expected.summary


def test_the_envelope_defaults_to_the_effort_limit_is_settable_and_holds_a_memory_saying_why(
        rig, tmp_path):
    learner, controller = rig(controller__effort_limit=[457.0, 275.0])
    # the scenario's, shown in force
    assert list(learner.get_parameter("guard.max_abs").value) == [457.0, 275.0]
    assert learner.session.envelope.max_abs == (457.0, 275.0)
    refused = learner.set_parameters([Parameter("guard.max_change", value=[1.0, 2.0, 3.0])])[0]
    assert not refused.successful and ("'guard.max_change' needs one value, or one per joint (2"
                                       in refused.reason)
    assert not learner.set_parameters([Parameter("guard.max_rate", value=-1.0)])[0].successful
    assert learner.session.envelope.max_change == (0.0, 0.0)
    assert learner.set_parameters([Parameter("guard.max_change", value=100.0)])[0].successful
    assert learner.session.envelope.max_change == (100.0, 100.0)
    scenario, bags = short_1989(), tmp_path / "bags"
    _, bag = play(controller, scenario, 1, bags)
    controller.trial_done(1, bag)
    wait_until(lambda: controller.reports, 20.0, "the trial report")
    report = controller.reports[0]
    assert report.action == TrialReport.ACTION_HELD and report.next_memory_trial_index == 0
    assert report.action_reason.startswith("update held by the safety envelope "
                                           "(max_change 288.4 N m > 100 N m on joint2")
    response = controller.call("get_next_memory", trial_index=2)
    # the zero memory
    assert response.success and not np.any(memory_from_message(response.memory).values)


def test_at_shutdown_a_request_still_waiting_for_its_trial_is_not_served_an_older_memory(
        rig, tmp_path):
    """SIGTERM while a request for trial 2 waits for trial 1 (it overtook the announcement): the
    learner would serve the memory in force, trial 1's, to be played as trial 2's. It leaves the
    request unanswered instead: the controller asks again, and a learner started again answers
    it."""
    learner, controller = rig()
    # played and written; its announcement is still on its way
    play(controller, short_1989(), 1, tmp_path / "bags")
    client = controller.clients["get_next_memory"]
    waiting = client.call_async(GetNextMemory.Request(trial_index=2,
                                                      joint_names=["joint2", "joint3"]))
    # no other sign of it
    wait_until(lambda: learner._waiters, 20.0, "the request waiting for trial 1")
    learner.on_shutdown()  # what node_main calls on SIGINT / SIGTERM
    time.sleep(1.0)  # an answer (the old behaviour) is sent at once
    assert not waiting.done()
    assert learner.session.store.state.next_trial_index == 1
