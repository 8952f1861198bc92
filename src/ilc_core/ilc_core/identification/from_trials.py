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
import scipy.signal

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
            raise ILCInputError(f"trial {trial.trial_index}: no feedback effort recorded (the law "
                                "learns from it)")
        return -trial.feedback_effort


@dataclasses.dataclass(frozen=True)
class JointIdentification:
    joint: str
    estimate: FrequencyResponseEstimate
    # (low Hz, high Hz) where the coherence reaches the threshold
    informed_bands: List[tuple]
    model: Optional[ARXModel]             # None when the data determine no ARX model
    model_deviation: Optional[float]      # max |ARX - H1| / |H1| over the informed bands
    # its median (the max sits where H1 is least sure)
    model_median_deviation: Optional[float] = None
    # |G - G_model| / |G_model| per frequency, estimated
    model_miss: Optional[np.ndarray] = None
    model_miss_error: Optional[np.ndarray] = None   # its standard error (the noise's share)
    # spectral density of the earliest trial's tracking error
    first_error_psd: Optional[np.ndarray] = None


@dataclasses.dataclass(frozen=True)
class TrialsIdentification:
    signal: LearnedSignal
    pairs: List[tuple]                    # (trial k, trial k') whose differences were used
    minimum_coherence: float
    joints: Dict[str, JointIdentification]


def bands(mask: np.ndarray, frequencies: np.ndarray) -> List[tuple]:
    """The runs of True in ``mask`` as (first, last) frequencies."""
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(int), 0]))
    return [(float(frequencies[start]), float(frequencies[stop - 1]))
            for start, stop in zip(edges[::2], edges[1::2])]


def memory_pairs(trials: Sequence[TrialData]) -> List[tuple]:
    """Consecutive trials (by index) whose memories differ: (earlier, later)."""
    if len(trials) < 2:
        raise ILCInputError("identification needs at least two trials that played different "
                            f"memories, got {len(trials)}")
    ordered = sorted(trials, key=lambda trial: trial.trial_index)
    pairs = [(a, b) for a, b in zip(ordered, ordered[1:])
             if np.any(a.feedforward != b.feedforward)]
    if not pairs:
        raise ILCInputError("identification: no memory change between the trials given (every "
                            "trial played the same memory), so nothing but noise tells them apart")
    return pairs


def model_error(model: ARXModel, inputs, outputs, segment_length: int) -> tuple:
    """The model's error per frequency, relative to the model, and its standard error.

    The model is simulated from rest on each record's input (the trials start from rest, so no
    transient is cut) and its simulation error e = y - m is referred to the input as H1 is:
    S_ue / S_uu estimates G - G_model, with a leakage bias only as large as that difference
    (H1 of y itself is biased at the lowest lines by a memory change that does not repeat in the
    segment). Its standard error, sqrt(S_ee / (2 n S_uu)), is the noise's share."""
    options = dict(fs=1.0 / model.sample_period, nperseg=segment_length,
                   noverlap=segment_length // 2, window="hann", detrend=False)
    cross = input_power = error_power = 0.0
    averages = 0
    for u, y in zip(inputs, outputs):
        error = y - scipy.signal.lfilter(np.r_[np.zeros(model.delay), model.b], model.a, u)
        frequencies, s_ue = scipy.signal.csd(u, error, **options)
        cross = cross + s_ue
        input_power = input_power + scipy.signal.welch(u, **options)[1]
        error_power = error_power + scipy.signal.welch(error, **options)[1]
        averages += 1 + max(0, (u.size - segment_length) // (segment_length - segment_length // 2))
    magnitude = np.abs(model.frequency_response(frequencies))
    with np.errstate(divide="ignore", invalid="ignore"):
        miss = np.where(input_power > 0, np.abs(cross) / input_power / magnitude, np.inf)
        standard = np.where(input_power > 0,
                            np.sqrt(error_power / (2.0 * averages * input_power)) / magnitude,
                            np.inf)
    return miss, standard


def identify_trials(trials: Sequence[TrialData], signal: LearnedSignal, segment_length: int,
                    minimum_coherence: float = 0.9) -> TrialsIdentification:
    """H1, coherence and an ARX model per joint from the differences of ``trials`` (one reference,
    one joint order, checked by the caller against the scenario)."""
    pairs = memory_pairs(trials)
    # every joint's differences at once, one (Δv, Δy) of shape (n_samples, n_joints) per pair
    differences = [(later.feedforward - earlier.feedforward, signal.of(later) - signal.of(earlier))
                   for earlier, later in pairs]
    result = {}
    first = pairs[0][0]
    period = first.sample_period
    # what there is to learn: the earliest trial's tracking error, per frequency (the design's
    # weight)
    first_psd = scipy.signal.welch(first.error, fs=1.0 / period, nperseg=segment_length,
                                   noverlap=segment_length // 2, axis=0, detrend=False)[1]
    for column, joint in enumerate(first.joint_names):
        moved = [(dv[:, column], dy[:, column]) for dv, dy in differences
                 if np.any(dv[:, column] != dv[0, column])]
        if not moved:
            raise ILCInputError(f"identification: the memory of {joint} never changes between the "
                                "trials given")
        inputs, outputs = [u for u, _ in moved], [y for _, y in moved]
        estimate = estimate_frequency_response(inputs, outputs, pairs[0][0].sample_period,
                                               segment_length)
        informed = estimate.informed(minimum_coherence) & (estimate.frequencies > 0)
        model, deviation, median, miss, miss_error = None, None, None, None, None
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
                miss, miss_error = model_error(model, inputs, outputs, segment_length)
        result[joint] = JointIdentification(joint, estimate, bands(informed, estimate.frequencies),
                                            model, deviation, median, miss, miss_error,
                                            first_psd[:, column])
    return TrialsIdentification(signal, [(a.trial_index, b.trial_index) for a, b in pairs],
                                minimum_coherence, result)
