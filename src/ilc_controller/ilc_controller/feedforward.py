"""Which memory a trial plays: the learner's, checked against the trial, or zeros that say why.

A memory is refused, never silently applied, when its joints (after re-ordering by name), its
sample period, its length, its injection point or its values (NaN, inf) do not fit the trial.
No rclpy here (the messages are plain Python objects).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from ilc_core.memory_message import memory_from_message
from ilc_core.trial import ILCInputError, Memory, MemoryProvenance

PLAYED, NONE, REFUSED = "played", "none", "refused"


@dataclasses.dataclass(frozen=True)
class MemoryChoice:
    """The memory a trial plays (zeros unless ``status`` is 'played') and why."""

    memory: Memory
    status: str
    reason: str
    source: str = ""          # 'service' or 'topic' for a played memory

    @property
    def values(self) -> np.ndarray:
        return self.memory.values


class MemoryRefused(ILCInputError):
    """A memory that does not fit the trial; the message says what is wrong."""


def zero_memory(joints: Sequence[str], sample_period: float, n_samples: int, injection: str, trial_index: int,
                status: str, reason: str) -> MemoryChoice:
    memory = Memory.zeros(joints, sample_period, n_samples, injection=injection, trial_index=trial_index)
    memory = dataclasses.replace(memory, provenance=MemoryProvenance(
        details={"source": "zeros", "status": status, "reason": reason}))
    return MemoryChoice(memory, status, reason)


def check_memory(message, joints: Sequence[str], sample_period: float, n_samples: int, injection: str) -> Memory:
    """The FeedforwardMemory ``message`` as a Memory in ``joints`` order, or MemoryRefused naming the problem."""
    names = list(message.joint_names)
    if sorted(names) != sorted(joints):
        raise MemoryRefused(f"memory joints {names} are not the trial's joints {list(joints)}")
    try:
        memory = memory_from_message(message, joint_order=list(joints))
    except ILCInputError as error:
        raise MemoryRefused(str(error)) from None
    if not math.isclose(memory.sample_period, sample_period, rel_tol=1e-9, abs_tol=1e-12):
        raise MemoryRefused(f"memory sample period {memory.sample_period:g} s is not the control period "
                            f"{sample_period:g} s")
    if memory.n_samples != n_samples:
        raise MemoryRefused(f"memory has {memory.n_samples} samples, the trial has {n_samples}")
    if memory.injection != injection:
        raise MemoryRefused(f"memory is for {memory.injection!r} injection, the controller injects at {injection!r}")
    return memory


def choose_memory(trial_index: int, joints: Sequence[str], sample_period: float, n_samples: int, injection: str,
                  service_message=None, service_problem: str = "", topic_message=None) -> MemoryChoice:
    """The service's memory if it answered, else the latest topic memory meant for this trial
    (its trial_index is the trial or 0), else zeros; a memory that does not fit is refused."""
    zeros = lambda status, reason: zero_memory(joints, sample_period, n_samples, injection,  # noqa: E731
                                               trial_index, status, reason)
    candidates = []
    if service_message is not None:
        candidates.append(("service", service_message))
    elif topic_message is not None and topic_message.trial_index in (0, trial_index):
        candidates.append(("topic", topic_message))
    if not candidates:
        reasons = [service_problem or "no learner service answered"]
        if topic_message is not None:
            reasons.append(f"the last memory on the topic is for trial {topic_message.trial_index}")
        return zeros(NONE, "; ".join(reasons) + ": zero feedforward")
    source, message = candidates[0]
    try:
        memory = check_memory(message, joints, sample_period, n_samples, injection)
    except MemoryRefused as error:
        return zeros(REFUSED, f"memory from the {source} refused: {error}; zero feedforward")
    return MemoryChoice(memory, PLAYED, f"memory for trial {memory.trial_index} from the {source}", source)
