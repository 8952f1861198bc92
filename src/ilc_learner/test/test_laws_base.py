"""The update-law interface: memory bookkeeping, per-joint filters and refused input."""

import numpy as np
import pytest

from ilc_learner.core import filters, lifted, systems
from ilc_learner.core.laws import LAWS, DeLucaPaesanoUlivi, Kavli, UpdateResult
from ilc_learner.core.trial import ILCInputError, Memory, TrialData

PERIOD = 0.01


def make_trial(error, feedforward, injection="effort", trial_index=0, names=None, **fields):
    error = np.atleast_2d(np.asarray(error, dtype=float).T).T
    names = names or tuple(f"joint_{i}" for i in range(error.shape[1]))
    reference = np.tile(np.linspace(0, 1, error.shape[0])[:, None], (1, error.shape[1]))
    return TrialData(tuple(names), PERIOD, reference, reference - error, feedforward, trial_index=trial_index,
                     injection=injection, **fields)


def make_memory(values, injection="effort", names=None, trial_index=0):
    values = np.atleast_2d(np.asarray(values, dtype=float).T).T
    names = names or tuple(f"joint_{i}" for i in range(values.shape[1]))
    return Memory(tuple(names), PERIOD, values, trial_index=trial_index, injection=injection)


def lifted_matrix(item, n_samples):
    return filters.as_filter(item).lifted_matrix(n_samples, PERIOD)


PLANT = systems.DiscreteTransferFunction([0.0, 0.3, 0.1], [1.0, -0.6], PERIOD)


def test_update_packs_the_next_memory_with_provenance():
    law = DeLucaPaesanoUlivi(0.25, filters.wcam(1, 2))
    memory = make_memory(np.zeros((20, 2)))
    trial = make_trial(np.zeros((20, 2)), memory.values, trial_index=4, feedback_effort=np.ones((20, 2)))
    result = law.update(trial, memory)
    assert isinstance(result, UpdateResult)
    assert result.memory.trial_index == 5
    assert result.memory.provenance["law"] == "de_luca_paesano_ulivi"
    assert result.memory.provenance["parameters"]["alpha"] == {"type": "Gain", "value": 0.25}
    assert result.memory.provenance["from_trial"] == 4
    assert result.diagnostics["update_max_abs"]["joint_0"] == pytest.approx(0.25)
    assert set(LAWS) == {"de_luca_paesano_ulivi", "kavli", "reference_learning", "arimoto", "oh_bien_suh",
                         "norm_optimal", "model_inverse"}


def test_per_joint_filters_equal_separate_runs_and_a_missing_joint_is_named():
    effort = np.random.default_rng(1).standard_normal((30, 2))
    names = ("shoulder", "elbow")
    per_joint = DeLucaPaesanoUlivi({"shoulder": 0.5, "elbow": filters.wcam(1, 1)}, 1.0)
    trial = make_trial(np.zeros((30, 2)), np.zeros((30, 2)), names=names, feedback_effort=effort)
    result = per_joint.update(trial, make_memory(np.zeros((30, 2)), names=names)).memory.values
    np.testing.assert_allclose(result[:, 0], 0.5 * effort[:, 0])
    np.testing.assert_allclose(result[:, 1], filters.wcam(1, 1).apply(effort[:, 1], PERIOD))
    missing = DeLucaPaesanoUlivi({"shoulder": 0.5}, 1.0)
    with pytest.raises(ILCInputError, match="'elbow'"):
        missing.update(trial, make_memory(np.zeros((30, 2)), names=names))
    with pytest.raises(ILCInputError, match="'wrist'"):
        missing.contraction_terms("wrist")


@pytest.mark.parametrize("memory, message", [
    (make_memory(np.zeros((19, 1))), "19 samples"),
    (make_memory(np.zeros((20, 1)), names=("other",)), "joints"),
    (make_memory(np.zeros((20, 1)), injection="position_reference"), "injected"),
    ("not a memory", "Memory"),
])
def test_mismatched_memory_is_refused(memory, message):
    trial = make_trial(np.zeros(20), np.zeros(20), feedback_effort=np.zeros(20))
    with pytest.raises(ILCInputError, match=message):
        DeLucaPaesanoUlivi(0.5).update(trial, memory)


def test_missing_recorded_signal_is_named():
    trial = make_trial(np.zeros(20), np.zeros(20))
    with pytest.raises(ILCInputError, match="feedback_effort"):
        DeLucaPaesanoUlivi(0.5).update(trial, make_memory(np.zeros(20)))
    with pytest.raises(ILCInputError, match="TrialData"):
        Kavli(1.0).update("trial", make_memory(np.zeros(20), injection="position_reference"))


def test_bad_filters_are_refused_at_construction():
    with pytest.raises(ILCInputError, match="filter"):
        DeLucaPaesanoUlivi("fast")
    with pytest.raises(ILCInputError, match="alpha: empty"):
        DeLucaPaesanoUlivi({})
    with pytest.raises(ILCInputError, match="injection"):
        Kavli(1.0, injection="torque")


def test_lifted_helper_is_consistent():
    assert lifted.plant_lifted_matrix(PLANT, 5, PERIOD)[1, 0] == pytest.approx(0.3)
