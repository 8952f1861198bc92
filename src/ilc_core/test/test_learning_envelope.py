"""The safety envelope on what the learner serves (ilc_core.learning.envelope): each limit is found
where it is exceeded, a clipped memory keeps every limit, a held one is not served; through a
LearningSession a memory outside the envelope is held or clipped and the report says which limit;
a law change whose certificate says may_diverge is refused with nothing changed."""

import json
import math

import numpy as np
import pytest

from learning_cases import short_1989, simulated
from ilc_core.learning import (Action, EnvelopeAction, EnvelopeOutcome, EnvelopeRecord,
                               GuardSettings, LawMayDiverge, LearningReport, LearningSession,
                               SafetyEnvelope)
from ilc_core.learning.envelope import Limit
from ilc_core.learning.guard import default_max_abs
from ilc_core.trial import ILCInputError, Memory
from ilc_formats.parameter_files import ParameterError, Parameters

JOINTS = ("joint2", "joint3")
PERIOD = 0.01


def memory(values, injection="effort"):
    return Memory(JOINTS, PERIOD, np.asarray(values, dtype=float), injection=injection)


def zeros(n=50):
    return memory(np.zeros((n, 2)))


def rise(n=50, top=(10.0, 1.0)):
    """0 to ``top`` per joint along the trial."""
    return memory(np.linspace(0.0, 1.0, n)[:, None] * np.asarray(top))


def envelope(**limits):
    return SafetyEnvelope(JOINTS, **limits)


# ------------------------------------------------------------------------------ the envelope alone
def test_a_memory_within_every_limit_is_served_as_learned():
    checked = envelope(max_abs=(20.0, 2.0), max_rate=(100.0, 10.0),
                       max_change=20.0).check(rise(), zeros())
    assert checked.record.outcome is EnvelopeOutcome.WITHIN and checked.record.excesses == ()
    assert checked.memory is not None and np.array_equal(checked.memory.values, rise().values)


@pytest.mark.parametrize("limits, limit, joint, sample, value, bound, over", [
    # |v| reaches 10 at the last sample (49); above 8 from sample 40 on
    ({"max_abs": (8.0, 0.0)}, Limit.MAX_ABS, "joint2", 49, 10.0, 8.0, 10),
    # 10 / 49 per 0.01 s between every two samples on joint2 (equal but for rounding: any
    # sample is the worst); joint3's 1 / 49 per 0.01 s = 2.04 /s stays under 3
    ({"max_rate": (20.0, 3.0)}, Limit.MAX_RATE, "joint2", None, 1000.0 / 49.0, 20.0, 49),
    # from the zero memory: the change is the memory itself, 1.0 on joint3 at the last sample
    ({"max_change": (0.0, 0.5)}, Limit.MAX_CHANGE, "joint3", 49, 1.0, 0.5, 25),
])
def test_each_limit_is_found_with_its_joint_sample_and_excess(limits, limit, joint, sample, value,
                                                              bound, over):
    checked = envelope(**limits).check(rise(), zeros())
    assert checked.held and checked.record.outcome is EnvelopeOutcome.HELD  # hold: the default
    (excess,) = checked.record.excesses
    assert (excess.limit, excess.joint_name, excess.samples_over) == (limit, joint, over)
    assert excess.sample == sample or sample is None and 1 <= excess.sample <= 49
    assert excess.value == pytest.approx(value) and excess.bound == bound
    summary = checked.record.summary
    assert (f"{limit.value} " in summary and joint in summary
            and f"at sample {excess.sample}" in summary)
    assert ("N m/s" if limit is Limit.MAX_RATE else "N m") in summary


def test_the_change_is_measured_from_the_memory_played_last():
    played = rise()
    nudged = memory(played.values + [[0.0, 0.3]])
    assert envelope(max_change=0.5).check(nudged, played).record.outcome is EnvelopeOutcome.WITHIN
    (excess,) = envelope(max_change=0.25).check(nudged, played).record.excesses
    assert (excess.limit is Limit.MAX_CHANGE and excess.value == pytest.approx(0.3)
            and excess.samples_over == 50)


def test_zero_and_inf_are_no_limit_and_a_reference_memory_is_in_rad():
    assert not envelope().limited and not envelope(max_abs=math.inf, max_rate=0.0).limited
    assert envelope().check(rise(top=(1e6, -1e6)),
                            zeros()).record.outcome is EnvelopeOutcome.WITHIN
    reference = memory(rise().values, injection="position_reference")
    summary = envelope(max_abs=5.0).check(reference, memory(np.zeros((50, 2)),
                                                            "position_reference")).record.summary
    assert "10 rad > 5 rad on joint2" in summary


def _limits_kept(envelope_, values, played):
    amplitude = np.abs(values) <= np.where(np.isinf(envelope_.max_abs), np.inf,
                                           envelope_.max_abs) * (1 + 1e-9)
    change = np.abs(values - played) <= np.asarray(envelope_.max_change) * (1 + 1e-9)
    rate = np.abs(np.diff(values, axis=0)) / PERIOD <= np.asarray(envelope_.max_rate) * (1 + 1e-9)
    return amplitude.all() and change.all() and rate.all()


