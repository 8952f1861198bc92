"""Where a trial's bag goes, and the TrialFinished that announces it. No rclpy here."""

from __future__ import annotations

import pathlib

from ilc_core.trial_bag import OUTCOME_COMPLETE, TrialRecording, bag_name

from .feedforward import PLAYED


def bag_path(directory, trial_index: int, outcome: str) -> pathlib.Path:
    """``<directory>/trial_<k>`` (``trial_<k>_aborted`` for an aborted trial), absolute. An existing
    one (from an earlier run into the same directory) is never overwritten: the first free of
    ``trial_<k>.1``, ``.2``, ... is used instead. The directory is created."""
    base = pathlib.Path(directory).resolve() / bag_name(trial_index, outcome)
    path, copy = base, 1
    while path.exists():
        path, copy = base.with_name(f"{base.name}.{copy}"), copy + 1
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def finished_message(message_class, duration_message, recording: TrialRecording, path: pathlib.Path, stamp):
    """The ilc_msgs/TrialFinished of ``recording`` (``message_class``), bag ``path``, header ``stamp``."""
    message = message_class(
        trial_index=int(recording.trial_index), bag_path=str(path), joint_names=list(recording.joint_names),
        outcome=(message_class.OUTCOME_COMPLETE if recording.outcome == OUTCOME_COMPLETE
                 else message_class.OUTCOME_ABORTED), abort_reason=recording.abort_reason,
        memory_trial_index=recording.memory.trial_index if recording.memory_status == PLAYED else 0,
        duration=duration_message(recording.n_recorded * recording.sample_period))
    message.header.stamp = stamp
    return message
