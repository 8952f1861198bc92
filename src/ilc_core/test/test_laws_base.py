"""The update-law interface: memory bookkeeping, per-joint filters and refused input."""

import json

import numpy as np
import pytest

from ilc_core import filters, lifted, systems
from ilc_core.laws import LAWS, FilterPairLaw, OhBienSuh, StatefulLaw, UpdateLaw, UpdateResult
from ilc_core.trial import ILCInputError
from law_cases import PERIOD, PLANT, make_trial, make_memory


def test_update_packs_the_next_memory_with_provenance():
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, filters.wcam(1, 2))
    memory = make_memory(np.zeros((20, 2)))
    trial = make_trial(np.zeros((20, 2)), memory.values, trial_index=4,
                       feedback_effort=np.ones((20, 2)))
    result = law.update(trial, memory)
    assert isinstance(result, UpdateResult)
    assert result.memory.trial_index == 5
    assert result.memory.provenance.law == "de_luca_paesano_ulivi"
    assert (json.loads(result.memory.provenance.details["parameters"])["alpha"]
            == {"type": "Gain", "value": 0.25})
    assert result.memory.provenance.source_trial_index == 4
    assert result.diagnostics["update_max_abs"]["joint_0"] == pytest.approx(0.25)
    assert set(LAWS) == {"de_luca_paesano_ulivi", "kavli", "reference_learning", "arimoto",
                         "oh_bien_suh", "norm_optimal", "norm_optimal_constrained",
                         "norm_optimal_coupled", "model_inverse"}


def test_per_joint_filters_equal_separate_runs_and_a_missing_joint_is_named():
    effort = np.random.default_rng(1).standard_normal((30, 2))
    names = ("shoulder", "elbow")
    per_joint = FilterPairLaw.de_luca_paesano_ulivi({"shoulder": 0.5, "elbow": filters.wcam(1, 1)},
                                                    1.0)
    trial = make_trial(np.zeros((30, 2)), np.zeros((30, 2)), names=names, feedback_effort=effort)
    result = per_joint.update(trial, make_memory(np.zeros((30, 2)), names=names)).memory.values
    np.testing.assert_allclose(result[:, 0], 0.5 * effort[:, 0])
    np.testing.assert_allclose(result[:, 1], filters.wcam(1, 1).apply(effort[:, 1], PERIOD))
    missing = FilterPairLaw.de_luca_paesano_ulivi({"shoulder": 0.5}, 1.0)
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
        FilterPairLaw.de_luca_paesano_ulivi(0.5).update(trial, memory)


def test_missing_recorded_signal_is_named():
    trial = make_trial(np.zeros(20), np.zeros(20))
    with pytest.raises(ILCInputError, match="feedback_effort"):
        FilterPairLaw.de_luca_paesano_ulivi(0.5).update(trial, make_memory(np.zeros(20)))
    with pytest.raises(ILCInputError, match="TrialData"):
        FilterPairLaw.kavli(1.0).update("trial",
                                        make_memory(np.zeros(20), injection="position_reference"))


def test_bad_filters_are_refused_at_construction():
    with pytest.raises(ILCInputError, match="filter"):
        FilterPairLaw.de_luca_paesano_ulivi("fast")
    with pytest.raises(ILCInputError, match="alpha: empty"):
        FilterPairLaw.de_luca_paesano_ulivi({})
    with pytest.raises(ILCInputError, match="injection"):
        FilterPairLaw.kavli(1.0, injection="torque")


def test_lifted_helper_is_consistent():
    assert lifted.plant_lifted_matrix(PLANT, 5, PERIOD)[1, 0] == pytest.approx(0.3)


def test_update_carries_the_certificate_of_the_law_on_the_given_plants():
    names = ("joint2", "joint3")
    loops = {name: systems.pd_closed_loop(inertia, damping, kp, kd)
             for name, inertia, damping, kp, kd in (("joint2", 82.5, 130.0, 1037.4, 932.3),
                                                    ("joint3", 26.0, 100.0, 1298.0, 338.25))}
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, systems.TransferFunction([1.0], [0.008, 1.0]))
    rng = np.random.default_rng(3)
    effort = rng.standard_normal((200, 2))
    trial = make_trial(rng.standard_normal((200, 2)) * 1e-3, np.zeros((200, 2)), names=names,
                       feedback_effort=effort, trial_index=4)
    memory = make_memory(np.zeros((200, 2)), names=names, trial_index=4)

    plain = law.update(trial, memory)
    assert plain.certificate is None
    checked = law.update(trial, memory, plants=loops, lifted=True)
    # certifying changes nothing
    np.testing.assert_array_equal(checked.memory.values, plain.memory.values)
    assert checked.certificate.verdict in ("converges", "converges_monotonically")
    assert {entry.name for entry in checked.certificate.entries} == set(names)
    # rho is 1 exactly: v[0] never reaches a recorded sample (the marginal case the summary
    # explains)
    assert all(entry.n_samples == 200 and entry.lifted_spectral_radius < 1.0 + 1e-9
               and entry.max_contraction < 1.0 for entry in checked.certificate.entries)
    delayed = {name: systems.TransferFunction(loop.num, loop.den, lead=-0.002)
               for name, loop in loops.items()}
    unfiltered = FilterPairLaw.de_luca_paesano_ulivi(0.25, 1.0).update(trial, memory,
                                                                       plants=delayed)
    assert unfiltered.certificate.verdict == "may_diverge"


def test_the_law_interface_is_abstract_and_only_a_law_with_an_estimate_is_stateful():
    with pytest.raises(TypeError, match="abstract"):
        UpdateLaw()

    class WithoutContractionTerms(UpdateLaw):
        def parameters(self):
            return {}

        def _next_values(self, trial, memory):
            return memory.values, {}

    with pytest.raises(TypeError, match="contraction_terms"):
        WithoutContractionTerms()
    estimating = OhBienSuh(np.zeros((2, 2)), np.array([[0.0], [1.0]]))
    assert isinstance(estimating, StatefulLaw)
    assert not isinstance(FilterPairLaw.de_luca_paesano_ulivi(0.5), StatefulLaw)
    assert set(estimating.state()) == {"n_updates"}
    estimating.load_state({"n_updates": np.array(3)})
    assert estimating.n_updates == 3
    estimating.reset()
    assert estimating.n_updates == 0