@pytest.mark.parametrize("seed", range(6))
def test_a_clipped_memory_keeps_every_limit_at_once(seed):
    """Amplitude, rate and change interact: clipping one may break another. Random memories far
    outside all three, from a played memory inside them: the clipped one keeps all three."""
    rng = np.random.default_rng(seed)
    limits = {"max_abs": (5.0, 2.0), "max_rate": (40.0, 15.0), "max_change": (1.5, 0.8)}
    clip = envelope(**limits, action=EnvelopeAction.CLIP)
    played = np.cumsum(rng.uniform(-1.0, 1.0, (200, 2)) * [0.3, 0.1], axis=0)
    # rate <= 30 and 10 /s, within max_abs
    played = memory(np.clip(played, [-4.0, -1.5], [4.0, 1.5]))
    assert envelope(**limits).excesses(played.values, played.values, PERIOD) == ()
    candidate = memory(played.values + rng.normal(0.0, 3.0, (200, 2)))
    checked = clip.check(candidate, played)
    assert checked.record.outcome is EnvelopeOutcome.CLIPPED
    # all three were exceeded
    assert {excess.limit for excess in checked.record.excesses} == set(Limit)
    assert _limits_kept(clip, checked.memory.values, played.values)
    assert clip.excesses(checked.memory.values, played.values, PERIOD) == ()


def test_a_memory_that_cannot_be_clipped_into_the_limits_is_held_saying_why():
    """Played last at 10, max_abs 4 and max_change 2: no value is within both."""
    played = memory(np.full((20, 2), 10.0))
    checked = envelope(max_abs=4.0, max_change=2.0,
                       action=EnvelopeAction.CLIP).check(memory(np.zeros((20, 2))), played)
    assert checked.held and checked.record.outcome is EnvelopeOutcome.HELD
    assert ("cannot clip" in checked.record.summary
            and "further than max_change from max_abs" in checked.record.summary)


@pytest.mark.parametrize("limits, words", [
    ({"max_abs": -1.0}, "'guard.max_abs' must be >= 0"),
    ({"max_rate": [1.0, math.nan]}, "'guard.max_rate' must be >= 0"),
    ({"max_change": [1.0, 2.0, 3.0]}, "'guard.max_change' needs one value, or one per joint (2"),
    ({"max_abs": "big"}, "'guard.max_abs' must be a number or a list of numbers"),
])
def test_bad_limits_are_refused_naming_the_parameter(limits, words):
    with pytest.raises(ILCInputError) as error:
        envelope(**limits)
    assert words in str(error.value)


def test_guard_settings_read_the_envelope_from_the_scenario_parameters_and_refuse_bad_values():
    source = "scenario.yaml"
    guard = GuardSettings.from_parameters(
        Parameters({"guard.max_abs": [400.0, 200.0], "guard.max_rate": 1e4,
                    "guard.envelope_action": "clip"}, source))
    assert (guard.max_abs == (400.0, 200.0) and guard.max_rate == (1e4,)
            and guard.max_change == (0.0,))
    assert guard.envelope_action is EnvelopeAction.CLIP
    assert (GuardSettings().envelope_action is EnvelopeAction.HOLD
            and GuardSettings().max_abs is None)
    with pytest.raises(ParameterError, match=r"scenario.yaml: parameter 'guard.max_change' must "
                       r"be >= 0"):
        GuardSettings.from_parameters(Parameters({"guard.max_change": -2.0}, source))
    with pytest.raises(ParameterError, match="guard.envelope_action"):
        GuardSettings.from_parameters(Parameters({"guard.envelope_action": "ignore"}, source))
    with pytest.raises(ILCInputError, match=r"'guard.max_abs' needs one value, or one per joint "
                       r"\(2"):
        GuardSettings(max_abs=(1.0, 2.0, 3.0)).envelope(JOINTS)


def test_max_abs_defaults_to_the_controllers_effort_limit_for_an_effort_memory():
    given = Parameters({"controller.effort_limit": [457.0, 275.0]})
    assert default_max_abs(given, 2, "effort") == (457.0, 275.0)
    assert default_max_abs(given, 2, "position_reference") == (0.0,)  # no position limit is known
    assert default_max_abs(Parameters({}), 2, "effort") == (0.0,)
    assert GuardSettings().envelope(JOINTS, (457.0, 275.0)).max_abs == (457.0, 275.0)
    # given: no limit
    assert GuardSettings(max_abs=0.0).envelope(JOINTS, (457.0, 275.0)).max_abs == (0.0, 0.0)
    with pytest.raises(ParameterError, match="controller.effort_limit"):
        default_max_abs(Parameters({"controller.effort_limit": [457.0, 275.0, 1.0]}), 2, "effort")


