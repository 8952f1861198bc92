"""The learner's measured noise floor: each learned trial's error into a ``FloorEstimator``, the
estimate into every report (``FloorRecord``), and the estimator's state into the store.

What is fed: the error of every trial that played the memory served for it and was no
identification trial (an excitation is no noise), in order. The learner gives no
``memory_change_effect``: what the memory change between two trials does to the error needs the
loop from the memory to the error, which the certificate's models give only in the law's own
units. So with a fixed-gain law still learning, the trial-to-trial change of the memory (the noise
it learned from the trial before) counts as non-repeating too: it is part of what the next trial
will not repeat. The floor-reaching options, which stop or slow the memory at the floor, leave
the fresh noise alone.

A rollback (by the guard or an operator) or a reset store starts the estimate afresh: another
memory is in force, whose first ``settle_trials`` trials settle again. A retuned law does not:
the memory in force and the arm's noise are what they were.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from ilc_core.noise_floor.estimate import FloorEstimate, FloorEstimator
from ilc_core.trial import ILCInputError

SETTLE_TRIALS = 3   # trials after a (re)start the estimate does not use
WINDOW = 10         # trials the estimate rests on, the latest


def _floats(values) -> Tuple[float, ...]:
    return tuple(float(value) for value in np.asarray(values, dtype=float).ravel())


@dataclasses.dataclass(frozen=True)
class FloorRecord:
    """The estimate as a report keeps it (RMS in the error's unit, one value per joint)."""

    trials_used: int
    floor_rms: Tuple[float, ...]
    repeating_rms: Tuple[float, ...]
    nonrepeating_rms: Tuple[float, ...]
    nonrepeating_rms_low: Tuple[float, ...]     # its 90 % interval
    nonrepeating_rms_high: Tuple[float, ...]
    at_floor_rms: Tuple[float, ...]             # the largest RMS a trial at the floor has
    bands_hz: Tuple[Tuple[float, float], ...]
    nonrepeating_band_rms: Tuple[Tuple[float, ...], ...]   # per band, per joint
    # std of one trial's error norm (RMS over joints and samples) from the non-repeating part
    error_norm_spread: float
    # the smallest RMS a trial at the floor has: below it the error is still falling (none in a
    # report written before this bound was kept)
    below_floor_rms: Tuple[float, ...] = ()
    # per joint: the newest differences no longer point the same way (the error stopped falling)
    settled: Tuple[bool, ...] = ()

    @property
    def floor_norm(self) -> float:
        """The floor as an error norm (RMS over joints), what the guard compares."""
        return float(math.sqrt(np.mean(np.square(self.floor_rms))))

    def at_floor(self, rms: Sequence[float]) -> Tuple[bool, ...]:
        low = self.below_floor_rms or (0.0,) * len(self.at_floor_rms)
        settled = self.settled or (True,) * len(self.at_floor_rms)
        return tuple(bool(bottom <= value <= limit and calm)
                     for value, limit, bottom, calm in zip(rms, self.at_floor_rms, low, settled))

    @classmethod
    def from_estimate(cls, estimate: FloorEstimate) -> "FloorRecord":
        low, high = estimate.nonrepeating_rms_interval
        return cls(trials_used=int(estimate.trials_used), floor_rms=_floats(estimate.floor_rms),
                   repeating_rms=_floats(estimate.repeating_rms),
                   nonrepeating_rms=_floats(estimate.nonrepeating_rms),
                   nonrepeating_rms_low=_floats(low), nonrepeating_rms_high=_floats(high),
                   at_floor_rms=_floats(estimate.at_floor_rms),
                   below_floor_rms=_floats(estimate.below_floor_rms),
                   settled=tuple(bool(value) for value in estimate.settled),
                   bands_hz=tuple((float(a), float(b)) for a, b in estimate.bands_hz),
                   nonrepeating_band_rms=tuple(_floats(row)
                                               for row in estimate.nonrepeating_band_rms),
                   error_norm_spread=float(estimate.error_norm_spread()))

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        data["floor_norm"] = self.floor_norm
        return data

    @classmethod
    def from_dict(cls, data: Mapping) -> "FloorRecord":
        fields = {field.name for field in dataclasses.fields(cls)}
        values = {key: value for key, value in data.items() if key in fields}
        for key in ("floor_rms", "repeating_rms", "nonrepeating_rms", "nonrepeating_rms_low",
                    "nonrepeating_rms_high", "at_floor_rms", "below_floor_rms"):
            if key in values:
                values[key] = _floats(values[key])
        values["settled"] = tuple(bool(value) for value in values.get("settled", ()))
        values["bands_hz"] = tuple((float(a), float(b)) for a, b in values["bands_hz"])
        values["nonrepeating_band_rms"] = tuple(_floats(row)
                                                for row in values["nonrepeating_band_rms"])
        return cls(**values)


class FloorTracker:
    """The estimator the session keeps, with its current estimate as a record."""

    def __init__(self, joint_names: Sequence[str], sample_period: float,
                 settle_trials: int = SETTLE_TRIALS, window: int = WINDOW):
        self.estimator = FloorEstimator(joint_names, sample_period, settle_trials, window)
        self.record: Optional[FloorRecord] = None

    def observed(self, error: np.ndarray) -> "FloorTracker":
        """A copy that has also seen ``error`` (the session commits it with the trial)."""
        tracker = copy.deepcopy(self)
        try:
            tracker.estimator.add_trial(error)
        except ILCInputError:  # a trial too short for a spectrum: no measurement of the floor
            return self
        estimate = tracker.estimator.estimate()
        tracker.record = None if estimate is None else FloorRecord.from_estimate(estimate)
        return tracker

    def restarted(self) -> "FloorTracker":
        tracker = copy.deepcopy(self)
        tracker.reset()
        return tracker

    def reset(self) -> None:
        self.estimator.reset()
        self.record = None

    def state(self) -> Dict[str, np.ndarray]:
        return self.estimator.state()

    def load_state(self, arrays: Mapping[str, np.ndarray]) -> None:
        self.estimator.load_state(arrays)
        estimate = self.estimator.estimate()
        self.record = None if estimate is None else FloorRecord.from_estimate(estimate)
