"""`ilc simulate`: iterate a scenario's law on its numpy plant for K trials.

Each trial starts from the same repositioned state (the papers' assumption),
plays the current memory, is recorded as TrialData, and the law turns it into
the next memory. No ROS, no PyBullet: the plant is the scenario's model.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import Callable, Optional

import numpy as np

from ilc_core.identification.excitation import CUSTOM_DATA_KEY
from ilc_core.laws import StatefulLaw
from ilc_core.noise_floor.predicted import (PredictedFloor, has_noise, law_is_covered,
                                            predict_floor)
from ilc_core.simulation import simulate_trial
from ilc_core.trial import ILCInputError, Memory, TrialData
from ilc_core.trial_bag import bag_name, write_trial_bag
from ilc_core.trial_bag.from_trial import recording_from_trial


@dataclasses.dataclass
class TrialSummary:
    trial: int
    rms: dict
    max_abs: dict
    # max-norm of [position error, velocity error], when recorded
    max_abs_state: Optional[float]
    within_tolerance: Optional[bool]
    # {joint: the trial's RMS within the predicted floor's band}, when the run predicts a floor
    at_floor: Optional[dict] = None

    def to_dict(self) -> dict:
        data = {"trial": self.trial, "rms": self.rms, "max_abs": self.max_abs}
        if self.max_abs_state is not None:
            data["max_abs_state"] = self.max_abs_state
        if self.within_tolerance is not None:
            data["within_tolerance"] = self.within_tolerance
        if self.at_floor is not None:
            data["at_floor"] = self.at_floor
        return data


@dataclasses.dataclass
class LearningRun:
    scenario: object
    summaries: list
    errors: list                      # the error series of every trial, (n_samples, n_joints)
    kept_trials: dict                 # trial index -> TrialData, for plots (first, a few, last)
    final_memory: Memory
    # the predicted floor (noise_floor.predicted), when the scenario has noise and the law is one
    # the formula covers; None otherwise
    floor: Optional[PredictedFloor] = None

    @property
    def first_at_floor(self) -> Optional[dict]:
        """{joint: the first trial at the predicted floor (None: never)}, or None without one."""
        if self.floor is None:
            return None
        return {joint: next((summary.trial for summary in self.summaries
                             if summary.at_floor and summary.at_floor[joint]), None)
                for joint in self.floor.floor()}

    @property
    def trials_to_tolerance(self) -> Optional[int]:
        for summary in self.summaries:
            if summary.within_tolerance:
                return summary.trial
        return None

    def error_ratio(self, joint: str, norm: str = "rms") -> float:
        """Last trial's error over the first trial's, for one joint (NaN when the first is zero:
        a reference the plant tracks exactly has nothing to learn, and no ratio)."""
        first, last = (getattr(self.summaries[0], norm)[joint],
                       getattr(self.summaries[-1], norm)[joint])
        return last / first if first != 0.0 else float("nan")

    def to_dict(self) -> dict:
        scenario = self.scenario
        data = {"scenario": scenario.name, "description": scenario.description,
                "sources": list(scenario.sources), "law": scenario.law.name,
                "joints": list(scenario.plant.joint_names), "unit": scenario.plant.unit,
                "sample_period": scenario.plant.sample_period,
                "n_samples": scenario.plant.reference.n_samples,
                "tolerance": scenario.tolerance or None, "tolerance_on": scenario.tolerance_on,
                "trials_to_tolerance": self.trials_to_tolerance,
                "trials": [summary.to_dict() for summary in self.summaries]}
        if self.floor is not None:
            data["floor"] = self.floor.floor()
            data["floor_detail"] = self.floor.to_dict()
            data["first_at_floor"] = self.first_at_floor
        return data


def _summary(trial: TrialData, index: int, scenario) -> TrialSummary:
    norms = trial.error_norms()
    state_error = None
    if trial.velocity is not None and trial.reference_velocity is not None:
        state_error = float(max(np.max(np.abs(trial.error)),
                                np.max(np.abs(trial.reference_velocity - trial.velocity))))
    within = None
    if scenario.tolerance > 0:
        measure = (state_error if scenario.tolerance_on == "state"
                   else max(norms["max_abs"].values()))
        within = bool(measure is not None and measure <= scenario.tolerance)
    return TrialSummary(index, norms["rms"], norms["max_abs"], state_error, within)


def kept_trial_indices(trials: int) -> set:
    """Trials worth plotting: the first, the papers' favourite 3 and 6, and the last."""
    return {index for index in (1, 2, 3, 6, trials // 2, trials) if 1 <= index <= trials}


def played_memory(scenario, memory: Memory, trial_index: int) -> Memory:
    """What trial ``trial_index`` plays: the memory, plus the excitation on an identification
    trial. The law then learns from what was played (an ILC step from the applied input), as the
    learner does from an excitation trial's bag."""
    schedule = scenario.excitation
    if schedule is None or not schedule.applies_to(trial_index):
        return memory
    excitation = schedule.excitation.signal(memory.n_samples, memory.sample_period,
                                            len(memory.joint_names))
    return dataclasses.replace(memory, values=memory.values + excitation)


def _write_bag(directory: pathlib.Path, scenario, trial: TrialData, memory: Memory,
               played: Memory) -> None:
    recording = recording_from_trial(trial, memory)
    if played is not memory:
        recording.extra_custom_data = {CUSTOM_DATA_KEY: scenario.excitation.excitation.to_json()}
    write_trial_bag(bag_path(directory, trial.trial_index), recording)


def bag_path(directory, trial_index: int) -> pathlib.Path:
    """``<directory>/trial_<k>``, the controller's name; an existing one is refused, not
    overwritten."""
    path = pathlib.Path(directory).resolve() / bag_name(trial_index)
    if path.exists():
        raise ILCInputError(f"{path} exists already: record into a new or empty directory")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def scenario_floor(scenario) -> Optional[PredictedFloor]:
    """The predicted floor of the scenario's law (the law as configured: a floor-reaching
    wrapper's inner law), or None when the scenario has no non-repeating part or its law is not
    one the formula covers."""
    law = getattr(scenario.law, "inner", scenario.law)
    if not (has_noise(scenario.plant) and law_is_covered(law)):
        return None
    return predict_floor(scenario, law=law)


def _settled_spread(summaries, joints) -> dict:
    """{joint: the trial-to-trial standard deviation of the RMS over the run's second half}
    (empty with fewer than 4 trials there)."""
    settled = summaries[len(summaries) // 2:]
    if len(settled) < 4:
        return {}
    return {joint: float(np.std([summary.rms[joint] for summary in settled], ddof=1))
            for joint in joints}


def mark_at_floor(summaries, floor: PredictedFloor) -> None:
    """Set every summary's ``at_floor``: its RMS within the floor's band, the band from the
    predicted spread and the run's own trial-to-trial spread, the larger."""
    spread = _settled_spread(summaries, floor.floor())
    for summary in summaries:
        summary.at_floor = floor.at_floor(summary.rms, spread)


def run_learning(scenario, trials: Optional[int] = None,
                 on_trial: Optional[Callable[[TrialSummary], None]] = None,
                 record=None, predict: bool = True) -> LearningRun:
    """``trials`` learning trials on the scenario's plant; ``record``: a directory to write each
    trial's bag into, as the controller does (``ilc simulate --record``); ``predict``: on a noisy
    scenario with a filter-pair law, predict the floor (``LearningRun.floor``) and mark each
    trial's ``at_floor`` (a few extra trials at a fixed memory, before the run)."""
    floor = scenario_floor(scenario) if predict else None
    trials = scenario.trials if trials is None else int(trials)
    if record is not None:
        for index in range(1, trials + 1):  # refused before the first trial, not after the fifth
            bag_path(record, index)
    plant = scenario.plant
    if isinstance(scenario.law, StatefulLaw):  # estimator state must not leak between runs
        scenario.law.reset()
    memory = Memory.zeros(plant.joint_names, plant.sample_period, plant.reference.n_samples,
                          injection=plant.loop.injection, trial_index=1)
    keep = kept_trial_indices(trials)
    summaries, errors, kept = [], [], {}
    for index in range(1, trials + 1):
        played = played_memory(scenario, memory, index)
        trial = simulate_trial(plant.loop, plant.reference, played, seed=scenario.seed + index,
                               trial_index=index)
        if record is not None:
            _write_bag(pathlib.Path(record), scenario, trial, memory, played)
        summary = _summary(trial, index, scenario)
        summaries.append(summary)
        errors.append(trial.error)
        if index in keep:
            kept[index] = trial
        if on_trial is not None:
            on_trial(summary)
        memory = scenario.law.update(trial, played).memory
    if floor is not None:
        mark_at_floor(summaries, floor)
    return LearningRun(scenario, summaries, errors, kept, memory, floor)
