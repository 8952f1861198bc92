"""Shared by the learning tests: a short 1989 scenario, trials simulated on its numpy plant, and
those trials written as the controller writes its trial bags."""

from __future__ import annotations

import os
import pathlib

from ilc_core.scenario import load_scenario
from ilc_core.simulation import simulate_trial
from ilc_core.trial_bag import write_trial_bag
from ilc_core.trial_bag.from_trial import recording_from_trial

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
SCENARIO_1989 = PARAMS / "deluca_paesano_ulivi_1989.yaml"
# The Table 1 loops on a 0.4 s quintic (1001 samples) instead of the 9 s Fig. 5 trial.
SHORT = ["reference.type=quintic", "reference.unit=deg", "reference.start=[-10.0, -10.0]",
         "reference.final=[10.0, 5.0]", "reference.move_time=0.3", "reference.duration=0.4"]


def short_1989(*overrides, files=()):
    return load_scenario([SCENARIO_1989, *files], [*SHORT, *overrides])


def simulated(scenario, memory, trial_index):
    plant = scenario.plant
    return simulate_trial(plant.loop, plant.reference, memory, seed=scenario.seed + trial_index,
                          trial_index=trial_index)


def recording_of(trial, memory, outcome="complete", n_recorded=None, abort_reason=""):
    """The TrialRecording the controller would write for ``trial`` played with ``memory``."""
    return recording_from_trial(trial, memory, outcome, n_recorded, abort_reason)


def write_bag(directory, trial, memory, **options):
    name = f"trial_{trial.trial_index:04d}" + ("_aborted" if options.get("outcome") == "aborted"
                                               else "")
    return write_trial_bag(pathlib.Path(directory) / name, recording_of(trial, memory, **options))


def environment_importing(*directories) -> dict:
    """This process's environment with ``directories`` first on PYTHONPATH (before the inherited
    one): a child Python that imports the sources and the test helpers by plain ``import``."""
    inherited = os.environ.get("PYTHONPATH")
    entries = [str(directory) for directory in directories] + ([inherited] if inherited else [])
    return {**os.environ, "PYTHONPATH": os.pathsep.join(entries)}
