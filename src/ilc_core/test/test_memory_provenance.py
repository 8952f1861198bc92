"""Memory provenance: a learned memory says which law and which trial it came from, typed, and
says it the same after the FeedforwardMemory packing and a trial bag round trip."""

import json
import pickle

import numpy as np
import pytest

from ilc_core import filters
from ilc_core.laws import FilterPairLaw
from ilc_core.memory_message import memory_from_message
from ilc_core.trial import ILCInputError, Memory, MemoryProvenance
from ilc_core.trial_bag import (FEEDFORWARD_MEMORY, TrialRecording, memory_message, read_trial_bag,
                                typestore, write_trial_bag)
from law_cases import PERIOD, make_memory, make_trial

JOINTS = ("joint2", "joint3")


def learned_memory(from_trial=4, n_samples=40):
    """The memory a De Luca-Paesano-Ulivi update learns from trial ``from_trial``."""
    rng = np.random.default_rng(7)
    memory = make_memory(np.zeros((n_samples, 2)), names=JOINTS, trial_index=from_trial)
    trial = make_trial(np.zeros((n_samples, 2)), memory.values, names=JOINTS,
                       trial_index=from_trial, feedback_effort=rng.standard_normal((n_samples, 2)))
    law = FilterPairLaw.de_luca_paesano_ulivi(0.25, filters.wcam(1, 2))
    return law, law.update(trial, memory).memory


def test_a_learned_memory_names_its_source_trial_in_the_message_and_after_a_bag_round_trip(
        tmp_path):
    law, memory = learned_memory(from_trial=4)
    assert memory.trial_index == 5 and memory.provenance.source_trial_index == 4
    assert (json.loads(memory.provenance.details["parameters"])
            == json.loads(json.dumps(law.parameters())))
    assert len(memory.provenance.parameters_digest) == 16

    store = typestore()
    message = memory_message(store, memory)
    assert (message.provenance.source_trial_index == 4
            and message.provenance.law == "de_luca_paesano_ulivi")
    assert ({item.key: item.value for item in message.provenance.details}
            == dict(memory.provenance.details))
    wire = store.deserialize_cdr(bytes(store.serialize_cdr(message, FEEDFORWARD_MEMORY)),
                                 FEEDFORWARD_MEMORY)
    assert memory_from_message(wire).provenance == memory.provenance

    n = memory.n_samples
    series = np.zeros((n, 2))
    recording = TrialRecording(5, JOINTS, JOINTS, PERIOD, n, np.arange(n) * 10_000_000, series,
                               series, series, series, series, memory.values, series, memory,
                               n_recorded=n)
    record = read_trial_bag(write_trial_bag(tmp_path / "trial_0005", recording))
    assert record.memory.provenance == memory.provenance
    assert record.memory.provenance.source_trial_index == 4


def test_provenance_is_typed_and_refuses_what_the_message_cannot_carry():
    values = np.zeros((3, 1))
    with pytest.raises(ILCInputError, match="MemoryProvenance"):
        Memory(("j",), PERIOD, values, provenance={"law": "x", "source_trial_index": 2})
    with pytest.raises(ILCInputError, match="source_trial_index"):
        MemoryProvenance(source_trial_index=-1)
    with pytest.raises(ILCInputError, match="source_trial_index"):
        MemoryProvenance(source_trial_index=True)
    with pytest.raises(ILCInputError, match="source_bags"):
        MemoryProvenance(source_bags="/bags/trial_0004")
    with pytest.raises(ILCInputError, match="alpha"):
        MemoryProvenance(details={"alpha": 0.25})
    provenance = MemoryProvenance(law="kavli", source_trial_index=3,
                                  source_bags=["/bags/trial_0003"], details={"alpha": "0.25"})
    assert provenance.source_bags == ("/bags/trial_0003",)
    with pytest.raises(TypeError):
        provenance.details["alpha"] = "0.5"  # frozen all the way down
    assert pickle.loads(pickle.dumps(provenance)) == provenance
    assert Memory.zeros(("j",), PERIOD, 3).provenance.source_trial_index == 0
