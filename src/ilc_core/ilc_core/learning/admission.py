"""What a trial bag must be before the learner reads it, and how it is matched to the scenario:
its path inside the trial directory (symlinks followed), its joints by name, the scenario it
belongs to (``ScenarioIdentity``)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pathlib

import numpy as np

from ilc_core.learning.records import ScenarioIdentity
from ilc_core.trial import ILCInputError, TrialData
from ilc_formats.parameter_files import Parameters


class BagRefused(ILCInputError):
    """A bag path or a bag the learner will not learn from; the message says why."""


def identity_of(scenario) -> ScenarioIdentity:
    plant = scenario.plant
    return ScenarioIdentity(tuple(plant.joint_names), float(plant.sample_period), int(plant.reference.n_samples),
                            plant.loop.injection, ScenarioIdentity.digest(plant.reference.position), scenario.law.name)


def parameters_digest(parameters: Parameters) -> str:
    text = json.dumps(parameters.as_dict(), sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def reordered(trial: TrialData, joints) -> TrialData:
    """``trial`` with its joints in the order ``joints`` (the same set): bags are matched by name."""
    if trial.joint_names == tuple(joints):
        return trial
    columns = [trial.joint_names.index(joint) for joint in joints]
    series = {field.name: getattr(trial, field.name) for field in dataclasses.fields(trial)}
    for name, value in series.items():
        if isinstance(value, np.ndarray) and value.ndim == 2:
            series[name] = value[:, columns]
    series["joint_names"] = tuple(joints)
    return TrialData(**series)


def confine(bag_path, trial_directory) -> pathlib.Path:
    """``bag_path`` resolved (symlinks followed), refused unless it lies inside ``trial_directory``.
    A relative path is taken relative to the trial directory."""
    root = pathlib.Path(trial_directory).resolve()
    given = pathlib.Path(bag_path)
    candidate = given if given.is_absolute() else root / given
    resolved = candidate.resolve()
    if resolved != root and root not in resolved.parents:
        how = ("'..' leads out of it" if ".." in given.parts else
               "a symlink leads out of it" if resolved != candidate.absolute() else "it is elsewhere")
        raise BagRefused(f"bag path {str(bag_path)!r} resolves to {resolved}, outside the trial directory {root} "
                         f"({how}): refused")
    return resolved
