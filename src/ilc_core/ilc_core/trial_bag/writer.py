"""Write one trial as a rosbag2 bag (metadata v9, MCAP or sqlite3) with rosbags.

rosbags writes ``ros_distro: rosbags`` where rosbag2 writes the distribution (``jazzy``): in
metadata.yaml, in the sqlite3 ``schema`` and ``metadata`` tables, and in the MCAP file's
``rosbag2`` metadata record, which rosbag2's MCAP plugin reads its ``ROS_DISTRO`` key from (and
logs an error without it). :func:`write_trial_bag` sets all of them after rosbags has closed the
bag (:func:`set_ros_distro`).
"""

from __future__ import annotations

import dataclasses
import io
import json
import pathlib
import re
import sqlite3
import struct
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np
from rosbags.rosbag2 import Writer

from ilc_formats.joint_state_cdr import joint_state_table, serialize_joint_states
from ilc_core.memory_message import NANOSECONDS, build_memory_message
from ilc_core.trial import INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, Memory
from ilc_core.trial_bag.integrity import load_metadata, seal_bag, write_metadata
from ilc_core.trial_bag.mcap_bulk import shared_typestore
from ilc_core.trial_bag.mcap_bulk_writer import BulkWriter
from ilc_core.trial_bag.schema import (FEEDFORWARD_MEMORY, OUTCOME_COMPLETE, ROS_DISTRO, SCHEMA,
                                       STORAGES, TOPIC_QOS, TOPICS, TrialBagError)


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
    # (n_samples,) header stamps: the robot's time (simulation time)
    stamps_ns: np.ndarray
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
    # header stamp of memory_played: the controller's ROS clock when it published the memory live
    # (None: the trial's first sample stamp). Its log time in the bag is the first sample's stamp.
    memory_stamp_ns: Optional[int] = None
    # more messages to record as they were sent (e.g. the trajectory_msgs/JointTrajectory a trial
    # runner sent to a joint_trajectory_controller), each on a topic of its own
    extra_messages: Sequence["BagMessage"] = ()


@dataclasses.dataclass(frozen=True)
class BagMessage:
    """One serialized (CDR) message of type ``msgtype`` on ``topic``, logged at ``log_ns``.
    ``feedback_effort`` / ``command`` of a TrialRecording may be None when the runner does not
    know them (a joint_trajectory_controller's effort): their topics then carry empty efforts,
    which the reader skips."""

    topic: str
    msgtype: str
    log_ns: int
    data: bytes


def memory_message(store, memory: Memory, stamp_ns: int = 0):
    """A Memory as the rosbags FeedforwardMemory object (packed as the nodes pack it)."""
    return build_memory_message(memory, store.types, divmod(int(stamp_ns), NANOSECONDS))


def custom_data(recording: TrialRecording) -> Dict[str, str]:
    data = {"ilc.schema": SCHEMA, "ilc.trial_index": str(int(recording.trial_index)),
            "ilc.outcome": recording.outcome, "ilc.abort_reason": recording.abort_reason,
            "ilc.joint_names": json.dumps(list(recording.joint_names)),
            "ilc.actuated_joint_names": json.dumps(list(recording.actuated_joint_names)),
            "ilc.sample_period": repr(float(recording.sample_period)),
            "ilc.n_samples": str(int(recording.n_samples)),
            "ilc.n_recorded": str(int(recording.n_recorded)),
            "ilc.injection": recording.injection, "ilc.memory_status": recording.memory_status,
            "ilc.memory_trial_index": str(int(recording.memory.trial_index)
                                          if recording.memory_status == "played" else 0),
            "ilc.memory_reason": recording.memory_reason, "ilc.time_source": "simulation"}
    data.update({str(key): str(value) for key, value in recording.extra_custom_data.items()})
    return data


