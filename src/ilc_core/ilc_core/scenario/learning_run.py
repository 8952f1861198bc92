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

    def to_dict(self) -> dict:
        data = {"trial": self.trial, "rms": self.rms, "max_abs": self.max_abs}
        if self.max_abs_state is not None:
            data["max_abs_state"] = self.max_abs_state
        if self.within_tolerance is not None:
            data["within_tolerance"] = self.within_tolerance
        return data


@dataclasses.dataclass
class LearningRun:
    scenario: object
    summaries: list
    errors: list                      # the error series of every trial, (n_samples, n_joints)
    kept_trials: dict                 # trial index -> TrialData, for plots (first, a few, last)
    final_memory: Memory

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
        return {"scenario": scenario.name, "description": scenario.description,
                "sources": list(scenario.sources), "law": scenario.law.name,
                "joints": list(scenario.plant.joint_names), "unit": scenario.plant.unit,
                "sample_period": scenario.plant.sample_period,
                "n_samples": scenario.plant.reference.n_samples,
                "tolerance": scenario.tolerance or None, "tolerance_on": scenario.tolerance_on,
                "trials_to_tolerance": self.trials_to_tolerance,
                "trials": [summary.to_dict() for summary in self.summaries]}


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


def run_learning(scenario, trials: Optional[int] = None,
                 on_trial: Optional[Callable[[TrialSummary], None]] = None,
                 record=None) -> LearningRun:
    """``trials`` learning trials on the scenario's plant; ``record``: a directory to write each
    trial's bag into, as the controller does (``ilc simulate --record``)."""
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
    return LearningRun(scenario, summaries, errors, kept, memory)
