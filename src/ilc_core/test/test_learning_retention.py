"""The retention policy: a long run keeps the memory in force, the best one, the last N and every
Mth (and, asked, the same trials' bags), and learns exactly as if it kept everything."""

import numpy as np
import pytest

from learning_cases import short_1989, simulated, write_bag
from ilc_core.learning import LearningSession, MemoryStore, RetentionPolicy, StoreError
from ilc_core.learning.admission import identity_of
from ilc_formats.parameter_files import Parameters


def test_the_policy_keeps_the_last_n_every_mth_and_the_ones_always_kept():
    policy = RetentionPolicy(keep_last=3, keep_every=4)
    assert policy.kept(range(1, 12), always={2}) == {2, 4, 8, 9, 10, 11}
    assert RetentionPolicy().kept(range(1, 12)) == set(range(1, 12))  # no policy: everything
    assert RetentionPolicy(keep_last=2).kept([5], always={7}) == {5}  # only what there is
    parsed = RetentionPolicy.from_parameters(
        Parameters({"retention.keep_last": 5, "retention.prune_bags": True}))
    assert parsed == RetentionPolicy(5, 0, True)


def run(session, scenario, trials, bags):
    for k in range(1, trials + 1):
        served = session.memory_for(k)
        session.learn_bag(write_bag(bags, simulated(scenario, served.memory, k), served.memory))


def test_a_session_with_retention_learns_as_one_that_keeps_everything_and_keeps_only_what_it_says(
        tmp_path):
    everything = LearningSession(short_1989(), tmp_path / "all")
    run(everything, short_1989(), 9, tmp_path / "all_bags")
    policy = RetentionPolicy(keep_last=2, keep_every=4, prune_bags=True)
    bags = tmp_path / "bags"
    session = LearningSession(short_1989(), tmp_path / "store", trial_directory=bags,
                              retention=policy)
    run(session, short_1989(), 9, bags)

    np.testing.assert_array_equal(session.memory_for(10).memory.values,
                                  everything.memory_for(10).memory.values)
    state = session.store.state
    best = state.best.memory_id
    # memories are named by the trial they serve: learned from trial k, memory k + 1
    assert set(state.memories) == {4, 8, 9, 10} | {best}
    on_disk = {int(p.name.split("_")[1]) for p in (tmp_path / "store" / "memories").iterdir()}
    assert on_disk == set(state.memories)
    assert len(session.store.reports()) == 9  # the history stays
    kept_bags = {int(p.name.split("_")[1]) for p in bags.iterdir()}
    assert kept_bags == {4, 8, 9} | {state.best.trial_index}
    # it still loads
    reopened = MemoryStore(tmp_path / "store", identity_of(short_1989()), create=False)
    assert reopened.state == state
    with pytest.raises(StoreError, match="no memory 3"):
        reopened.memory(3)


def test_without_a_policy_every_memory_and_bag_is_kept(tmp_path):
    session = LearningSession(short_1989(), tmp_path / "store", trial_directory=tmp_path / "bags")
    run(session, short_1989(), 4, tmp_path / "bags")
    assert session.store.state.memories == (2, 3, 4, 5)
    assert len(list((tmp_path / "bags").iterdir())) == 4