def write_trial_bag(path, recording: TrialRecording, storage: str = "mcap",
                    topics: Mapping[str, str] = None, store=None,
                    compression: str = "none", bulk: bool = True) -> pathlib.Path:
    """Write ``recording`` as a new rosbag2 directory at ``path``; returns the path.
    ``compression`` ``zstd``: the data file compressed as rosbag2's file compression does
    (``<name>.mcap.zstd``). ``bulk``: the per-sample messages laid out with numpy
    (``mcap_bulk_writer``, the same bytes); False: rosbags' Writer message by message."""
    if storage not in STORAGES:
        raise TrialBagError(f"bag storage must be one of {sorted(STORAGES)}, got {storage!r}")
    if compression not in COMPRESSIONS:
        raise TrialBagError(f"bag compression must be one of {list(COMPRESSIONS)}, got "
                            f"{compression!r}")
    store = store or shared_typestore()
    names = dict({role: topic for role, (topic, _) in TOPICS.items()}, **dict(topics or {}))
    path = pathlib.Path(path)
    n = int(recording.n_recorded)
    stamps = np.asarray(recording.stamps_ns, dtype=np.int64)[:n]

    def rows(values):  # None: a field the runner does not know, written empty
        return None if values is None else np.asarray(values, dtype=float)[:n]

    reference, reference_velocity = (rows(recording.reference_position),
                                     rows(recording.reference_velocity))
    position, velocity, feedforward = (rows(recording.position), rows(recording.velocity),
                                       rows(recording.feedforward))
    joints = recording.joint_names
    position_injection = recording.injection == INJECTION_POSITION_REFERENCE
    # the bulk writer takes each topic as one table (joint_state_table: the same bytes)
    serialize = joint_state_table if bulk else serialize_joint_states
    # A trial aborted before its first sample (a reset or a learner that did not answer) has none.
    streams = {role: [] for role in ("joint_states", "reference", "feedback_effort",
                                     "applied_feedforward", "tracking_error",
                                     "effort_commands")} if n == 0 else {
        "joint_states": (recording.joint_states_raw[:n] if recording.joint_states_raw is not None
                         else serialize(joints, stamps, position, velocity)),
        "reference": serialize(joints, stamps, reference, reference_velocity),
        "feedback_effort": serialize(joints, stamps, effort=rows(recording.feedback_effort)),
        "applied_feedforward": serialize(
            joints, stamps, position=feedforward if position_injection else None,
            effort=None if position_injection else feedforward),
        "tracking_error": serialize(joints, stamps, reference - position,
                                    reference_velocity - velocity),
        "effort_commands": serialize(recording.actuated_joint_names, stamps,
                                     effort=rows(recording.command)),
    }
    with (BulkWriter if bulk else Writer)(path, version=9,
                                          storage_plugin=STORAGES[storage]) as writer:
        for key, value in custom_data(recording).items():
            writer.set_custom_data(key, value)
        connection = {role: writer.add_connection(names[role], kind, typestore=store,
                                                  offered_qos_profiles=[TOPIC_QOS[role]])
                      for role, (_, kind) in TOPICS.items() if role != "trial_finished"}
        start = int(stamps[0]) if n else 0
        memory_stamp = (start if recording.memory_stamp_ns is None
                        else int(recording.memory_stamp_ns))
        writer.write(connection["memory_played"], start, bytes(store.serialize_cdr(
            memory_message(store, recording.memory, memory_stamp), FEEDFORWARD_MEMORY)))
        order = [(connection[role], messages) for role, messages in streams.items()]
        if bulk:
            writer.write_rows([target for target, _ in order], stamps,
                              [messages for _, messages in order])
        else:
            for i, stamp in enumerate(stamps.tolist()):
                for target, messages in order:
                    writer.write(target, stamp, messages[i])
        extra = {}
        for message in recording.extra_messages:
            if message.topic not in extra:
                extra[message.topic] = writer.add_connection(
                    message.topic, message.msgtype, typestore=store,
                    offered_qos_profiles=[TOPIC_QOS["effort_commands"]])
            writer.write(extra[message.topic], int(message.log_ns), bytes(message.data))
    set_ros_distro(path, storage)
    if compression == "zstd":
        compress_data_files(path)
    seal_bag(path)  # last: the digest covers every byte written before it
    return path


COMPRESSIONS = ("none", "zstd")


def compress_data_files(path) -> None:
    """rosbag2's file compression of a closed bag: each data file replaced by ``<file>.zstd`` (one
    zstd frame of it), and metadata.yaml saying so (compression_mode file, compression_format
    zstd), which rosbag2 and rosbags decompress on reading. Done after ``set_ros_distro``, which
    edits the uncompressed file; the serialized copy of the metadata inside the file keeps saying
    uncompressed, as rosbag2's own file compression leaves it."""
    import zstandard
    bag = pathlib.Path(path)
    information = load_metadata(bag)
    compressed = []
    for name in information["relative_file_paths"]:
        source = bag / name
        target = source.with_name(source.name + ".zstd")
        with open(source, "rb") as data, open(target, "wb") as out:
            zstandard.ZstdCompressor(level=3).copy_stream(data, out)
        source.unlink()
        compressed.append(target.name)
    information["relative_file_paths"] = compressed
    for entry, name in zip(information.get("files") or [], compressed):
        entry["path"] = name
    information["compression_mode"], information["compression_format"] = "file", "zstd"
    write_metadata(bag, information)


# ------------------------------------------------------------------------------ ros_distro
_DISTRO_LINE = re.compile(r"^(\s*ros_distro: )rosbags$", re.M)


def _distro_text(text: str, distro: str) -> str:
    return _DISTRO_LINE.sub(lambda match: match.group(1) + distro, text, count=1)


