"""Read trial bags (ours or a user's own recording of the same topics) into TrialData."""

from __future__ import annotations

import dataclasses
import json
import math
import pathlib
from typing import Dict, List, Mapping, Optional, Sequence

import numpy as np
import yaml
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader

from ilc_formats.joint_state_cdr import CdrFormatError, JointStateLayout
from ilc_core.memory_message import memory_from_message
from ilc_core.trial import (INJECTION_EFFORT, INJECTION_POSITION_REFERENCE, ILCInputError, Memory,
                            TrialData)
from ilc_core import trajectories
from ilc_core.trial_bag.controller_state import (CONTROLLER_STATE, PlayedTrajectory,
                                                 controller_state_topic, read_controller_state)
from ilc_core.trial_bag.integrity import BagIntegrity, Integrity, load_metadata, verify_bag
from ilc_core.trial_bag.mcap_bulk import BulkMcapReader
from ilc_core.trial_bag.schema import (JOINT_STATE, JOINT_TRAJECTORY, OUTCOME_ABORTED,
                                       OUTCOME_COMPLETE, TOPICS, TrialBagError, typestore)


@dataclasses.dataclass
class TrialRecord:
    """A trial read from a bag: the TrialData a law learns from, and what else the bag says."""

    trial: TrialData
    outcome: str
    abort_reason: str
    memory: Optional[Memory]
    custom_data: Dict[str, str]
    bag_path: pathlib.Path
    n_samples_planned: Optional[int]
    notes: List[str]
    integrity: BagIntegrity = BagIntegrity(Integrity.UNVERIFIED, "not checked")


@dataclasses.dataclass
class _Message:
    log_ns: int
    message: object


class _JointStateBlock:
    """JointStates of one topic that share names and array sizes: stamps and values as arrays."""

    def __init__(self, names, log_ns, stamp_ns, arrays):
        self.names, self.log_ns, self.stamp_ns = (list(names), np.asarray(log_ns),
                                                  np.asarray(stamp_ns))
        self.arrays = arrays  # field -> (rows, count)


_PADDING_BYTES = 8


def _joint_state_layout(raw: bytes):
    """(names, [(offset, count) of position, velocity, effort], end of the fixed part) of a
    little-endian serialized JointState, or None for anything else (then rosbags decodes it).
    Up to 8 bytes past the message's end are padding, not a mismatch: Fast-CDR (rclpy's, a C++
    publisher's) pads a JointState with an empty array that way, and rosbags refuses it."""
    try:
        layout = JointStateLayout(raw)
        if layout.endian != "<" or not 0 <= len(raw) - layout.end <= _PADDING_BYTES:
            return None
        return layout.names(raw), layout.arrays, layout.arrays[0][0]
    except CdrFormatError:
        return None


_FIELDS = ("position", "velocity", "effort")


def _joint_state_blocks(reader, connection_raws) -> List[_JointStateBlock]:
    """Decode many JointStates fast: messages of equal length and equal names are sliced as one
    table."""
    lengths = {len(raw) for _, raw in connection_raws}
    if len(lengths) == 1:  # the usual case, one topic of one robot: no regrouping
        by_length: Dict[int, list] = {lengths.pop(): connection_raws}
    else:
        by_length = {}
        for log_ns, raw in connection_raws:
            by_length.setdefault(len(raw), []).append((log_ns, raw))
    blocks = []
    for length, items in by_length.items():
        table = np.frombuffer(b"".join(raw for _, raw in items),
                              dtype=np.uint8).reshape(len(items), length)
        blocks += _table_blocks(reader, np.array([log for log, _ in items], dtype=np.int64),
                                table)
    return blocks


def _table_blocks(reader, logs: np.ndarray, table: np.ndarray) -> List[_JointStateBlock]:
    """The blocks of equal-length JointStates, one per row of ``table`` (logged at ``logs``)."""
    blocks = []
    layout = _joint_state_layout(table[0].tobytes())
    same = np.zeros(len(table), dtype=bool)
    if layout is not None:
        names, arrays, fixed_end = layout
        same = np.all(table[:, 12:fixed_end] == table[0, 12:fixed_end], axis=1)
        rows = table[same]
        stamps = (rows[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64) * 1_000_000_000
                  + rows[:, 8:12].copy().view("<u4")[:, 0])
        values = {field: rows[:, offset:offset + 8 * count].copy().view("<f8")
                  .reshape(len(rows), count)
                  for field, (offset, count) in zip(_FIELDS, arrays)}
        blocks.append(_JointStateBlock(names, logs[same], stamps, values))
    for index in np.flatnonzero(~same):  # odd ones out: decoded one by one
        message = reader.deserialize(table[index].tobytes(), JOINT_STATE)
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        blocks.append(_JointStateBlock(message.name, [logs[index]], [stamp], {
            field: np.asarray(getattr(message, field), dtype=float).reshape(1, -1)
            for field in _FIELDS}))
    return blocks


