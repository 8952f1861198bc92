"""What a long run keeps: the retention policy of the memory store and of the trial bags.

Without a policy (``keep_last`` 0, the default) everything is kept: every memory, every bag. A
300-trial run of the 9 s 1989 trial then holds 5.6 GB of bags. With ``keep_last`` N the learner
keeps, after each trial it learned from:

* the memory in force and the best memory (the guard rolls back to it), always;
* the memories learned for the last N trials, and for every trial whose index is a multiple of
  ``keep_every`` M (a thinned history to look back at);
* with ``prune_bags``, the trial bags (inside the trial directory only, and only of trials already
  learned from) of the same trials: the best one, the last N, every Mth.

Reports (a few kB a trial) are always kept: they are the run's history. A memory that was pruned
can no longer be rolled back to, and ``rollback`` says so.
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
from typing import FrozenSet, Iterable, List, Optional

from ilc_core.learning.store import MemoryStore, StoreError, StoreState
from ilc_formats.parameter_files import Parameters


@dataclasses.dataclass(frozen=True)
class RetentionPolicy:
    """``keep_last`` 0: keep everything (no retention)."""

    keep_last: int = 0
    keep_every: int = 0
    prune_bags: bool = False

    @property
    def active(self) -> bool:
        return self.keep_last > 0

    @classmethod
    def from_parameters(cls, parameters: Parameters) -> "RetentionPolicy":
        section = parameters.section("retention")
        return cls(keep_last=section.integer("keep_last", 0, minimum=0),
                   keep_every=section.integer("keep_every", 0, minimum=0),
                   prune_bags=section.boolean("prune_bags", False))

    def kept(self, ids: Iterable[int], always: Iterable[int] = ()) -> FrozenSet[int]:
        """Of ``ids`` (trial indices, or memories by the trial they were learned for), the ones
        kept."""
        ids = sorted(set(ids))
        if not self.active:
            return frozenset(ids)
        kept = set(ids[-self.keep_last:]) | {i for i in always if i in ids}
        if self.keep_every:
            kept |= {i for i in ids if i % self.keep_every == 0}
        return frozenset(kept)


def kept_memories(policy: RetentionPolicy, state: StoreState) -> FrozenSet[int]:
    always = {state.memory_in_force} | ({state.best.memory_id} if state.best is not None
                                        else set())
    return policy.kept(state.memories, always)


def kept_bags(policy: RetentionPolicy, state: StoreState) -> FrozenSet[int]:
    """The trials (learned from) whose bags are kept."""
    return policy.kept(state.learned,
                       {state.best.trial_index} if state.best is not None else set())


def prunable_bags(policy: RetentionPolicy, store: MemoryStore, previous: StoreState,
                  trial_directory: Optional[pathlib.Path]) -> List[pathlib.Path]:
    """The bags the policy lets go since ``previous``: those it kept then, or that were learned
    since, and does not keep now (so each commit reads a report or two, not the whole history);
    inside ``trial_directory`` only."""
    if not (policy.active and policy.prune_bags and trial_directory is not None):
        return []
    state = store.state
    since = set(state.learned) - set(previous.learned)
    candidates = (kept_bags(policy, previous) | since) - kept_bags(policy, state)
    root = pathlib.Path(trial_directory).resolve()
    bags = []
    for k in sorted(candidates):
        try:
            path = pathlib.Path(store.report(k).bag_path).resolve()
        except (StoreError, OSError, ValueError):
            # a report that cannot be read names no bag to delete
            continue
        if path != root and root in path.parents and (path / "metadata.yaml").is_file():
            bags.append(path)
    return bags


def apply_retention(policy: RetentionPolicy, store: MemoryStore, previous: StoreState,
                    trial_directory=None) -> int:
    """Prune the store (and the bags) as ``policy`` says, after a commit that followed
    ``previous``; returns how many memories and bags went."""
    if not policy.active:
        return 0
    removed = store.prune(kept_memories(policy, store.state))
    for bag in prunable_bags(policy, store, previous, trial_directory):
        shutil.rmtree(bag, ignore_errors=True)
        removed += 1
    return removed
