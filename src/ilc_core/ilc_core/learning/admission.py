"""What a trial bag must be before the learner reads it, and how it is matched to the scenario:
its path inside the trial directory (symlinks followed), its joints by name, the scenario it
belongs to (``ScenarioIdentity``)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import pathlib

import numpy as np

from ilc_core.learning.records import ScenarioIdentity
from ilc_core.trial import ILCInputError, Memory, TrialData
from ilc_core.trial_bag.controller_state import PlayedTrajectory
from ilc_formats.parameter_files import Parameters


REFERENCE_TOLERANCE = 1e-9  # rad: a bag's reference is the scenario's when it agrees to this


class BagRefused(ILCInputError):
    """A bag path or a bag the learner will not learn from; the message says why."""


def identity_of(scenario) -> ScenarioIdentity:
    plant = scenario.plant
    return ScenarioIdentity(tuple(plant.joint_names), float(plant.sample_period),
                            int(plant.reference.n_samples), plant.loop.injection,
                            ScenarioIdentity.digest(plant.reference.position), scenario.law.name)


def parameters_digest(parameters: Parameters) -> str:
    text = json.dumps(parameters.as_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def mismatch(trial: TrialData, identity: ScenarioIdentity, reference: np.ndarray) -> str:
    """What makes ``trial`` (joints already in the scenario's order) another scenario's; "" if
    nothing."""
    if trial.joint_names != tuple(identity.joint_names):
        return (f"the bag's joints {list(trial.joint_names)} "
                f"are not the scenario's {list(identity.joint_names)}")
    if not math.isclose(trial.sample_period, identity.sample_period, rel_tol=1e-6):
        return (f"sample period {trial.sample_period:g} s, "
                f"the scenario's is {identity.sample_period:g} s")
    if trial.n_samples != identity.n_samples:
        return f"{trial.n_samples} samples, the scenario's trial has {identity.n_samples}"
    if trial.injection != identity.injection:
        return (f"memory injected as {trial.injection}, "
                f"the scenario's law injects as {identity.injection}")
    deviation = float(np.max(np.abs(trial.reference - reference)))
    if deviation > REFERENCE_TOLERANCE:
        return f"another reference: it differs from the scenario's by up to {deviation:.3g}"
    return ""


def played_trajectory(scenario, store, trial_index: int = 0) -> PlayedTrajectory:
    """What trial ``trial_index`` (0: the next the store expects) asked the arm to play: the
    scenario's reference plus the memory served for it (for a ros2_control recording, which holds
    only the sum)."""
    state = store.state
    k = state.next_trial_index if not trial_index else int(trial_index)
    plant = scenario.plant
    return PlayedTrajectory(tuple(plant.joint_names), float(plant.sample_period),
                            plant.reference.position,
                            store.memory(state.memory_for.get(k, state.memory_in_force)), k,
                            reference_velocity=plant.reference.velocity)


def reordered(trial: TrialData, joints) -> TrialData:
    """``trial`` with its joints in the order ``joints`` (the same set): bags are matched by
    name."""
    if trial.joint_names == tuple(joints):
        return trial
    columns = [trial.joint_names.index(joint) for joint in joints]
    series = {field.name: getattr(trial, field.name) for field in dataclasses.fields(trial)}
    for name, value in series.items():
        if isinstance(value, np.ndarray) and value.ndim == 2:
            series[name] = value[:, columns]
    series["joint_names"] = tuple(joints)
    return TrialData(**series)


def played_memory(trial: TrialData, played, joints) -> Memory:
    """What ``trial`` played, in the order ``joints`` (the recorded feedforward if the bag has no
    memory message: a user's own recording)."""
    joints = tuple(joints)
    if (played is not None and set(played.joint_names) == set(joints)
            and played.n_samples == trial.n_samples):
        columns = [played.joint_names.index(joint) for joint in joints]
        return dataclasses.replace(played, joint_names=joints, values=played.values[:, columns])
    return Memory(joints, trial.sample_period, trial.feedforward, trial_index=0,
                  injection=trial.injection)


def with_applied_values(played: Memory, trial: TrialData) -> Memory:
    """``played`` (in the trial's joint order) holding what the trial applied, its recorded
    feedforward: the memory plus an identification excitation. Its trial index, injection and
    provenance stay the memory's."""
    return dataclasses.replace(played, values=np.array(trial.feedforward, dtype=float))


def confine(bag_path, trial_directory) -> pathlib.Path:
    """``bag_path`` resolved (symlinks followed), refused unless it lies inside
    ``trial_directory``. A relative path is taken relative to the trial directory."""
    root = pathlib.Path(trial_directory).resolve()
    given = pathlib.Path(bag_path)
    candidate = given if given.is_absolute() else root / given
    resolved = candidate.resolve()
    if resolved != root and root not in resolved.parents:
        how = ("'..' leads out of it" if ".." in given.parts else
               "a symlink leads out of it" if resolved != candidate.absolute() else
               "it is elsewhere")
        raise BagRefused(f"bag path {str(bag_path)!r} resolves to {resolved}, "
                         f"outside the trial directory {root} ({how}): refused")
    return resolved
