"""The loop a law learns through, identified from trials that played different memories.

Trials k and k+1 of one reference differ only by their memories and their noise, so the
differences Δv (memory played) and Δy (the learned signal) carry the loop alone: De
Luca-Paesano-Ulivi learn from the feedback effort, which responds to an effort memory as -w v
(eq. 16), so y = -u'; the other laws learn from the position error, so y = q and the loop is P.
Consecutive learning trials qualify as well as dedicated excitation trials: where a memory change
did not reach, the coherence says the data do not inform the loop.
"""

from __future__ import annotations

import dataclasses
import enum
from typing import Dict, List, Optional, Sequence

import numpy as np

from ..trial import ILCInputError, TrialData
from .arx import ARXModel, NotExcited, select_arx_order
from .frequency_response import FrequencyResponseEstimate, estimate_frequency_response

ARX_NA = range(1, 7)
ARX_NB = range(1, 4)


class LearnedSignal(enum.Enum):
    FEEDBACK_EFFORT = "feedback_effort"   # y = -u', the loop w of De Luca-Paesano-Ulivi
    POSITION = "position"                 # y = q, the loop P of Kavli and of reference learning

    @classmethod
    def of_law(cls, law_name: str) -> "LearnedSignal":
        return cls.FEEDBACK_EFFORT if law_name == "de_luca_paesano_ulivi" else cls.POSITION

    def of(self, trial: TrialData) -> np.ndarray:
        if self is LearnedSignal.POSITION:
            return trial.position
        if trial.feedback_effort is None:
            raise ILCInputError(f"trial {trial.trial_index}: no feedback effort recorded (the law learns from it)")
        return -trial.feedback_effort


@dataclasses.dataclass(frozen=True)
class JointIdentification:
    joint: str
    estimate: FrequencyResponseEstimate
    informed_bands: List[tuple]           # (low Hz, high Hz) where the coherence reaches the threshold
    model: Optional[ARXModel]             # None when the data determine no ARX model
    model_deviation: Optional[float]      # max |ARX - H1| / |H1| over the informed bands
    model_median_deviation: Optional[float] = None   # its median (the max sits where H1 is least sure)


@dataclasses.dataclass(frozen=True)
class TrialsIdentification:
    signal: LearnedSignal
    pairs: List[tuple]                    # (trial k, trial k') whose differences were used
    minimum_coherence: float
    joints: Dict[str, JointIdentification]


def bands(mask: np.ndarray, frequencies: np.ndarray) -> List[tuple]:
    """The runs of True in ``mask`` as (first, last) frequencies."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return [(float(frequencies[start]), float(frequencies[stop - 1])) for start, stop in zip(edges[::2], edges[1::2])]


def memory_pairs(trials: Sequence[TrialData]) -> List[tuple]:
    """Consecutive trials (by index) whose memories differ: (earlier, later)."""
    if len(trials) < 2:
        raise ILCInputError(f"identification needs at least two trials that played different memories, "
                            f"got {len(trials)}")
    ordered = sorted(trials, key=lambda trial: trial.trial_index)
    pairs = [(a, b) for a, b in zip(ordered, ordered[1:]) if np.any(a.feedforward != b.feedforward)]
    if not pairs:
        raise ILCInputError("identification: no memory change between the trials given (every trial played the "
                            "same memory), so nothing but noise tells them apart")
    return pairs


def identify_trials(trials: Sequence[TrialData], signal: LearnedSignal, segment_length: int,
                    minimum_coherence: float = 0.9) -> TrialsIdentification:
    """H1, coherence and an ARX model per joint from the differences of ``trials`` (one reference,
    one joint order, checked by the caller against the scenario)."""
    pairs = memory_pairs(trials)
    # every joint's differences at once, one (Δv, Δy) of shape (n_samples, n_joints) per pair
    differences = [(later.feedforward - earlier.feedforward, signal.of(later) - signal.of(earlier))
                   for earlier, later in pairs]
    result = {}
    for column, joint in enumerate(pairs[0][0].joint_names):
        moved = [(dv[:, column], dy[:, column]) for dv, dy in differences if np.any(dv[:, column] != dv[0, column])]
        if not moved:
            raise ILCInputError(f"identification: the memory of {joint} never changes between the trials given")
        inputs, outputs = [u for u, _ in moved], [y for _, y in moved]
        estimate = estimate_frequency_response(inputs, outputs, pairs[0][0].sample_period, segment_length)
        informed = estimate.informed(minimum_coherence) & (estimate.frequencies > 0)
        model, deviation, median = None, None, None
        if informed.any():
            try:
                model = select_arx_order(inputs, outputs, estimate.sample_period, ARX_NA, ARX_NB)
            except NotExcited:
                model = None
            if model is not None:
                fitted = model.frequency_response(estimate.frequencies[informed])
                measured = estimate.response[informed]
                relative = np.abs(fitted - measured) / np.abs(measured)
                deviation, median = float(np.max(relative)), float(np.median(relative))
        result[joint] = JointIdentification(joint, estimate, bands(informed, estimate.frequencies), model, deviation,
                                            median)
    return TrialsIdentification(signal, [(a.trial_index, b.trial_index) for a, b in pairs], minimum_coherence,
                                result)
