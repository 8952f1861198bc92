"""A TrialData (e.g. simulated on a scenario's numpy plant) as the controller records a trial, so
that it can be written as a trial bag: for tests, demonstrations, and learning offline from
simulated trials exactly as from recorded ones."""

from __future__ import annotations

import numpy as np

from ilc_core.trial import Memory, TrialData
from ilc_core.trial_bag.writer import TrialRecording


def recording_from_trial(trial: TrialData, memory: Memory, outcome: str = "complete",
                         n_recorded=None, abort_reason: str = "") -> TrialRecording:
    """The recording of ``trial`` played with ``memory``; series the trial lacks are written as
    zeros (velocities, u') and the command as the applied feedforward."""
    stamps = np.round(np.arange(trial.n_samples) * trial.sample_period * 1e9).astype(np.int64)
    zeros = np.zeros_like(trial.position)

    def given(series):
        return series if series is not None else zeros
    return TrialRecording(
        trial.trial_index, trial.joint_names, trial.joint_names, trial.sample_period,
        trial.n_samples, stamps, trial.reference, given(trial.reference_velocity), trial.position,
        given(trial.velocity), given(trial.feedback_effort), trial.feedforward,
        trial.command if trial.command is not None else trial.feedforward, memory, trial.injection,
        trial.n_samples if n_recorded is None else n_recorded, outcome=outcome,
        abort_reason=abort_reason)
