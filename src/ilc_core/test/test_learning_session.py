"""The learner's logic without ROS (ilc_core.learning.LearningSession): learning through trial bags
is the engine's learning iteration bit for bit, a restarted session resumes exactly, bad bags are
refused with the reason and change nothing, and the guard keeps a diverging law from growing."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest
import yaml

from learning_cases import PARAMS, recording_of, short_1989, simulated, write_bag
from ilc_core.learning import Action, LearningSession
from ilc_core.learning import GuardSettings
from ilc_core.scenario import load_scenario
from ilc_core.scenario.learning_run import run_learning
from ilc_core.trial_bag import write_trial_bag


def run_trials(session, scenario, trials, bags=None, first=1):
    """Play ``trials`` trials on the numpy plant with the memory the session serves, learning from
    each (through a bag when ``bags`` is a directory); the reports."""
    reports = []
    for k in range(first, first + trials):
        served = session.memory_for(k)
        trial = simulated(scenario, served.memory, k)
        if bags is None:
            reports.append(session.learn_trial(trial, served.memory))
        else:
            reports.append(session.learn_bag(write_bag(bags, trial, served.memory)))
    return reports


def test_learning_through_bags_is_the_engines_iteration_bit_for_bit(tmp_path):
    engine = run_learning(short_1989(), 5)
    scenario = short_1989()
    session = LearningSession(scenario, tmp_path / "store", trial_directory=tmp_path / "bags")
    reports = run_trials(session, scenario, 5, bags=tmp_path / "bags")
    assert [r.action for r in reports] == [Action.UPDATED] * 5
    assert [r.rms() for r in reports] == [summary.rms for summary in engine.summaries]
    served = session.memory_for(6)
    assert served.up_to_date and served.message == "" and served.memory_id == 6
    np.testing.assert_array_equal(served.memory.values, engine.final_memory.values)
    provenance = served.memory.provenance
    assert provenance.source_trial_index == 5 and provenance.law == "de_luca_paesano_ulivi"
    assert provenance.source_bags == (str((tmp_path / "bags" / "trial_0005").resolve()),)
    assert provenance.details["reference_digest"] == session.identity.reference_digest
    assert json.loads(provenance.details["error_rms"]) == reports[-1].rms()
    assert reports[-1].certificate.verdict in ("converges", "converges_monotonically")


def test_a_restarted_session_serves_and_learns_exactly_as_an_uninterrupted_one(tmp_path):
    scenario = short_1989()
    straight = LearningSession(scenario, tmp_path / "straight")
    run_trials(straight, scenario, 6)
    first = LearningSession(short_1989(), tmp_path / "resumed")
    run_trials(first, short_1989(), 3)
    resumed = LearningSession(short_1989(), tmp_path / "resumed")  # a new process would do this
    assert resumed.memory_for(4).memory_id == 4
    run_trials(resumed, short_1989(), 3, first=4)
    np.testing.assert_array_equal(resumed.memory_for(7).memory.values,
                                  straight.memory_for(7).memory.values)
    assert [r.rms() for r in resumed.store.reports()] == [r.rms()
                                                          for r in straight.store.reports()]


def test_a_law_with_an_estimate_resumes_it_from_the_store(tmp_path):
    """Oh-Bien-Suh's recursive least squares carries its estimate between trials: the store
    keeps it."""
    path = PARAMS / "oh_bien_suh_1988_two_link.yaml"
    straight_scenario = load_scenario([path])
    straight = LearningSession(straight_scenario, tmp_path / "straight")
    run_trials(straight, straight_scenario, 5)
    run_trials(LearningSession(load_scenario([path]), tmp_path / "resumed"), load_scenario([path]),
               2)
    scenario = load_scenario([path])
    resumed = LearningSession(scenario, tmp_path / "resumed")
    run_trials(resumed, scenario, 3, first=3)
    np.testing.assert_array_equal(resumed.memory_for(6).memory.values,
                                  straight.memory_for(6).memory.values)


# ------------------------------------------------------------------------------------ bad bags
@pytest.fixture
def first_trial(tmp_path):
    """A session, its first trial simulated, and a good bag of it."""
    scenario = short_1989()
    session = LearningSession(scenario, tmp_path / "store", trial_directory=tmp_path / "bags")
    served = session.memory_for(1)
    trial = simulated(scenario, served.memory, 1)
    return session, trial, served.memory, tmp_path / "bags"


def assert_refused(session, report, *words):
    assert report.action == Action.REJECTED, report
    for word in words:
        assert word in report.reason, report.reason
    # nothing learned: trial 2 plays the memory in force (the zero memory), saying why
    served = session.memory_for(2)
    assert served.memory_id == 0 and not served.up_to_date and report.reason in served.message
    assert not np.any(served.memory.values)


def test_an_aborted_trial_is_not_learned_from(first_trial):
    session, trial, memory, bags = first_trial
    bag = write_bag(bags, trial, memory, outcome="aborted",
                    abort_reason="watchdog: joint_states stopped")
    assert_refused(session, session.learn_bag(bag), "aborted", "joint_states stopped")


def test_a_half_written_bag_is_refused(first_trial):
    session, trial, memory, bags = first_trial
    bag = write_bag(bags, trial, memory)
    (bag / "metadata.yaml").unlink()  # rosbag2 writes it last
    # the trial index comes from the announcement (TrialFinished) then
    assert_refused(session, session.learn_bag(bag, trial_index=1), "no metadata.yaml")


def test_a_truncated_mcap_is_refused(first_trial):
    session, trial, memory, bags = first_trial
    bag = write_bag(bags, trial, memory)
    data = next(bag.glob("*.mcap"))
    os.truncate(data, data.stat().st_size // 2)
    assert_refused(session, session.learn_bag(bag),
                   "trial_0001.mcap does not match its sha256 digest")


def test_a_bag_without_the_signal_the_law_learns_from_is_refused(first_trial):
    session, trial, memory, bags = first_trial
    recording = recording_of(trial, memory)
    path = write_trial_bag(bags / "trial_0001", recording,
                           topics={"feedback_effort": "/elsewhere/unrelated"})
    metadata = yaml.safe_load((path / "metadata.yaml").read_text())
    assert any(t["topic_metadata"]["name"] == "/elsewhere/unrelated"
               for t in metadata["rosbag2_bagfile_information"]["topics_with_message_count"])
    report = session.learn_bag(path)
    assert report.action == Action.REJECTED and "feedback_effort" in report.reason


def test_nans_in_a_bag_are_refused(first_trial):
    session, trial, memory, bags = first_trial
    recording = recording_of(trial, memory)
    position = recording.position.copy()
    position[100, 1] = math.nan
    bag = write_trial_bag(bags / "trial_0001", dataclasses.replace(recording, position=position))
    assert_refused(session, session.learn_bag(bag), "non-finite")


@pytest.mark.parametrize("change, words", [
    ("sample_period", ("sample period",)),
    ("reference", ("another reference",)),
    ("missing_joint", ("missing",)),
    ("extra_joint", ("extra",)),
])
def test_a_bag_of_another_set_up_is_refused(first_trial, change, words):
    session, trial, memory, bags = first_trial
    recording = recording_of(trial, memory)
    if change == "sample_period":
        recording = dataclasses.replace(recording, sample_period=1e-3,
                                        stamps_ns=np.arange(recording.n_samples) * 1_000_000)
    elif change == "reference":
        recording = dataclasses.replace(recording, reference_position=recording.reference_position
                                        + 1e-3)
    else:
        names = ("joint2", "joint9") if change == "missing_joint" else ("joint1", "joint2",
                                                                        "joint3")
        widen = (lambda a: a) if len(names) == 2 else (lambda a: np.column_stack([a[:, :1], a]))
        recording = dataclasses.replace(
            recording, joint_names=names, actuated_joint_names=names, joint_states_raw=None,
            **{field: widen(getattr(recording, field)) for field in (
                "reference_position", "reference_velocity", "position", "velocity",
                "feedback_effort",
                "feedforward", "command")})
        recording = dataclasses.replace(recording, memory=dataclasses.replace(
            memory, joint_names=names, values=widen(memory.values)))
    bag = write_trial_bag(bags / "trial_0001", recording)
    assert_refused(session, session.learn_bag(bag), *words)


def test_a_reordered_joint_list_is_matched_by_name(tmp_path, first_trial):
    session, trial, memory, bags = first_trial
    recording = recording_of(trial, memory)
    swap = lambda a: a[:, ::-1]  # noqa: E731
    swapped = dataclasses.replace(
        recording, joint_names=("joint3", "joint2"), actuated_joint_names=("joint3", "joint2"),
        joint_states_raw=None,
        **{field: swap(getattr(recording, field)) for field in (
            "reference_position", "reference_velocity", "position", "velocity", "feedback_effort",
            "feedforward",
            "command")},
        memory=dataclasses.replace(memory, joint_names=("joint3", "joint2"),
                                   values=swap(memory.values)))
    report = session.learn_bag(write_trial_bag(bags / "trial_0001", swapped))
    plain = LearningSession(short_1989(), tmp_path / "plain")
    expected = plain.learn_trial(trial, memory)
    # the same numbers up to the summation order of another memory layout
    assert (report.action == Action.UPDATED and report.rms()
            == pytest.approx(expected.rms(), rel=1e-12))
    np.testing.assert_allclose(session.memory_for(2).memory.values,
                               plain.memory_for(2).memory.values, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("how", ["dotdot", "symlink", "absolute"])
def test_a_bag_path_outside_the_trial_directory_is_refused(first_trial, tmp_path, how):
    session, trial, memory, bags = first_trial
    outside = write_bag(tmp_path / "elsewhere", trial, memory)
    bags.mkdir(exist_ok=True)
    if how == "dotdot":
        path = bags / ".." / "elsewhere" / outside.name
    elif how == "symlink":
        path = bags / "trial_0001"
        path.symlink_to(outside, target_is_directory=True)
    else:
        path = outside
    report = session.learn_bag(path, trial_index=1)  # as announced
    assert_refused(session, report, "outside the trial directory", str(bags.resolve()))
    assert {"dotdot": "'..'", "symlink": "symlink", "absolute": "elsewhere"}[how] in report.reason


def test_trials_are_learned_once_and_in_order(first_trial):
    session, trial, memory, bags = first_trial
    bag = write_bag(bags, trial, memory)
    assert session.learn_bag(bag).action == Action.UPDATED
    again = session.learn_bag(bag)
    assert again.action == Action.REJECTED and "already learned" in again.reason
    assert session.memory_for(2).memory_id == 2 and session.store.state.next_trial_index == 2


# ------------------------------------------------------------------------------------ the guard
KAVLI_WIDE_ON_DELAY = [PARAMS / "variants" / "kavli_1992_6hz.yaml",
                       PARAMS / "variants" / "kavli_1992_unmodelled_delay.yaml"]


def test_the_certificate_refuses_a_law_that_may_diverge_and_learns_with_a_narrower_band(tmp_path):
    """Kavli's 6 Hz filters on a servo with a 20 ms delay its models lack: the certificate flags
    the law before anything is learned; the learner narrows the band until it certifies."""
    scenario = load_scenario([PARAMS / "kavli_1992.yaml", *KAVLI_WIDE_ON_DELAY])
    session = LearningSession(scenario, tmp_path)
    assert session.certificate(0).verdict == "may_diverge"
    report = run_trials(session, scenario, 1)[0]
    assert (report.action == Action.UPDATED and "may diverge" in report.reason
            and "narrowed" in report.reason)
    assert (report.certificate.verdict != "may_diverge"
            and report.learning_bandwidth_hz < session._base_bandwidth_hz)


def test_the_guard_rolls_back_a_growing_error_and_never_serves_a_grown_memory(tmp_path):
    """The same law forced past its certificate (guard.allow_may_diverge) on the delayed servo
    grows after a few cycles on the numpy plant. The guard puts the best memory back each time the
    error grows, narrows the band, and after guard.max_rollbacks stops learning at the best memory:
    a memory whose trial grew is never served again, and the error ends at its best value."""
    scenario = load_scenario([PARAMS / "kavli_1992.yaml", *KAVLI_WIDE_ON_DELAY])
    guard = GuardSettings(growth_tolerance=1.2, max_rollbacks=2, allow_may_diverge=True)
    session = LearningSession(scenario, tmp_path, guard)
    assert session.certificate(0).verdict == "may_diverge"
    forced = run_learning(load_scenario([PARAMS / "kavli_1992.yaml", *KAVLI_WIDE_ON_DELAY]), 20)
    norms = [math.sqrt(np.mean(np.square(list(s.rms.values())))) for s in forced.summaries]
    # without the guard the error grows again (docs/papers.md: after the 4th cycle)
    assert max(norms[4:]) > 1.5 * min(norms)
    reports = run_trials(session, scenario, 20)
    actions = [r.action for r in reports]
    assert actions.count(Action.ROLLED_BACK) == guard.max_rollbacks + 1
    best = min(r.error_norm for r in reports)
    grown = set()  # memories whose trial grew, as the guard finds them
    for k, report in enumerate(reports, start=1):
        assert session.store.state.memory_for[k] not in grown  # never served once it grew
        if report.action == Action.ROLLED_BACK:
            grown.add(session.store.state.memory_for[k])
            assert "narrowed" in report.reason
    last_rollback = len(actions) - 1 - actions[::-1].index(Action.ROLLED_BACK)
    assert "learning stops" in reports[last_rollback].reason
    after = reports[last_rollback + 1:]
    assert after and all(r.action == Action.HELD and r.error_norm == best for r in after)
    assert session.store.state.frozen