def _find_topics(reader, bag: pathlib.Path, overrides: Mapping[str, str]) -> Dict[str, list]:
    """role -> connections. A role is matched by its topic's last name component, or by
    ``overrides``."""
    found: Dict[str, list] = {}
    for role, (_, kind) in TOPICS.items():
        if role in overrides:
            candidates = [c for c in reader.connections if c.topic == overrides[role]]
        else:
            candidates = [c for c in reader.connections
                          if c.topic.rstrip("/").rsplit("/", 1)[-1] == role]
        wrong_type = [c for c in candidates if c.msgtype != kind]
        if wrong_type:
            raise TrialBagError(f"{bag}: topic {wrong_type[0].topic} is {wrong_type[0].msgtype}, "
                                f"expected {kind}")
        if len({c.topic for c in candidates}) > 1:
            raise TrialBagError(f"{bag}: several topics could be the {role} "
                                f"({sorted({c.topic for c in candidates})}); name one with "
                                f"topics={{'{role}': ...}}")
        if candidates:
            found[role] = candidates
    for role in ("reference", "joint_states", "applied_feedforward"):
        if role not in found:
            wanted = overrides.get(role, f"a topic named .../{role}")
            raise TrialBagError(f"{bag}: no {role} topic ({wanted}, {TOPICS[role][1]}) and no "
                                f"ros2_control controller_state ({CONTROLLER_STATE}); topics "
                                f"are {sorted({c.topic for c in reader.connections})}")
    return found


class _Decoder:
    """A rosbag2 Reader with ``deserialize`` by our type store (the interface AnyReader offers)."""

    def __init__(self, reader, store):
        self._reader, self._store = reader, store

    @property
    def connections(self):
        return self._reader.connections

    def messages(self, connections):
        return self._reader.messages(connections=connections)

    def deserialize(self, raw, msgtype):
        return self._store.deserialize_cdr(raw, msgtype)


# Recorded for people (plots, ros2 bag play) but derived: reference - position. Not read back.
_NOT_READ = ("tracking_error",)


def _read_messages(reader, found) -> Dict[str, list]:
    """role -> JointState blocks, or -> [_Message] for the other types."""
    found = {role: connections for role, connections in found.items() if role not in _NOT_READ}
    # our own bags (mcap_bulk): each JointState topic as one table, no message by message
    tables = {role: reader.table(connections) for role, connections in found.items()
              if isinstance(reader, BulkMcapReader) and TOPICS[role][1] == JOINT_STATE}
    tables = {role: table for role, table in tables.items() if table is not None}
    by_id = {c.id: role for role, connections in found.items() for c in connections}
    raws: Dict[str, list] = {role: [] for role in found if role not in tables}
    wanted = [c for role in raws for c in found[role]]
    for connection, log_ns, raw in reader.messages(connections=wanted):
        raws[by_id[connection.id]].append((log_ns, raw))
    return {role: (_table_blocks(reader, tables[role].logs, tables[role].table)
                   if role in tables else
                   _joint_state_blocks(reader, raws[role]) if TOPICS[role][1] == JOINT_STATE else
                   [_Message(log, reader.deserialize(raw, TOPICS[role][1]))
                    for log, raw in raws[role]])
            for role in found}


