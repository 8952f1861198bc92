"""Which memory a trial plays: the learner's, checked against the trial, or zeros that say why.

A memory is refused, never silently applied, when its joints (after re-ordering by name), its
sample period, its length, its injection point or its values (NaN, inf) do not fit the trial.
When the learner did not answer, the node's ``learner.fallback`` decides: a memory pushed on
the topic for this trial still plays; else ``hold`` replays the memory played last (``held``),
``zero`` plays zeros (and ``wait`` aborts the trial, in the node). No rclpy here (the messages
are plain Python objects).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional, Sequence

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
    source: str = ""          # 'service', 'topic' or 'held' for a played memory
    # what was done because the learner did not answer: '' | 'hold' | 'zero'
    fallback: str = ""

    @property
    def values(self) -> np.ndarray:
        return self.memory.values


class MemoryRefused(ILCInputError):
    """A memory that does not fit the trial; the message says what is wrong."""


def zero_memory(joints: Sequence[str], sample_period: float, n_samples: int, injection: str,
                trial_index: int, status: str, reason: str, fallback: str = "") -> MemoryChoice:
    memory = Memory.zeros(joints, sample_period, n_samples, injection=injection,
                          trial_index=trial_index)
    memory = dataclasses.replace(memory, provenance=MemoryProvenance(
        details={"source": "zeros", "status": status, "reason": reason}))
    return MemoryChoice(memory, status, reason, fallback=fallback)


def check_memory(message, joints: Sequence[str], sample_period: float, n_samples: int,
                 injection: str) -> Memory:
    """The FeedforwardMemory ``message`` as a Memory in ``joints`` order, or MemoryRefused naming
    the problem."""
    names = list(message.joint_names)
    if sorted(names) != sorted(joints):
        raise MemoryRefused(f"memory joints {names} are not the trial's joints {list(joints)}")
    try:
        memory = memory_from_message(message, joint_order=list(joints))
    except ILCInputError as error:
        raise MemoryRefused(str(error)) from None
    if not math.isclose(memory.sample_period, sample_period, rel_tol=1e-9, abs_tol=1e-12):
        raise MemoryRefused(f"memory sample period {memory.sample_period:g} s is not the control "
                            f"period {sample_period:g} s")
    if memory.n_samples != n_samples:
        raise MemoryRefused(f"memory has {memory.n_samples} samples, the trial has {n_samples}")
    if memory.injection != injection:
        raise MemoryRefused(f"memory is for {memory.injection!r} injection, the controller "
                            f"injects at {injection!r}")
    return memory


def choose_memory(trial_index: int, joints: Sequence[str], sample_period: float, n_samples: int,
                  injection: str, service_message=None, service_problem: str = "",
                  topic_message=None, fallback: str = "",
                  held: Optional[Memory] = None) -> MemoryChoice:
    """The service's memory if it answered, else the latest topic memory meant for this trial
    (its trial_index is the trial or 0), else zeros; a memory that does not fit is refused.

    ``fallback`` ('hold' or 'zero') says the learner did not answer: 'hold' then plays ``held``
    (the memory played last, already checked against this trial's grid) when there is one."""
    def zeros(status, reason):
        return zero_memory(joints, sample_period, n_samples, injection, trial_index, status,
                           reason, fallback)
    candidates = []
    if service_message is not None:
        candidates.append(("service", service_message))
    elif topic_message is not None and topic_message.trial_index in (0, trial_index):
        candidates.append(("topic", topic_message))
    if not candidates:
        reasons = [service_problem or "no learner service answered"]
        if topic_message is not None:
            reasons.append("the last memory on the topic is for trial "
                           f"{topic_message.trial_index}")
        if fallback == "hold":
            if held is not None:
                reason = "; ".join(reasons) + ": holding the memory of trial " \
                                              f"{held.trial_index} played last " \
                                              "(learner.fallback hold)"
                return MemoryChoice(held, PLAYED, reason, "held", fallback)
            reasons.append("no memory was played before to hold (learner.fallback hold)")
        elif fallback == "zero":
            reasons.append("learner.fallback zero")
        return zeros(NONE, "; ".join(reasons) + ": zero feedforward")
    source, message = candidates[0]
    try:
        memory = check_memory(message, joints, sample_period, n_samples, injection)
    except MemoryRefused as error:
        return zeros(REFUSED, f"memory from the {source} refused: {error}; zero feedforward")
    return MemoryChoice(memory, PLAYED, f"memory for trial {memory.trial_index} from the {source}",
                        source)


def describe(choice: MemoryChoice) -> str:
    """A log line for a trial's memory choice."""
    if choice.status != PLAYED:
        return choice.reason
    memory = choice.memory
    text = (f"playing memory of trial {memory.trial_index} from the {choice.source} (law "
            f"{memory.provenance.law or '?'}, learned from trial "
            f"{memory.provenance.source_trial_index}), max |v| "
            f"{np.max(np.abs(memory.values)):.4g}")
    return text + (f"; {choice.reason}" if choice.fallback else "")