def test_an_envelope_record_round_trips_and_old_reports_without_one_still_load():
    record = envelope(max_abs=8.0).check(rise(), zeros()).record
    report = LearningReport(trial_index=3, bag_path="b", action=Action.HELD, reason="r",
                            envelope=record)
    data = json.loads(json.dumps(report.to_dict()))
    assert data["envelope"]["outcome"] == "held" and data["envelope"]["summary"] == record.summary
    assert LearningReport.from_dict(data) == report
    old = {key: value for key, value in data.items() if key != "envelope"}
    assert LearningReport.from_dict(old).envelope is None
    assert EnvelopeRecord.from_dict(record.to_dict()) == record


# ------------------------------------------------------------------------------- through a session
def learn(session, scenario, trials):
    reports = []
    for k in range(1, trials + 1):
        served = session.memory_for(k)
        reports.append(session.learn_trial(simulated(scenario, served.memory, k), served.memory))
    return reports


def test_a_session_holds_a_memory_that_changes_too_much_and_says_which_limit(tmp_path):
    """The short 1989 trial's first update changes joint2's memory by 288 N m: max_change 100
    holds it."""
    scenario = short_1989("guard.max_change=100.0")
    session = LearningSession(scenario, tmp_path / "store",
                              GuardSettings.from_parameters(scenario.parameters))
    reports = learn(session, scenario, 2)
    assert [report.action for report in reports] == [Action.HELD, Action.HELD]
    first = reports[0]
    # the zero memory stays in force
    assert first.memory_in_force == 0 and session.memory_for(3).memory_id == 0
    assert first.reason.startswith("update held by the safety envelope (max_change 288.4 N m > "
                                   "100 N m on joint2")
    assert "the zero memory stays in force" in first.reason
    assert first.envelope.outcome is EnvelopeOutcome.HELD
    # joint3 changes by 85 N m
    assert {excess.joint_name for excess in first.envelope.excesses} == {"joint2"}
    assert session.store.report(1) == first and session.store.state.memories == ()


def test_a_session_clips_a_memory_into_the_envelope_and_learns_on(tmp_path):
    scenario = short_1989("guard.max_change=100.0", "guard.max_abs=[400.0, 275.0]",
                          "guard.envelope_action=clip")
    session = LearningSession(scenario, tmp_path / "store",
                              GuardSettings.from_parameters(scenario.parameters))
    reports = learn(session, scenario, 5)
    # the memory of each trial, and the next
    played = [session.memory_for(k).memory for k in range(1, 7)]
    assert [report.action for report in reports] == [Action.UPDATED] * 5
    assert all(report.envelope.outcome is EnvelopeOutcome.CLIPPED for report in reports)
    assert ("; clipped by the safety envelope: max_change 288.4 N m > 100 N m on joint2"
            in reports[0].reason)
    for before, after in zip(played, played[1:]):
        assert np.abs(after.values - before.values).max() <= 100.0 * (1 + 1e-9)
        assert (np.abs(after.values) <= [400.0 * (1 + 1e-9), 275.0 * (1 + 1e-9)]).all()
    # held at the amplitude limit
    assert np.abs(played[-1].values[:, 0]).max() == pytest.approx(400.0)
    # learning goes on inside the envelope (0.074 to 0.048)
    norms = [report.error_norm for report in reports]
    assert norms == sorted(norms, reverse=True) and norms[-1] < 0.7 * norms[0]
    assert session.store.report(5).envelope == reports[-1].envelope
    assert played[-1].provenance.details["safety_envelope"].startswith("clipped: max_")


def test_a_guard_of_the_wrong_length_is_refused_at_run_time_and_the_envelope_stays(tmp_path):
    session = LearningSession(short_1989(), tmp_path / "store", GuardSettings(max_change=50.0))
    with pytest.raises(ILCInputError, match=r"'guard.max_abs' needs one value, or one per joint "
                       r"\(2"):
        session.set_guard(GuardSettings(max_abs=(1.0, 2.0, 3.0)))
    assert session.envelope.max_change == (50.0, 50.0) and session.guard.max_change == (50.0,)


def test_a_law_change_that_may_diverge_is_refused_and_changes_nothing(tmp_path):
    scenario = short_1989()
    session = LearningSession(scenario, tmp_path / "store")
    learn(session, scenario, 1)
    manifest = (session.store.directory / "store.json").read_text()
    diverging = short_1989("law.alpha.value=-3.0")
    with pytest.raises(LawMayDiverge) as refused:
        session.retune(diverging)
    certificate = refused.value.certificate
    assert certificate.verdict == "may_diverge" and certificate.summary in str(refused.value)
    assert "guard.allow_may_diverge" in str(refused.value)
    assert session.scenario is scenario and session.scenario.law.alpha.shared.value == 0.25
    assert (session.store.directory / "store.json").read_text() == manifest
    session.set_guard(GuardSettings(allow_may_diverge=True))
    assert certificate.summary in session.retune(diverging)
    assert session.scenario is diverging and session.certificate(0) == certificate
