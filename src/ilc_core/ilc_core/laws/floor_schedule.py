"""The schedule of ``floor_reaching.FloorReaching``: the ``floor.*`` settings, and what the
wrapper carries from trial to trial (``FloorProgress``), as the named arrays a learner's store
keeps."""

from __future__ import annotations

import dataclasses
import enum
import hashlib
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ..noise_floor.estimate import FloorEstimator
from ..trial import ILCInputError, TrialData


class FloorStrategy(enum.Enum):
    """How the learner approaches the floor (the values: ``floor.strategy``)."""

    FIXED_GAIN = "fixed_gain"            # the law as configured, no wrapper
    DECREASING_GAIN = "decreasing_gain"
    AVERAGE = "average"
    STOP_AT_FLOOR = "stop_at_floor"


class FloorAction(enum.Enum):
    """What the wrapper did with one trial (diagnostics ``floor_action``)."""

    LEARNED = "learned"          # the inner law's proposal, at full gain
    SCALED = "scaled"            # the proposal's change times gamma_j
    HELD = "held"                # the memory played stays (stop_at_floor, or averaging)
    AVERAGED = "averaged"        # learned once from the average of M trials at one memory


@dataclasses.dataclass(frozen=True)
class FloorSettings:
    """``floor.*``: the strategy and its schedule.

    settle_trials and window are the estimator's (``FloorEstimator``): trials ignored before the
    memory has settled, and how many trials the estimate rests on at most. confirm_trials: at-floor
    verdicts in a row before the floor counts as reached; resume_trials: verdicts in a row not at
    the floor before it counts as left.
    """

    strategy: FloorStrategy = FloorStrategy.FIXED_GAIN
    settle_trials: int = 3
    window: int = 10
    confirm_trials: int = 3
    resume_trials: int = 3
    gain_decay_trials: float = 5.0
    average_trials: int = 4

    def __post_init__(self):
        if not isinstance(self.strategy, FloorStrategy):
            raise ILCInputError(f"floor strategy must be a FloorStrategy, got {self.strategy!r}")
        for name, least in (("settle_trials", 0), ("window", 2), ("confirm_trials", 1),
                            ("resume_trials", 1), ("average_trials", 2)):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise ILCInputError(f"floor.{name} must be an integer >= {least}, got {value!r}")
        if not (np.isfinite(self.gain_decay_trials) and self.gain_decay_trials > 0):
            raise ILCInputError("floor.gain_decay_trials must be a positive number, got "
                                f"{self.gain_decay_trials!r}")

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        data["strategy"] = self.strategy.value
        return data


@dataclasses.dataclass
class FloorProgress:
    """The schedule carried from trial to trial (one object: a copy of the wrapper around a
    narrowed inner law shares it, see ``FloorReaching.around``)."""

    estimator: Optional[FloorEstimator] = None
    joint_names: Tuple[str, ...] = ()
    sample_period: float = 0.0
    reached: bool = False          # the floor was reached and not left since
    confirmations: int = 0         # at-floor verdicts in a row while not reached
    trials_at_floor: int = 0       # j of gamma_j: trials since the floor was reached
    trials_above: int = 0          # verdicts in a row not at the floor while reached
    last_memory: str = ""          # digest of the memory the last trial played
    average_memory: str = ""       # digest of the memory the running sums were taken at
    average_count: int = 0
    average_sums: Dict[str, np.ndarray] = dataclasses.field(default_factory=dict)
    previous_change: Optional[np.ndarray] = None   # the inner law's last proposed change
    floor_bound: Optional[np.ndarray] = None   # (n_joints,) RMS above which a trial left it

    def leave_floor(self) -> None:
        self.reached, self.confirmations, self.trials_at_floor, self.trials_above = (False, 0,
                                                                                     0, 0)
        self.previous_change, self.floor_bound = None, None
        self.clear_average()

    def clear_average(self) -> None:
        self.average_memory, self.average_count, self.average_sums = "", 0, {}

    def to_arrays(self) -> Dict[str, np.ndarray]:
        """The schedule, running sums and estimator as named arrays (``floor.*``,
        ``estimator.*``)."""
        arrays = {"floor.counters": np.array([int(getattr(self, name)) for name in _COUNTERS]),
                  "floor.last_memory": np.array(self.last_memory),
                  "floor.average_memory": np.array(self.average_memory)}
        if self.estimator is not None:
            arrays["floor.joint_names"] = np.array(self.joint_names)
            arrays["floor.sample_period"] = np.array(self.sample_period)
            arrays.update({f"estimator.{key}": np.asarray(value)
                           for key, value in self.estimator.state().items()})
        arrays.update({f"floor.average.{name}": value
                       for name, value in self.average_sums.items()})
        if self.previous_change is not None:
            arrays["floor.previous_change"] = self.previous_change
        if self.floor_bound is not None:
            arrays["floor.bound"] = self.floor_bound
        return arrays

    def load_arrays(self, arrays: Mapping[str, np.ndarray], settings: "FloorSettings",
                    schedule: bool) -> None:
        """Continue from ``to_arrays``' arrays: the estimator always, the schedule and the
        running sums only when ``schedule`` (the state is of the same strategy)."""
        if "floor.joint_names" in arrays:
            self.joint_names = tuple(str(name) for name in
                                     np.asarray(arrays["floor.joint_names"]).tolist())
            self.sample_period = float(arrays["floor.sample_period"])
            self.estimator = FloorEstimator(self.joint_names, self.sample_period,
                                            settle_trials=settings.settle_trials,
                                            window=settings.window)
            self.estimator.load_state({key[len("estimator."):]: value
                                       for key, value in arrays.items()
                                       if key.startswith("estimator.")})
        self.last_memory = str(arrays["floor.last_memory"])
        if not schedule:
            return
        for name, value in zip(_COUNTERS, np.asarray(arrays["floor.counters"]).tolist()):
            setattr(self, name, bool(value) if name == "reached" else int(value))
        self.average_memory = str(arrays["floor.average_memory"])
        if "floor.previous_change" in arrays:
            self.previous_change = np.array(arrays["floor.previous_change"], dtype=float)
        if "floor.bound" in arrays:
            self.floor_bound = np.array(arrays["floor.bound"], dtype=float)
        self.average_sums = {key[len("floor.average."):]: np.array(value, dtype=float)
                             for key, value in arrays.items()
                             if key.startswith("floor.average.")}

    def forget(self) -> None:
        """Everything: the estimator, the memory last played and the schedule."""
        self.estimator, self.joint_names, self.sample_period = None, (), 0.0
        self.last_memory = ""
        self.leave_floor()


# the series of a trial that are averaged (every float series a law may read)
SERIES = tuple(field.name for field in dataclasses.fields(TrialData)
               if field.name not in ("joint_names", "sample_period", "trial_index", "injection"))
_COUNTERS = ("reached", "confirmations", "trials_at_floor", "trials_above", "average_count")


def memory_digest(values: np.ndarray) -> str:
    """Tells the memory played apart from another one (bit for bit)."""
    array = np.ascontiguousarray(values, dtype=float)
    return hashlib.sha256(str(array.shape).encode() + array.tobytes()).hexdigest()
