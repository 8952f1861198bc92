"""The learner on an identification trial's bag: the update starts from the input the trial
applied (memory + excitation, the bag's applied_feedforward), not from the memory alone, and a
bag without ``ilc.excitation`` learns as before."""

import dataclasses

import numpy as np

from learning_cases import recording_of, short_1989, simulated, write_bag
from ilc_core.identification.excitation import CUSTOM_DATA_KEY, Excitation, ExcitationKind
from ilc_core.learning import Action, LearningSession
from ilc_core.trial import Memory
from ilc_core.trial_bag import write_trial_bag

EXCITATION = Excitation(ExcitationKind.MULTISINE, (2.0, 1.0), (0.5, 40.0), period=0.2, seed=3,
                        ramp=0.05)


def excitation_trial(scenario, memory, k):
    """Trial k played with memory + EXCITATION on the numpy plant, and its bag's recording (the
    memory message the memory alone, as the controller writes it)."""
    plant = scenario.plant
    excitation = EXCITATION.signal(plant.reference.n_samples, plant.sample_period)
    applied = dataclasses.replace(memory, values=memory.values + excitation)
    trial = simulated(scenario, applied, k)
    recording = dataclasses.replace(recording_of(trial, memory),
                                    extra_custom_data={CUSTOM_DATA_KEY: EXCITATION.to_json()})
    return trial, applied, recording


def first_memory(scenario, tmp_path):
    """The memory learned from a plain trial 1: not zero, so that memory and input differ."""
    session = LearningSession(scenario, tmp_path / "store", trial_directory=tmp_path / "bags")
    zero = session.memory_for(1).memory
    session.learn_bag(write_bag(tmp_path / "bags", simulated(scenario, zero, 1), zero))
    return session, session.memory_for(2).memory


def test_an_excitation_bag_is_learned_from_memory_plus_excitation(tmp_path):
    scenario = short_1989()
    session, memory = first_memory(scenario, tmp_path)
    assert np.max(np.abs(memory.values)) > 0.0
    trial, applied, recording = excitation_trial(scenario, memory, 2)
    report = session.learn_bag(write_trial_bag(tmp_path / "bags" / "trial_0002", recording))
    assert report.action == Action.UPDATED, report.reason
    assert any("identification trial" in note for note in report.notes)
    # it did, plus the excitation
    assert not any("did not play the memory served" in note for note in report.notes)

    law = short_1989().law
    expected = law.update(trial, applied).memory
    learned = session.memory_for(3).memory
    np.testing.assert_allclose(learned.values, expected.values, rtol=1e-12, atol=1e-12)
    from_memory_alone = law.update(trial, memory).memory
    # the excitation did count
    assert np.max(np.abs(learned.values - from_memory_alone.values)) > 1e-3


def test_the_same_bag_without_the_excitation_record_is_learned_from_the_memory_alone(tmp_path):
    scenario = short_1989()
    session, memory = first_memory(scenario, tmp_path)
    trial, _, recording = excitation_trial(scenario, memory, 2)
    plain = dataclasses.replace(recording, extra_custom_data={})
    assert session.learn_bag(write_trial_bag(tmp_path / "bags" / "trial_0002",
                                             plain)).action == Action.UPDATED
    np.testing.assert_allclose(session.memory_for(3).memory.values,
                               short_1989().law.update(trial, memory).memory.values, rtol=1e-12,
                               atol=1e-12)


def test_a_disabled_excitation_record_changes_nothing_and_a_damaged_one_is_refused(tmp_path):
    scenario = short_1989()
    session, memory = first_memory(scenario, tmp_path)
    trial = simulated(scenario, memory, 2)
    disabled = Excitation(ExcitationKind.NONE, (0.0, 0.0))
    recording = dataclasses.replace(recording_of(trial, memory),
                                    extra_custom_data={CUSTOM_DATA_KEY: disabled.to_json()})
    report = session.learn_bag(write_trial_bag(tmp_path / "bags" / "trial_0002", recording))
    assert report.action == Action.UPDATED and not any("identification" in note
                                                       for note in report.notes)
    np.testing.assert_allclose(session.memory_for(3).memory.values,
                               short_1989().law.update(trial, memory).memory.values, rtol=1e-12,
                               atol=1e-12)

    trial3 = simulated(scenario, session.memory_for(3).memory, 3)
    damaged = dataclasses.replace(recording_of(trial3, session.memory_for(3).memory),
                                  extra_custom_data={CUSTOM_DATA_KEY: "{not json"})
    report = session.learn_bag(write_trial_bag(tmp_path / "bags" / "trial_0003", damaged))
    assert report.action == Action.REJECTED and "excitation record" in report.reason


def test_learn_trial_takes_the_excitation_directly(tmp_path):
    scenario = short_1989()
    plant = scenario.plant
    zero = Memory.zeros(plant.joint_names, plant.sample_period, plant.reference.n_samples,
                        injection=plant.loop.injection, trial_index=1)
    trial, applied, _ = excitation_trial(scenario, zero, 1)
    session = LearningSession(short_1989(), tmp_path / "store")
    assert session.learn_trial(trial, zero, excitation=EXCITATION).action == Action.UPDATED
    law = short_1989().law
    np.testing.assert_allclose(session.memory_for(2).memory.values,
                               law.update(trial, applied).memory.values, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(law.update(trial, zero).memory.values
                         - session.memory_for(2).memory.values)) > 1e-3
