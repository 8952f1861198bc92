"""Where a trial's bag goes, its writing, and the TrialFinished that announces it. No rclpy
here."""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
from typing import List, Optional

from ilc_core.trial_bag import OUTCOME_COMPLETE, TrialRecording, bag_name, write_trial_bag
from ilc_formats.joint_state_cdr import CdrFormatError, JointStateLayout

from .feedforward import PLAYED


def bag_path(directory, trial_index: int, outcome: str) -> pathlib.Path:
    """``<directory>/trial_<k>`` (``trial_<k>_aborted`` for an aborted trial), absolute. An
    existing one (from an earlier run into the same directory) is never overwritten: the first free
    of ``trial_<k>.1``, ``.2``, ... is used instead."""
    base = pathlib.Path(directory).resolve() / bag_name(trial_index, outcome)
    path, copy = base, 1
    while path.exists():
        path, copy = base.with_name(f"{base.name}.{copy}"), copy + 1
    return path


class BagNotWritten(Exception):
    """A trial's bag could not be written (``cause``); the message is the announcement's abort
    reason."""

    def __init__(self, path: pathlib.Path, cause: BaseException):
        what = (cause.strerror if isinstance(cause, OSError) and cause.strerror
                else f"{type(cause).__name__}: {cause}")
        super().__init__(f"the trial's bag could not be written ({path}: {what})")
        self.path, self.cause = path, cause

    @property
    def is_a_bug(self) -> bool:
        """Not the machine's refusal (a full disk, a read-only file system, no permission):
        ours."""
        return not isinstance(self.cause, OSError)


def exact_states(raws: Optional[List[bytes]]) -> Optional[List[bytes]]:
    """The serialized JointStates ``raws`` without bytes past each message's end. rclpy's
    ``serialize_message`` of a JointState with an empty array (a joint_state_broadcaster's
    without velocities; the controller serializes the reset's state so) leaves 8 bytes of
    padding after it, which rosbags, reading the bag, refuses as a size mismatch. The layout is
    found again whenever the length, the frame_id, the names or the counts differ from the
    message before (a trial's states share one); bytes that are no JointState are left as they
    are (the reader says what is wrong with them)."""
    if raws is None:
        return None
    exact: List[bytes] = []
    length, end, key, slices = -1, 0, None, ()
    for raw in raws:
        if len(raw) != length or [raw[cut] for cut in slices] != key:
            try:
                layout = JointStateLayout(raw)
            except CdrFormatError:
                length = -1
                exact.append(raw)
                continue
            # frame_id, the names and the position count; the velocity and effort counts
            slices = (slice(12, layout.arrays[0][0]),
                      *(slice(offset, offset + 4) for offset in layout.count_offsets[1:]))
            length, end, key = len(raw), layout.end, [raw[cut] for cut in slices]
        exact.append(raw if end >= length else raw[:end])
    return exact


def write_bag(directory, recording: TrialRecording, storage: str,
              compression: str = "none") -> pathlib.Path:
    """Write ``recording`` as its trial's new bag in ``directory`` (created if missing) at
    ``bag_path``; returns the path. A write that fails raises BagNotWritten, after removing what it
    wrote (best effort): no half bag is left for a reader, and the space it took is free again."""
    path = bag_path(directory, recording.trial_index, recording.outcome)
    recording = dataclasses.replace(recording,
                                    joint_states_raw=exact_states(recording.joint_states_raw))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_trial_bag(path, recording, storage, compression=compression)
    except Exception as error:
        shutil.rmtree(path, ignore_errors=True)
        raise BagNotWritten(path, error) from error
    return path


def finished_message(message_class, duration_message, recording: TrialRecording,
                     path: pathlib.Path, stamp):
    """The ilc_msgs/TrialFinished of ``recording`` (``message_class``), bag ``path``, header
    ``stamp``."""
    message = message_class(
        trial_index=int(recording.trial_index), bag_path=str(path),
        joint_names=list(recording.joint_names),
        outcome=(message_class.OUTCOME_COMPLETE if recording.outcome == OUTCOME_COMPLETE
                 else message_class.OUTCOME_ABORTED), abort_reason=recording.abort_reason,
        memory_trial_index=(recording.memory.trial_index if recording.memory_status == PLAYED
                            else 0),
        duration=duration_message(recording.n_recorded * recording.sample_period))
    message.header.stamp = stamp
    return message