def _segments(reference: List[_JointStateBlock], memories: List[_Message]):
    """(stamps, log times) of each trial in the reference stream: it restarts where the stamps go
    back or a memory_played arrived in between."""
    logs = np.concatenate([block.log_ns for block in reference])
    stamps = np.concatenate([block.stamp_ns for block in reference])
    order = np.argsort(logs, kind="stable")
    logs, stamps = logs[order], stamps[order]
    starts = set((np.flatnonzero(np.diff(stamps) <= 0) + 1).tolist())
    for memory in memories:
        index = int(np.searchsorted(logs, memory.log_ns, side="left"))
        if 0 < index < logs.size:
            starts.add(index)
    edges = [0, *sorted(starts), logs.size]
    return [(stamps[a:b], logs[a:b]) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def _sample_grid(bag, stamps: np.ndarray, given: Optional[float]):
    """(sample period in s, stamp of sample 0, sample count) of a trial's reference stamps."""
    from_metadata = given is not None
    if given is None:
        if stamps.size < 2:
            raise TrialBagError(f"{bag}: a trial of {stamps.size} sample(s) has no sample period")
        given = round(float(np.median(np.diff(stamps)))) * 1e-9
    if not (math.isfinite(given) and given > 0.0):
        raise TrialBagError(f"{bag}: the sample period is {given!r} s (from "
                            f"{'ilc.sample_period' if from_metadata else 'the reference stamps'}"
                            "): not a trial")
    period_ns = given * 1e9
    start = int(stamps[0])
    index = np.rint((stamps - start) / period_ns)
    off_grid = np.abs(stamps - start - index * period_ns) > max(2.0, 1e-6 * period_ns)
    if np.any(off_grid):
        bad = int(np.argmax(off_grid))
        raise TrialBagError(f"{bag}: reference stamp {stamps[bad] * 1e-9:.9f} s is not on the "
                            f"{given:g} s sample grid starting at {start * 1e-9:.9f} s")
    return given, start, int(index[-1]) + 1


def _check_in_order(bag, role: str, chosen_logs: np.ndarray) -> None:
    """The messages chosen for samples 0..n-1 of a topic must have been logged in that order (one
    publisher, one sample after the other): stamps that say otherwise mean a damaged or reordered
    recording, whose values would land on the wrong samples."""
    back = np.flatnonzero(np.diff(chosen_logs) < 0)
    if back.size:
        sample = int(back[0])
        raise TrialBagError(f"{bag}: {role} stamps go back in the recording (the message of "
                            f"sample {sample + 1} was logged before that of sample {sample}): the "
                            "recording is out of order or damaged")


def _series(bag, role: str, blocks, field: str, names: Sequence[str], grid, window, reference_logs,
            required: bool = True) -> Optional[np.ndarray]:
    """(n, joints) array of ``field`` by joint name; None when the role is optional and has no
    values.

    A message counts for sample n when its stamp is on the trial's grid and it was logged inside
    the trial's ``window``; of several (the state republished by the simulator, the next trial's
    reset state when stamps restart) the one logged closest to sample n's reference message wins.
    """
    period, start, n = grid
    period_ns = period * 1e9
    rows, samples, logs, distances = [], [], [], []
    for block in blocks:
        data = block.arrays[field]
        index = np.rint((block.stamp_ns - start) / period_ns)
        keep = ((block.log_ns > window[0]) & (block.log_ns < window[1])
                & (index >= 0) & (index < n)
                & (np.abs(block.stamp_ns - start - index * period_ns)
                   <= max(2.0, 1e-6 * period_ns)))
        if not keep.any() or data.shape[1] == 0:
            continue  # states of another trial, or a field this topic leaves empty
        if data.shape[1] != len(block.names):
            raise TrialBagError(f"{bag}: {role} has {len(block.names)} names but {data.shape[1]} "
                                f"{field} values")
        missing = [name for name in names if name not in block.names]
        if missing:
            if not required:
                return None
            raise TrialBagError(f"{bag}: {role} has no joint(s) {missing} (it names "
                                f"{block.names})")
        index = index[keep].astype(np.int64)
        rows.append(data[keep][:, [block.names.index(name) for name in names]])
        samples.append(index)
        logs.append(block.log_ns[keep])
        distances.append(np.abs(block.log_ns[keep] - reference_logs[index]))
    if not rows and not required:
        return None
    values = np.full((n, len(names)), np.nan)
    filled = np.zeros(n, dtype=bool)
    if rows:
        rows, samples, distances = (np.concatenate(rows), np.concatenate(samples),
                                    np.concatenate(distances))
        # assigned farthest first: the closest is written last
        order = np.argsort(-distances, kind="stable")
        values[samples[order]] = rows[order]
        filled[samples] = True
        chosen_logs = np.zeros(n, dtype=np.int64)
        chosen_logs[samples[order]] = np.concatenate(logs)[order]
        _check_in_order(bag, role, chosen_logs[filled])
    if not filled.all():
        gaps = np.flatnonzero(~filled)
        raise TrialBagError(f"{bag}: {role} {field} is missing {gaps.size} of {n} samples (first: "
                            f"sample {gaps[0]}, t = {gaps[0] * period:.6f} s after the trial "
                            "start)")
    if not np.all(np.isfinite(values)):
        bad = np.argwhere(~np.isfinite(values))[0]
        raise TrialBagError(f"{bag}: {role} {field} has a non-finite value at sample {bad[0]}, "
                            f"joint {names[bad[1]]}")
    return values


def _memory_from_message(message) -> Memory:
    try:
        return memory_from_message(message)
    except ILCInputError as error:
        raise TrialBagError(f"memory_played: {error}") from None


def read_trial_bags(path, joint_names: Optional[Sequence[str]] = None,
                    actuated_joint_names: Optional[Sequence[str]] = None,
                    topics: Mapping[str, str] = None, allow_aborted: bool = False,
                    require_digest: bool = False, played: Optional[PlayedTrajectory] = None,
                    controller_state_topic_name: Optional[str] = None) -> List[TrialRecord]:
    """Every trial in a bag (a controller's trial bag holds one), oldest first.

    ``joint_names`` orders (and selects) the joints by name; by default the reference's order.
    The bag's integrity is checked first (``integrity.verify_bag``: our seal, else MCAP CRCs);
    each record says how (``integrity``), and an unverified bag adds a note.
    Raises TrialBagError naming the problem for a corrupt bag (a digest or CRC that does not
    match), a bag without a seal when ``require_digest``, a missing topic or samples, NaNs, or an
    aborted trial (unless ``allow_aborted``).
    A ros2_control recording (a control_msgs/msg/JointTrajectoryControllerState topic, or the one
    ``controller_state_topic_name`` names, and none of our reference topics) is one trial, read
    by ``controller_state`` against ``played``, the trajectory the arm was asked to play.
    """
    bag = pathlib.Path(path)
    if not (bag / "metadata.yaml").is_file():
        raise TrialBagError(f"{bag}: not a rosbag2 directory (no metadata.yaml)")
    information = load_metadata(bag)
    integrity = verify_bag(bag, require_digest=require_digest, information=information)
    topic = controller_state_topic(bag, information, controller_state_topic_name)
    if topic is not None:
        return [_controller_state_record(bag, information, integrity, topic, played)]
    try:
        custom = {str(k): str(v) for k, v in (information.get("custom_data") or {}).items()}
        # rosbag2's own Reader (one bag: no merging of several, as AnyReader does), decoding with
        # our type store; the per-message parsing of rosbags is most of the time of a 9 s trial
        # our own sealed MCAP bags in bulk (mcap_bulk), after the seal was checked; else rosbags
        bulk = BulkMcapReader.open(bag, information, integrity)
        if bulk is not None:
            messages = _read_messages(bulk, _find_topics(bulk, bag, dict(topics or {})))
        else:
            with Reader(bag) as reader:
                decoder = _Decoder(reader, typestore())
                found = _find_topics(decoder, bag, dict(topics or {}))
                messages = _read_messages(decoder, found)
    except TrialBagError:
        raise
    except Exception as error:  # rosbags and yaml raise several kinds for damaged files
        raise TrialBagError(f"{bag}: cannot read the bag ({type(error).__name__}: "
                            f"{error})") from error
    if not any(block.log_ns.size for block in messages["reference"]):
        raise TrialBagError(f"{bag}: the reference topic has no messages")
    segments = _segments(messages["reference"], messages.get("memory_played", []))
    records = []
    for k, (stamps, logs) in enumerate(segments):
        # A trial's messages lie between the end of the trial before and the start of the next one.
        low = int(segments[k - 1][1][-1]) if k else -math.inf
        high = int(segments[k + 1][1][0]) if k + 1 < len(segments) else math.inf
        memories = [m for m in messages.get("memory_played", []) if low < m.log_ns <= logs[-1]]
        finished = [m for m in messages.get("trial_finished", []) if logs[-1] < m.log_ns < high]
        record = _record(bag, custom, stamps, logs, (low, high), messages, memories, finished,
                         joint_names, actuated_joint_names, allow_aborted)
        if not integrity.verified:
            record.notes.append(f"unverified bag: {integrity.detail} (trial.require_digest "
                                "refuses such bags)")
        records.append(dataclasses.replace(record, integrity=integrity))
    return records


def _controller_state_record(bag, information, integrity, topic, played) -> TrialRecord:
    if played is None:
        raise TrialBagError(f"{bag}: a ros2_control recording ({topic}): reading it needs the "
                            "trajectory the arm played, the scenario's reference and the memory "
                            "served (ilc learn BAG --params SCENARIO --store DIR)")
    read = read_controller_state(bag, played, topic)
    if not integrity.verified:
        read.notes.append(f"unverified bag: {integrity.detail} (trial.require_digest refuses "
                          "such bags)")
    custom = {str(k): str(v) for k, v in (information.get("custom_data") or {}).items()}
    return TrialRecord(read.trial, OUTCOME_COMPLETE, "", played.memory, custom, bag,
                       read.trial.n_samples, read.notes, integrity)


def trial_index_of(path) -> int:
    """The trial index a bag's metadata names (ilc.trial_index), or 0 when it names none or cannot
    be read: for saying which trial a damaged bag was, not for learning from it."""
    try:
        information = yaml.safe_load((pathlib.Path(path) / "metadata.yaml").read_text())
        return int((information["rosbag2_bagfile_information"].get("custom_data")
                    or {}).get("ilc.trial_index", 0))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return 0


def read_trial_bag(path, trial_index: Optional[int] = None, allow_aborted: bool = False,
                   **options) -> TrialRecord:
    """The one trial of a bag (or the one with ``trial_index``); see :func:`read_trial_bags`."""
    records = read_trial_bags(path, allow_aborted=True, **options)
    if trial_index is not None:
        records = [r for r in records if r.trial.trial_index == int(trial_index)]
        if not records:
            raise TrialBagError(f"{path}: no trial {trial_index} in the bag")
    if len(records) > 1:
        raise TrialBagError(f"{path}: holds {len(records)} trials "
                            f"({[r.trial.trial_index for r in records]}); pass trial_index or use "
                            "read_trial_bags")
    record = records[0]
    if record.outcome == OUTCOME_ABORTED and not allow_aborted:
        raise TrialBagError(f"{path}: trial {record.trial.trial_index} was aborted "
                            f"({record.abort_reason}): not to be learned from")
    return record


def _names(text: str) -> List[str]:
    names = json.loads(text)
    if not isinstance(names, list) or not all(isinstance(name, str) for name in names):
        raise ValueError(f"not a JSON list of names: {text!r}")
    return names


def _custom(bag, custom: Mapping[str, str], key: str, parse):
    """``custom[key]`` parsed (None when the bag has no such key); TrialBagError when it does not
    parse."""
    if key not in custom:
        return None
    try:
        return parse(custom[key])
    except (ValueError, TypeError) as error:
        raise TrialBagError(f"{bag}: metadata.yaml's custom_data {key} = {custom[key]!r} is not "
                            f"valid ({error})") from None


def _record(bag, custom, stamps, logs, window, messages, memories, finished, joint_names,
            actuated_joint_names, allow_aborted) -> TrialRecord:
    notes: List[str] = []
    reference_names = next(block.names for block in messages["reference"] if block.log_ns.size)
    names = list(joint_names) if joint_names else reference_names
    grid = _sample_grid(bag, stamps, _custom(bag, custom, "ilc.sample_period", float))
    n = grid[2]
    memory = _memory_from_message(memories[-1].message) if memories else None

    reference_logs = np.full(n, -1, dtype=np.int64)
    reference_logs[np.rint((stamps - grid[1]) / (grid[0] * 1e9)).astype(np.int64)] = logs

    def series(role, field, required=True, names=names):
        return _series(bag, role, messages.get(role, []), field, names, grid, window,
                       reference_logs, required)

    injection = custom.get("ilc.injection") or (memory.injection if memory is not None else None)
    if injection is None:  # a user's recording without memory_played: the filled field tells
        filled = [block for block in messages["applied_feedforward"]
                  if block.arrays["position"].shape[1]]
        injection = INJECTION_POSITION_REFERENCE if filled else INJECTION_EFFORT
    feedforward = series("applied_feedforward",
                         "position" if injection == INJECTION_POSITION_REFERENCE else "effort")
    actuated = (list(actuated_joint_names) if actuated_joint_names else
                _custom(bag, custom, "ilc.actuated_joint_names", _names))
    reference = series("reference", "position")
    command = None
    # TrialData.command: the reference actually played, y_d + mu
    if injection == INJECTION_POSITION_REFERENCE:
        command = reference + feedforward
    elif "effort_commands" in messages:
        command = series("effort_commands", "effort", required=bool(actuated),
                         names=actuated or names)
        if command is None:
            notes.append("effort_commands do not name the trial joints and no "
                         "actuated_joint_names were given: command not read")
    outcome = custom.get("ilc.outcome", OUTCOME_COMPLETE)
    reason = custom.get("ilc.abort_reason", "")
    trial_index = (_custom(bag, custom, "ilc.trial_index", int) if "ilc.trial_index" in custom
                   else (memory.trial_index if memory is not None else 0))
    if finished:
        announcement = finished[0].message
        trial_index = trial_index or int(announcement.trial_index)
        if announcement.outcome == 1:
            outcome, reason = OUTCOME_ABORTED, announcement.abort_reason
    planned = _custom(bag, custom, "ilc.n_samples", int) if "ilc.n_samples" in custom else (
        memory.n_samples if memory is not None else None)
    if planned is not None and n < planned and outcome != OUTCOME_ABORTED:
        outcome, reason = OUTCOME_ABORTED, f"recording ends after {n} of {planned} samples"
    if outcome == OUTCOME_ABORTED and not allow_aborted:
        raise TrialBagError(f"{bag}: trial {trial_index} was aborted ({reason}): not to be "
                            "learned from")
    try:
        trial = TrialData(
            joint_names=tuple(names), sample_period=grid[0], reference=reference,
            position=series("joint_states", "position"), feedforward=feedforward,
            feedback_effort=series("feedback_effort", "effort", required=False),
            velocity=series("joint_states", "velocity", required=False),
            reference_velocity=series("reference", "velocity", required=False),
            command=command, trial_index=trial_index, injection=injection)
    except TrialBagError:
        raise
    except ILCInputError as error:
        raise TrialBagError(f"{bag}: {error}") from error
    return TrialRecord(trial, outcome, reason, memory, custom, bag, planned, notes)


def reference_from_bag(path, sample_period: float, joint_names: Optional[Sequence[str]] = None,
                       topic: Optional[str] = None) -> trajectories.Reference:
    """A user's trajectory: the first trajectory_msgs/JointTrajectory in a bag, resampled on the
    grid."""
    bag = pathlib.Path(path)
    try:
        with AnyReader([bag], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if c.msgtype == JOINT_TRAJECTORY
                           and (topic is None or c.topic == topic)]
            if not connections:
                raise TrialBagError(f"{bag}: no {JOINT_TRAJECTORY} "
                                    f"topic{f' {topic}' if topic else ''}")
            connection, _, raw = next(iter(reader.messages(connections=connections[:1])))
            message = reader.deserialize(raw, connection.msgtype)
    except TrialBagError:
        raise
    except Exception as error:
        raise TrialBagError(f"{bag}: cannot read a trajectory ({type(error).__name__}: "
                            f"{error})") from error
    names = list(message.joint_names)
    wanted = list(joint_names) if joint_names else names
    missing = [name for name in wanted if name not in names]
    if missing:
        raise TrialBagError(f"{bag}: trajectory has no joint(s) {missing}; it has {names}")
    if not message.points:
        raise TrialBagError(f"{bag}: trajectory on {connection.topic} has no points")
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in message.points]
    bad = [i for i, p in enumerate(message.points) if len(p.positions) != len(names)]
    if bad:
        raise TrialBagError(f"{bag}: trajectory point {bad[0]} has "
                            f"{len(message.points[bad[0]].positions)} positions for {len(names)} "
                            "joints")
    positions = np.array([[p.positions[names.index(name)] for name in wanted]
                          for p in message.points])
    return trajectories.reference_from_samples(times, positions, wanted, sample_period,
                                               description=f"from {bag} ({connection.topic})")
