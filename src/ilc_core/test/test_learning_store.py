"""The learner's memory store: commits reload exactly, another scenario's store is refused, and a
process killed at any instant of a commit leaves the last committed state intact."""

import dataclasses
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from ilc_core.learning import (Action, LearningReport, MemoryStore, ScenarioIdentity, StoreError,
                               StoreState, read_memory)
from ilc_core.learning import store as store_module
from ilc_core.trial import Memory, MemoryProvenance
from learning_cases import environment_importing

JOINTS, PERIOD, N = ("joint2", "joint3"), 4e-4, 300
IDENTITY = ScenarioIdentity(JOINTS, PERIOD, N, "effort", ScenarioIdentity.digest(np.zeros((N, 2))),
                            "de_luca_paesano_ulivi")


def memory(trial_index, seed=0):
    values = np.random.default_rng(seed).standard_normal((N, 2))
    return Memory(JOINTS, PERIOD, values, trial_index=trial_index, provenance=MemoryProvenance(
        law="de_luca_paesano_ulivi", source_trial_index=trial_index - 1, learner="test"))


def report(k, action=Action.UPDATED):
    return LearningReport(trial_index=k, bag_path=f"/bags/trial_{k:04d}", action=action,
                          reason="test", joint_names=JOINTS, rms_error=(0.1 / k, 0.2 / k),
                          max_abs_error=(0.3, 0.4), next_trial_index=k + 1, memory_in_force=k + 1)


def learned(state, k):
    return dataclasses.replace(state, next_trial_index=k + 1,
                               memory_for={**state.memory_for, k + 1: k + 1},
                               learned=state.learned + (k,), memories=state.memories + (k + 1,))


def test_commits_reload_exactly_and_memories_are_readable_bags(tmp_path):
    store = MemoryStore(tmp_path / "store", IDENTITY)
    assert store.state == StoreState() and store.state.memory_in_force == 0
    for k in (1, 2, 3):
        store.commit(learned(store.state, k), report(k), memory(k + 1, seed=k))
    again = MemoryStore(tmp_path / "store", IDENTITY)
    assert again.state == store.state and again.state.memory_for == {1: 0, 2: 2, 3: 3, 4: 4}
    for k in (2, 3, 4):
        np.testing.assert_array_equal(again.memory(k).values, memory(k, seed=k - 1).values)
        assert again.memory(k).provenance == memory(k).provenance
    assert [r.trial_index for r in again.reports()] == [1, 2, 3] and again.report(2) == report(2)
    np.testing.assert_array_equal(again.memory(0).values, np.zeros((N, 2)))
    # each memory is a one-message rosbag2 bag: what Foxglove and ros2 bag open
    bag = store.memory_path(4)
    assert (bag / "metadata.yaml").is_file() and len(list(bag.glob("*.mcap"))) == 1
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(next(bag.glob("*.mcap")), "rb") as stream:
        decoded = [m for _, _, _, m in make_reader(stream, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages()]
    assert (len(decoded) == 1 and decoded[0].trial_index == 4
            and list(decoded[0].joint_names) == list(JOINTS))
    np.testing.assert_array_equal(read_memory(bag).values, memory(4, seed=3).values)


def test_a_committed_memory_is_never_overwritten(tmp_path):
    store = MemoryStore(tmp_path, IDENTITY)
    store.commit(learned(store.state, 1), report(1), memory(2))
    with pytest.raises(StoreError, match="never overwritten"):
        store.commit(store.state, None, memory(2, seed=9))


@pytest.mark.parametrize("change, problem", [
    (dict(joint_names=("joint3", "joint2")), "joints"),
    (dict(sample_period=1e-3), "sample period"),
    (dict(n_samples=N + 1), "samples"),
    (dict(reference_digest="0" * 32), "another reference"),
    (dict(injection="position_reference"), "injection"),
])
def test_a_store_of_another_scenario_is_refused_with_the_reason(tmp_path, change, problem):
    MemoryStore(tmp_path, IDENTITY).commit(learned(StoreState(), 1), report(1), memory(2))
    with pytest.raises(StoreError, match=problem) as refused:
        MemoryStore(tmp_path, dataclasses.replace(IDENTITY, **change))
    assert "another scenario" in str(refused.value)
    assert MemoryStore(tmp_path, IDENTITY).state.memories == (2,)  # untouched


@pytest.mark.parametrize("failing_call", range(1, 9))
def test_a_commit_interrupted_at_any_write_leaves_the_last_committed_state(tmp_path, monkeypatch,
                                                                           failing_call):
    store = MemoryStore(tmp_path, IDENTITY)
    store.commit(learned(store.state, 1), report(1), memory(2))
    committed = store.state
    calls = {"n": 0}
    real = {name: getattr(os, name) for name in ("replace", "rename", "fsync")}

    def dying(name):
        def call(*args, **kwargs):
            calls["n"] += 1
            if calls["n"] == failing_call:
                raise OSError("the process died here")
            return real[name](*args, **kwargs)
        return call

    for name in real:
        monkeypatch.setattr(store_module.os, name, dying(name))
    try:
        store.commit(learned(committed, 2), report(2), memory(3, seed=5))
    # the failed write, said in one sentence (a real crash: the SIGKILL test below)
    except StoreError:
        pass
    monkeypatch.undo()
    reloaded = MemoryStore(tmp_path, IDENTITY)
    assert reloaded.state in (committed, learned(committed, 2))
    for memory_id in reloaded.state.memories:
        reloaded.memory(memory_id)  # every committed memory reads
    # and the next commit goes through whatever was left behind
    next_state = learned(reloaded.state, reloaded.state.next_trial_index)
    reloaded.commit(next_state, report(next_state.learned[-1]),
                    memory(next_state.next_trial_index, seed=7))
    assert MemoryStore(tmp_path, IDENTITY).state == next_state


def test_a_process_killed_while_it_commits_loses_nothing_already_committed(tmp_path):
    """SIGKILL at random instants of a stream of commits: the store reloads to a committed state
    every time, with every memory it names readable, and the writer can go on from it."""
    source = pathlib.Path(__file__).resolve().parents[2]
    environment = environment_importing(source / "ilc_core", source / "ilc_formats",
                                        pathlib.Path(__file__).parent)
    child = textwrap.dedent("""
        import dataclasses, sys
        from test_learning_store import IDENTITY, learned, memory, report
        from ilc_core.learning import MemoryStore
        store = MemoryStore(sys.argv[1], IDENTITY)
        while True:
            k = store.state.next_trial_index
            store.commit(learned(store.state, k), report(k), memory(k + 1, seed=k))
            print(k, flush=True)
    """)
    directory = tmp_path / "store"
    rng = np.random.default_rng(1)
    for attempt in range(6):
        before = (MemoryStore(directory, IDENTITY).state if (directory / "store.json").exists()
                  else StoreState())
        process = subprocess.Popen([sys.executable, "-c", child, str(directory)],
                                   stdout=subprocess.PIPE, text=True, env=environment)
        process.stdout.readline()  # at least one commit of this process went through
        time.sleep(float(rng.uniform(0.0, 0.3)))
        process.send_signal(signal.SIGKILL)
        process.wait()
        after = MemoryStore(directory, IDENTITY).state
        assert (after.next_trial_index > before.next_trial_index
                and after.learned[:len(before.learned)] == before.learned)
        store = MemoryStore(directory, IDENTITY)
        for memory_id in after.memories:
            np.testing.assert_array_equal(store.memory(memory_id).values,
                                          memory(memory_id, seed=memory_id - 1).values)
        for k in after.learned:
            assert store.report(k) == report(k)
