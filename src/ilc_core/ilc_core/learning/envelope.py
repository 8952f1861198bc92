"""The safety envelope on what the learner serves: a memory learned for the next trial is checked,
before it is committed, against limits in the memory's own unit (N m for an effort memory, rad for
a position-reference one), per joint:

* ``max_abs``: the largest |v|;
* ``max_rate``: the largest |dv/dt| between two samples, unit/s;
* ``max_change``: the largest change from the memory played last, ||v_{k+1} - v_k||_inf.

A limit of 0 (or .inf) is no limit. A memory outside them is HELD (not served: the memory in force
stays) or CLIPPED into them, as ``EnvelopeAction`` says; ``EnvelopeRecord`` says which limits it
exceeded, by how much and where, for the learner's report.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from typing import Mapping, Optional, Sequence, Tuple

import numpy as np

from ilc_core.trial import INJECTION_EFFORT, ILCInputError, Memory

# A value above its limit by less than this fraction is rounding (p + C - p is not C in floats),
# not an excess.
RELATIVE_TOLERANCE = 1e-9
UNITS = {INJECTION_EFFORT: "N m"}   # else rad: a position-reference memory


class Limit(enum.Enum):
    MAX_ABS = "max_abs"         # |v|
    MAX_RATE = "max_rate"       # |dv/dt|, unit/s
    MAX_CHANGE = "max_change"   # |v_{k+1} - v_k|, from the memory played last


class EnvelopeAction(enum.Enum):
    """What the learner does with a memory outside the envelope (guard.envelope_action)."""

    CLIP = "clip"   # serve it clipped into the limits
    HOLD = "hold"   # do not serve it: the memory in force stays


class EnvelopeOutcome(enum.Enum):
    WITHIN = "within"     # served as learned
    CLIPPED = "clipped"   # served clipped into the limits
    HELD = "held"         # not served


@dataclasses.dataclass(frozen=True)
class LimitExcess:
    """One limit exceeded on one joint: the worst sample, its value, the limit, how many samples
    exceed it."""

    limit: Limit
    joint_name: str
    sample: int
    value: float
    bound: float
    samples_over: int

    def describe(self, unit: str) -> str:
        unit = f"{unit}/s" if self.limit is Limit.MAX_RATE else unit
        return (f"{self.limit.value} {self.value:.4g} {unit} > {self.bound:.4g} {unit} "
                f"on {self.joint_name} at sample {self.sample} ({self.samples_over} sample(s) "
                f"over, worst by {self.value - self.bound:.4g} {unit})")

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "limit": self.limit.value}

    @classmethod
    def from_dict(cls, data: Mapping) -> "LimitExcess":
        return cls(**{**data, "limit": Limit(data["limit"])})


@dataclasses.dataclass(frozen=True)
class EnvelopeRecord:
    """What the envelope made of a learned memory, as the learner's report keeps it. ``problem``:
    why a memory to be clipped was held instead (clipping could not satisfy every limit)."""

    outcome: EnvelopeOutcome
    excesses: Tuple[LimitExcess, ...] = ()
    unit: str = ""
    problem: str = ""

    @property
    def summary(self) -> str:
        if self.outcome is EnvelopeOutcome.WITHIN:
            return "within the safety envelope"
        text = "; ".join(excess.describe(self.unit) for excess in self.excesses)
        return text + (f" ({self.problem})" if self.problem else "")

    def to_dict(self) -> dict:
        return {"outcome": self.outcome.value,
                "excesses": [excess.to_dict() for excess in self.excesses],
                "unit": self.unit, "problem": self.problem, "summary": self.summary}

    @classmethod
    def from_dict(cls, data: Mapping) -> "EnvelopeRecord":
        return cls(EnvelopeOutcome(data["outcome"]),
                   tuple(LimitExcess.from_dict(e) for e in data.get("excesses", ())),
                   data.get("unit", ""), data.get("problem", ""))


@dataclasses.dataclass(frozen=True)
class EnvelopeResult:
    """``memory``: the memory to serve (the candidate, or it clipped), None when it is held."""

    record: EnvelopeRecord
    memory: Optional[Memory]

    @property
    def held(self) -> bool:
        return self.memory is None


def limit_values(name: str, value) -> Tuple[float, ...]:
    """A limit as given, one number for every joint or one per joint; ILCInputError naming
    ``guard.<name>`` when a value is negative, NaN or not a number (0 and .inf: no limit)."""
    items = [value] if isinstance(value, (int, float)) and not isinstance(value, bool) else value
    if (isinstance(items, (str, bytes))
            or not isinstance(items, Sequence) and not hasattr(items, "__array__")):
        raise ILCInputError(f"parameter 'guard.{name}' must be a number or a list of numbers, "
                            f"got {value!r}")
    items = list(items)
    if not items or any(isinstance(item, bool)
                        or not isinstance(item, (int, float, np.floating, np.integer))
                        for item in items):
        raise ILCInputError(f"parameter 'guard.{name}' must be a number or a list of numbers, "
                            f"got {value!r}")
    if any(math.isnan(item) or item < 0.0 for item in items):
        raise ILCInputError(f"parameter 'guard.{name}' must be >= 0 (0 or .inf: no limit), "
                            f"got {list(items)}")
    return tuple(float(item) for item in items)


def _per_joint(name: str, value, joint_names: Tuple[str, ...]) -> Tuple[float, ...]:
    limits = limit_values(name, value)
    if len(limits) == 1:
        return limits * len(joint_names)
    if len(limits) != len(joint_names):
        raise ILCInputError(f"parameter 'guard.{name}' needs one value, or one per joint "
                            f"({len(joint_names)}: {list(joint_names)}), got {len(limits)}")
    return limits


def _bounds(limits: Tuple[float, ...]) -> np.ndarray:
    """Per joint, inf where there is no limit (0 or inf)."""
    return np.array([limit if 0.0 < limit < math.inf else math.inf for limit in limits])


@dataclasses.dataclass(frozen=True)
class SafetyEnvelope:
    """Per-joint limits on a memory (one value broadcasts to every joint); 0 or .inf: no limit."""

    joint_names: Tuple[str, ...]
    max_abs: Tuple[float, ...] = (0.0,)      # |v|, the memory's unit
    max_rate: Tuple[float, ...] = (0.0,)     # |dv/dt|, unit/s
    max_change: Tuple[float, ...] = (0.0,)   # |v_{k+1} - v_k| from the memory played last
    action: EnvelopeAction = EnvelopeAction.HOLD

    def __post_init__(self):
        joints = tuple(self.joint_names)
        object.__setattr__(self, "joint_names", joints)
        for limit in Limit:
            object.__setattr__(self, limit.value,
                               _per_joint(limit.value, getattr(self, limit.value), joints))
        if not isinstance(self.action, EnvelopeAction):
            raise ILCInputError(f"guard.envelope_action must be an EnvelopeAction, "
                                f"got {self.action!r}")

    @property
    def limited(self) -> bool:
        """Whether any limit is set (else every memory is within)."""
        return any(np.isfinite(_bounds(getattr(self, limit.value))).any() for limit in Limit)

    def check(self, candidate: Memory, played: Memory) -> EnvelopeResult:
        """``candidate`` (to be played next) against the limits and the memory ``played`` last."""
        if candidate.joint_names != self.joint_names or played.joint_names != self.joint_names \
                or candidate.values.shape != played.values.shape:
            raise ILCInputError(f"safety envelope on {list(self.joint_names)}: the memory learned "
                                f"({list(candidate.joint_names)}, {candidate.n_samples} samples) "
                                f"and the memory played ({list(played.joint_names)}, "
                                f"{played.n_samples} samples) do not match it")
        unit = UNITS.get(candidate.injection, "rad")
        excesses = self.excesses(candidate.values, played.values, candidate.sample_period)
        if not excesses:
            return EnvelopeResult(EnvelopeRecord(EnvelopeOutcome.WITHIN, unit=unit), candidate)
        if self.action is EnvelopeAction.HOLD:
            return EnvelopeResult(EnvelopeRecord(EnvelopeOutcome.HELD, excesses, unit), None)
        clipped, problem = self.clipped(candidate.values, played.values, candidate.sample_period)
        if clipped is not None:
            left = self.excesses(clipped, played.values, candidate.sample_period)
            if left:  # a bug's safety net: never serve a memory outside the limits
                clipped, problem = None, ("the clipped memory still exceeds "
                                          + "; ".join(e.describe(unit) for e in left))
        if clipped is None:
            return EnvelopeResult(EnvelopeRecord(EnvelopeOutcome.HELD, excesses, unit,
                                                 f"cannot clip: {problem}"), None)
        return EnvelopeResult(EnvelopeRecord(EnvelopeOutcome.CLIPPED, excesses, unit),
                              dataclasses.replace(candidate, values=clipped))

    def excesses(self, values: np.ndarray, played: np.ndarray,
                 sample_period: float) -> Tuple[LimitExcess, ...]:
        """Every (limit, joint) exceeded by ``values``, at its worst sample."""
        measured = {Limit.MAX_ABS: np.abs(values), Limit.MAX_CHANGE: np.abs(values - played),
                    # the rate between samples i - 1 and i, reported at i
                    # (none at the first sample)
                    Limit.MAX_RATE: np.vstack([np.zeros((1, values.shape[1])),
                                               np.abs(np.diff(values, axis=0)) / sample_period])}
        found = []
        for limit in Limit:
            bounds = _bounds(getattr(self, limit.value))
            over = measured[limit] > bounds * (1.0 + RELATIVE_TOLERANCE)
            for joint in np.flatnonzero(over.any(axis=0)):
                worst = int(np.argmax(measured[limit][:, joint]))
                found.append(LimitExcess(limit, self.joint_names[joint], worst,
                                         float(measured[limit][worst, joint]),
                                         float(bounds[joint]), int(over[:, joint].sum())))
        return tuple(found)

    def clipped(self, values: np.ndarray, played: np.ndarray,
                sample_period: float) -> Tuple[Optional[np.ndarray], str]:
        """(``values`` clipped into the limits, "") or (None, why it cannot be). The change and
        the amplitude bound each sample to an interval; a forward pass then limits the rate inside
        those intervals. When the memory played is within the limits the intervals move by at most
        the rate limit per sample, so the pass always finds a step; else it may not (say so)."""
        amplitude, change = _bounds(self.max_abs), _bounds(self.max_change)
        low = np.maximum(-amplitude, played - change)
        high = np.minimum(amplitude, played + change)
        empty = np.argwhere(low > high)
        if empty.size:
            sample, joint = (int(index) for index in empty[0])
            return None, (f"the memory played last ({played[sample, joint]:.4g} "
                          f"on {self.joint_names[joint]} at sample {sample}) "
                          f"is further than max_change from max_abs")
        clipped = np.clip(values, low, high)
        step = _bounds(self.max_rate) * sample_period
        for joint in np.flatnonzero(np.isfinite(step)):
            column, limit = clipped[:, joint], float(step[joint])
            floor, ceiling = low[:, joint], high[:, joint]
            for sample in range(1, column.shape[0]):
                lowest = max(floor[sample], column[sample - 1] - limit)
                highest = min(ceiling[sample], column[sample - 1] + limit)
                if lowest > highest:
                    return None, (f"no step within max_rate keeps {self.joint_names[joint]} "
                                  f"within max_abs and max_change at sample {sample}")
                column[sample] = min(max(column[sample], lowest), highest)
        return clipped, ""
