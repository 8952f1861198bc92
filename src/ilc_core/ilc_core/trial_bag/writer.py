"""Write one trial as a rosbag2 bag (metadata v9, MCAP or sqlite3) with rosbags."""

from __future__ import annotations

import dataclasses
import json
import pathlib
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np
from rosbags.rosbag2 import Writer

from ilc_formats.joint_state_cdr import serialize_joint_states
from ilc_core.memory_message import NANOSECONDS, build_memory_message
from ilc_core.trial import INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, Memory
from ilc_core.trial_bag.schema import (FEEDFORWARD_MEMORY, LATCHED_QOS, OUTCOME_COMPLETE, SCHEMA,
                                          STORAGES, STREAM_QOS, TOPICS, TrialBagError, typestore)


@dataclasses.dataclass
class TrialRecording:
    """What one trial produced, sample n in row n; rows beyond ``n_recorded`` are ignored.

    ``joint_states_raw`` holds the serialized states as received (any joints); without it the
    tracked joints' ``position``/``velocity`` are written instead.
    """

    trial_index: int
    joint_names: Sequence[str]
    actuated_joint_names: Sequence[str]
    sample_period: float
    n_samples: int                       # planned: the reference's length
    stamps_ns: np.ndarray                # (n_samples,) header stamps, simulation time
    reference_position: np.ndarray
    reference_velocity: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    feedback_effort: np.ndarray
    feedforward: np.ndarray
    command: np.ndarray
    memory: Memory
    injection: str = INJECTION_EFFORT
    n_recorded: int = 0
    joint_states_raw: Optional[List[bytes]] = None
    outcome: str = OUTCOME_COMPLETE
    abort_reason: str = ""
    memory_status: str = "played"        # played | none | refused
    memory_reason: str = ""
    extra_custom_data: Mapping[str, str] = dataclasses.field(default_factory=dict)


def memory_message(store, memory: Memory, stamp_ns: int = 0):
    """A Memory as the rosbags FeedforwardMemory object (packed as the nodes pack it)."""
    return build_memory_message(memory, store.types, divmod(int(stamp_ns), NANOSECONDS))


def custom_data(recording: TrialRecording) -> Dict[str, str]:
    data = {"ilc.schema": SCHEMA, "ilc.trial_index": str(int(recording.trial_index)),
            "ilc.outcome": recording.outcome, "ilc.abort_reason": recording.abort_reason,
            "ilc.joint_names": json.dumps(list(recording.joint_names)),
            "ilc.actuated_joint_names": json.dumps(list(recording.actuated_joint_names)),
            "ilc.sample_period": repr(float(recording.sample_period)),
            "ilc.n_samples": str(int(recording.n_samples)), "ilc.n_recorded": str(int(recording.n_recorded)),
            "ilc.injection": recording.injection, "ilc.memory_status": recording.memory_status,
            "ilc.memory_trial_index": str(int(recording.memory.trial_index) if recording.memory_status == "played"
                                          else 0),
            "ilc.memory_reason": recording.memory_reason, "ilc.time_source": "simulation"}
    data.update({str(key): str(value) for key, value in recording.extra_custom_data.items()})
    return data


def write_trial_bag(path, recording: TrialRecording, storage: str = "mcap", topics: Mapping[str, str] = None,
                    store=None) -> pathlib.Path:
    """Write ``recording`` as a new rosbag2 directory at ``path``; returns the path."""
    if storage not in STORAGES:
        raise TrialBagError(f"bag storage must be one of {sorted(STORAGES)}, got {storage!r}")
    store = store or typestore()
    names = dict({role: topic for role, (topic, _) in TOPICS.items()}, **dict(topics or {}))
    path = pathlib.Path(path)
    n = int(recording.n_recorded)
    stamps = np.asarray(recording.stamps_ns, dtype=np.int64)[:n]
    rows = lambda values: np.asarray(values, dtype=float)[:n]  # noqa: E731
    reference, reference_velocity = rows(recording.reference_position), rows(recording.reference_velocity)
    position, velocity, feedforward = rows(recording.position), rows(recording.velocity), rows(recording.feedforward)
    joints = recording.joint_names
    position_injection = recording.injection == INJECTION_POSITION_REFERENCE
    streams = {
        "joint_states": (recording.joint_states_raw[:n] if recording.joint_states_raw is not None
                         else serialize_joint_states(joints, stamps, position, velocity)),
        "reference": serialize_joint_states(joints, stamps, reference, reference_velocity),
        "feedback_effort": serialize_joint_states(joints, stamps, effort=rows(recording.feedback_effort)),
        "applied_feedforward": serialize_joint_states(joints, stamps, position=feedforward if position_injection else None,
                                                effort=None if position_injection else feedforward),
        "tracking_error": serialize_joint_states(joints, stamps, reference - position, reference_velocity - velocity),
        "effort_commands": serialize_joint_states(recording.actuated_joint_names, stamps, effort=rows(recording.command)),
    }
    with Writer(path, version=9, storage_plugin=STORAGES[storage]) as writer:
        for key, value in custom_data(recording).items():
            writer.set_custom_data(key, value)
        connection = {role: writer.add_connection(names[role], kind, typestore=store,
                                                  offered_qos_profiles=[LATCHED_QOS if role == "memory_played"
                                                                        else STREAM_QOS])
                      for role, (_, kind) in TOPICS.items() if role != "trial_finished"}
        start = int(stamps[0]) if n else 0
        writer.write(connection["memory_played"], start,
                     bytes(store.serialize_cdr(memory_message(store, recording.memory, start), FEEDFORWARD_MEMORY)))
        order = [(connection[role], messages) for role, messages in streams.items()]
        for i, stamp in enumerate(stamps.tolist()):
            for target, messages in order:
                writer.write(target, stamp, messages[i])
    return path


# --------------------------------------------------------------------------------------- reading