def set_ros_distro(path, storage: str, distro: str = ROS_DISTRO) -> None:
    """Write ``distro`` where rosbags wrote ``rosbags`` in the closed bag at ``path``."""
    path = pathlib.Path(path)
    metadata = path / "metadata.yaml"
    metadata.write_text(_distro_text(metadata.read_text(encoding="utf-8"), distro),
                        encoding="utf-8")
    if storage == "sqlite3":
        with sqlite3.connect(path / f"{path.name}.db3") as database:
            database.execute("UPDATE schema SET ros_distro = ?", (distro,))
            for row_id, text in database.execute("SELECT id, metadata FROM metadata").fetchall():
                database.execute("UPDATE metadata SET metadata = ? WHERE id = ?",
                                 (_distro_text(text, distro), row_id))
        return
    _set_mcap_distro(path / f"{path.name}.mcap", distro)


_U64, _U32, _OPCODE = struct.Struct("<Q"), struct.Struct("<I"), struct.Struct("<BQ")
_MAGIC = b"\x89MCAP0\r\n"
_FOOTER, _METADATA, _METADATA_INDEX, _SUMMARY_OFFSET = 0x02, 0x0C, 0x0D, 0x0E


def _string(data: bytes, offset: int):
    (length,) = _U32.unpack_from(data, offset)
    return data[offset + 4:offset + 4 + length].decode(), offset + 4 + length


def _pack_string(text: str) -> bytes:
    raw = text.encode()
    return _U32.pack(len(raw)) + raw


def _records(data: bytes):
    """(opcode, body) of the MCAP records in ``data``."""
    offset = 0
    while offset < len(data):
        opcode, length = _OPCODE.unpack_from(data, offset)
        yield opcode, data[offset + 9:offset + 9 + length]
        offset += 9 + length


def _record(opcode: int, body: bytes) -> bytes:
    return _OPCODE.pack(opcode, len(body)) + body


def _set_mcap_distro(file: pathlib.Path, distro: str) -> None:
    """Rewrite the 'rosbag2' metadata record as rosbag2 writes it (a ROS_DISTRO key, and the
    serialized metadata saying ``distro``), and shift what follows it (the summary, written after
    the record by rosbags) by the change in length."""
    with open(file, "r+b") as stream:
        size = stream.seek(0, io.SEEK_END)
        footer_at = size - len(_MAGIC) - 9 - 20
        stream.seek(footer_at)
        footer = stream.read(9 + 20)
        if footer[0] != _FOOTER or stream.read() != _MAGIC:
            raise TrialBagError(f"{file}: not an MCAP file with a footer")
        summary_start = _U64.unpack_from(footer, 9)[0]
        stream.seek(summary_start)
        located = None
        for opcode, body in _records(stream.read(footer_at - summary_start)):
            if opcode == _METADATA_INDEX and _string(body, 16)[0] == "rosbag2":
                located = _U64.unpack_from(body, 0)[0], _U64.unpack_from(body, 8)[0]
                break
        if located is None:
            raise TrialBagError(f"{file}: no rosbag2 metadata record")
        start, length = located
        stream.seek(start)
        old = stream.read(length)
        body = old[9:]
        name, offset = _string(body, 0)
        (map_length,) = _U32.unpack_from(body, offset)
        entries, cursor, end = {}, offset + 4, offset + 4 + map_length
        while cursor < end:
            key, cursor = _string(body, cursor)
            entries[key], cursor = _string(body, cursor)
        if "serialized_metadata" in entries:
            entries["serialized_metadata"] = _distro_text(entries["serialized_metadata"], distro)
        entries["ROS_DISTRO"] = distro
        pairs = b"".join(_pack_string(key) + _pack_string(value) for key, value in entries.items())
        new = _record(_METADATA, _pack_string(name) + _U32.pack(len(pairs)) + pairs)
        shift = len(new) - len(old)
        rest = []
        for opcode, body in _records(stream.read(size - len(_MAGIC) - start - length)):
            if opcode == _METADATA_INDEX and _U64.unpack_from(body, 0)[0] == start:
                body = _U64.pack(start) + _U64.pack(len(new)) + body[16:]
            elif opcode == _SUMMARY_OFFSET:
                group_start = _U64.unpack_from(body, 1)[0]
                body = body[:1] + _U64.pack(group_start + shift if group_start > start
                                            else group_start) + body[9:]
            elif opcode == _FOOTER:
                first, offsets = _U64.unpack_from(body, 0)[0], _U64.unpack_from(body, 8)[0]
                body = (_U64.pack(first + shift if first else 0)
                        + _U64.pack(offsets + shift if offsets else 0) + body[16:])
            rest.append(_record(opcode, body))
        stream.seek(start)
        stream.write(new + b"".join(rest) + _MAGIC)
        stream.truncate()


# --------------------------------------------------------------------------------------- reading
