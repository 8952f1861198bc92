"""Seeded mutations of a trial bag: the damage a disk, a network copy, a half-finished write or a
buggy recorder does, for fuzzing everything that reads bags (``scripts/fuzz_bags.py`` and its
test). Each mutation changes a copy of a bag directory in place and says what it did.

Three families:
- bytes of a data file (``.mcap``/``.db3``): truncation, single-bit flips in the header, anywhere,
  and in the tail (MCAP's summary and footer), runs of changed bytes;
- ``metadata.yaml``: half-written, a flipped bit, or a lie about message counts, a topic's type,
  the storage id, the version, the duration, our custom data, or the data files it names;
- the messages, rewritten with rosbags: a topic of the wrong type, a topic missing, duplicated,
  shuffled or non-monotonic stamps, NaN and Inf values, another trial's bag in its place. A
  rewritten bag keeps the original's custom data, seal included (now stale), unless the caller
  strips the seal (:func:`unseal_bag`) to stand for a user's recording.

Also here: :func:`rewrite_as_rosbag2_mcap`, the MCAP layout of rosbag2's writer (chunked, zstd,
CRCs), for the bags whose integrity rests on MCAP's CRCs.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import random
import shutil
import struct
from typing import Callable, Dict, List, Optional, Tuple


from ilc_formats.joint_state_cdr import JointStateLayout
from ilc_core.trial_bag.integrity import DIGEST_KEY, load_metadata, write_metadata
from ilc_core.trial_bag.schema import JOINT_STATE


@dataclasses.dataclass(frozen=True)
class Mutation:
    """One mutation applied to a bag: its kind (a key of :data:`MUTATIONS`) and what exactly it
    did."""

    kind: str
    description: str


# ------------------------------------------------------------------------------ helpers
def _information_path(bag: pathlib.Path) -> pathlib.Path:
    return bag / "metadata.yaml"


def unseal_bag(path) -> pathlib.Path:
    """Remove our writer's seal from a bag's metadata: what a user's own recording looks like."""
    bag = pathlib.Path(path)
    information = load_metadata(bag)
    custom = dict(information.get("custom_data") or {})
    custom.pop(DIGEST_KEY, None)
    information["custom_data"] = custom
    write_metadata(bag, information)
    return bag


def data_file(bag: pathlib.Path) -> pathlib.Path:
    """The bag's one data file."""
    files = sorted(p for p in bag.iterdir() if p.suffix in (".mcap", ".db3"))
    if len(files) != 1:
        raise ValueError(f"{bag}: expected one data file, found {[p.name for p in files]}")
    return files[0]


def _flip_bit(file: pathlib.Path, offset: int, bit: int) -> None:
    with open(file, "r+b") as stream:
        stream.seek(offset)
        byte = stream.read(1)[0]
        stream.seek(offset)
        stream.write(bytes([byte ^ (1 << bit)]))


# ------------------------------------------------------------------------------ data file bytes
def _truncate(bag, rng):
    file = data_file(bag)
    size = file.stat().st_size
    cut = rng.randrange(0, size)
    with open(file, "r+b") as stream:
        stream.truncate(cut)
    return f"{file.name} cut to {cut} of {size} bytes"


def _bit_flip_in(low_fraction: float, high_fraction: float, minimum: int = 64):
    def mutate(bag, rng):
        file = data_file(bag)
        size = file.stat().st_size
        low = int(size * low_fraction)
        high = max(low + 1, min(size, int(size * high_fraction)), min(size, low + minimum))
        offset, bit = rng.randrange(low, high), rng.randrange(8)
        _flip_bit(file, offset, bit)
        return f"bit {bit} of byte {offset} of {file.name} ({size} bytes) flipped"
    return mutate


def _byte_run(bag, rng):
    file = data_file(bag)
    size = file.stat().st_size
    length = rng.randrange(2, 257)
    offset = rng.randrange(0, max(1, size - length))
    with open(file, "r+b") as stream:
        stream.seek(offset)
        old = stream.read(length)
        stream.seek(offset)
        stream.write(bytes(b ^ rng.randrange(1, 256) for b in old))
    return f"{len(old)} bytes of {file.name} changed from byte {offset}"


# ------------------------------------------------------------------------------ metadata.yaml
def _metadata_truncated(bag, rng):
    path = _information_path(bag)
    text = path.read_bytes()
    cut = rng.randrange(0, len(text))
    path.write_bytes(text[:cut])
    return f"metadata.yaml cut to {cut} of {len(text)} bytes"


def _metadata_bit_flip(bag, rng):
    path = _information_path(bag)
    offset, bit = rng.randrange(path.stat().st_size), rng.randrange(7)  # stays ASCII: still text
    _flip_bit(path, offset, bit)
    return f"bit {bit} of byte {offset} of metadata.yaml flipped"


def _metadata_lie(change: Callable[[dict, random.Random], str]):
    def mutate(bag, rng):
        information = load_metadata(bag)
        what = change(information, rng)
        write_metadata(bag, information)
        return f"metadata.yaml: {what}"
    return mutate


def _lie_count(information, rng):
    topics = information["topics_with_message_count"]
    entry = rng.choice(topics)
    delta = rng.choice([-1, 1, 7, -entry["message_count"]])
    entry["message_count"] += delta
    return f"{entry['topic_metadata']['name']} message_count {delta:+d}"


_OTHER_TYPES = ("std_msgs/msg/Float64MultiArray", "sensor_msgs/msg/Imu",
                "ilc_msgs/msg/FeedforwardMemory", "sensor_msgs/msg/JointState",
                "geometry_msgs/msg/Twist")


def _lie_type(information, rng):
    entry = rng.choice(information["topics_with_message_count"])["topic_metadata"]
    choices = [kind for kind in _OTHER_TYPES if kind != entry["type"]]
    entry["type"] = rng.choice(choices)
    return f"{entry['name']} said to be {entry['type']}"


def _lie_storage(information, rng):
    information["storage_identifier"] = rng.choice(
        [s for s in ("mcap", "sqlite3", "", "csv") if s != information["storage_identifier"]])
    return f"storage_identifier {information['storage_identifier']!r}"


def _lie_version(information, rng):
    information["version"] = rng.choice([1, 4, 8, 10, 99, -1])
    return f"version {information['version']}"


def _lie_duration(information, rng):
    information["duration"]["nanoseconds"] = rng.choice([0, 1, 10 ** 12, -5])
    information["starting_time"]["nanoseconds_since_epoch"] += rng.choice([0, 1, -10 ** 9])
    return f"duration {information['duration']['nanoseconds']} ns"


_CUSTOM_LIES = {
    "ilc.trial_index": lambda rng: str(rng.choice([0, 2, 7, 999])),
    "ilc.sample_period": lambda rng: repr(rng.choice([0.0002, 0.0008, 0.001, 0.0])),
    "ilc.joint_names": lambda rng: rng.choice(['["joint3", "joint2"]', '["joint2"]', '["a", "b"]',
                                               "not json"]),
    "ilc.n_samples": lambda rng: str(rng.choice([1, 100000, 0])),
    "ilc.injection": lambda rng: rng.choice(["position_reference", "torque", ""]),
    "ilc.outcome": lambda rng: rng.choice(["aborted", "done"]),
    "ilc.memory_trial_index": lambda rng: str(rng.choice([0, 5])),
}


def _lie_custom(information, rng):
    key = rng.choice(sorted(_CUSTOM_LIES))
    information["custom_data"][key] = _CUSTOM_LIES[key](rng)
    return f"custom_data {key} = {information['custom_data'][key]!r}"


def _lie_files(information, rng):
    information["relative_file_paths"] = [rng.choice(["../../../etc/passwd", "/etc/passwd",
                                                      "missing.mcap", "sub/dir.mcap", ".."])]
    return f"relative_file_paths {information['relative_file_paths']}"


# ------------------------------------------------------------------------------ the messages
def _read_all(bag: pathlib.Path):
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        connections = list(reader.connections)
        messages = [(connection.id, log, bytes(raw)) for connection, log, raw in reader.messages()]
        storage = load_metadata(bag)["storage_identifier"]
    return connections, messages, storage


def _rewrite(bag: pathlib.Path, connections, messages, storage,
             types: Optional[Dict[int, str]] = None) -> None:
    """Write ``messages`` [(connection id, log ns, raw)] as the bag at ``bag``, with the original's
    connections (``types`` overrides a connection's type) and custom data (the seal included)."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from ilc_core.trial_bag.schema import typestore
    custom = dict(load_metadata(bag).get("custom_data") or {})
    store = typestore()
    temporary = bag.with_name(bag.name + ".rewrite")
    plugin = StoragePlugin.SQLITE3 if storage == "sqlite3" else StoragePlugin.MCAP
    with Writer(temporary, version=9, storage_plugin=plugin) as writer:
        for key, value in custom.items():
            writer.set_custom_data(key, str(value))
        added = {}
        for connection in connections:
            kind = (types or {}).get(connection.id, connection.msgtype)
            added[connection.id] = writer.add_connection(
                connection.topic, kind, typestore=store,
                offered_qos_profiles=list(connection.ext.offered_qos_profiles))
        for connection_id, log, raw in messages:
            if connection_id in added:
                writer.write(added[connection_id], log, raw)
    shutil.rmtree(bag)
    temporary.rename(bag)
    # the data file keeps the new directory's name; keep the original's, as a copied bag would
    for file in bag.iterdir():
        if file.stem == temporary.name:
            file.rename(bag / f"{bag.name}{file.suffix}")
    information = load_metadata(bag)
    information["relative_file_paths"] = [f"{bag.name}{pathlib.Path(p).suffix}" for p in
                                          information["relative_file_paths"]]
    for entry in information.get("files") or []:
        entry["path"] = f"{bag.name}{pathlib.Path(entry['path']).suffix}"
    write_metadata(bag, information)


def _joint_state_ids(connections) -> List[int]:
    return [c.id for c in connections if c.msgtype == JOINT_STATE]


def _wrong_type(bag, rng):
    connections, messages, storage = _read_all(bag)
    target = rng.choice(connections)
    kind = rng.choice([k for k in _OTHER_TYPES if k != target.msgtype])
    _rewrite(bag, connections, messages, storage, types={target.id: kind})
    return f"{target.topic} written as {kind}"


def _missing_topic(bag, rng):
    connections, messages, storage = _read_all(bag)
    target = rng.choice(connections)
    _rewrite(bag, [c for c in connections if c.id != target.id], messages, storage)
    return f"{target.topic} left out"


def _set_stamp(raw: bytes, stamp_ns: int) -> bytes:
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    return raw[:4] + struct.pack("<iI", sec, nanosec) + raw[12:]


def _stamp(raw: bytes) -> int:
    sec, nanosec = struct.unpack_from("<iI", raw, 4)
    return sec * 1_000_000_000 + nanosec


def _perturbed(raw: bytes, rng) -> bytes:
    """``raw`` (a JointState) with one filled value changed; itself if it has none."""
    layout = JointStateLayout(raw)
    filled = [(offset, count) for offset, count in layout.arrays if count]
    if not filled:
        return raw
    offset, count = rng.choice(filled)
    at = offset + 8 * rng.randrange(count)
    (value,) = struct.unpack_from("<d", raw, at)
    return raw[:at] + struct.pack("<d", value + rng.choice([1e-3, -0.5, 10.0])) + raw[at + 8:]


def _duplicate_stamps(bag, rng):
    connections, messages, storage = _read_all(bag)
    ids = set(_joint_state_ids(connections))
    candidates = [i for i, (cid, _, _) in enumerate(messages) if cid in ids]
    chosen = sorted(rng.sample(candidates, k=min(len(candidates), rng.randrange(1, 6))))
    for index in reversed(chosen):
        cid, log, raw = messages[index]
        messages.insert(index + 1, (cid, log + rng.choice([0, 1, 1000]), _perturbed(raw, rng)))
    _rewrite(bag, connections, messages, storage)
    return f"{len(chosen)} JointState message(s) repeated with their stamp and a changed value"


def _shuffled(bag, rng):
    connections, messages, storage = _read_all(bag)
    rng.shuffle(messages)
    _rewrite(bag, connections, messages, storage)
    return f"{len(messages)} messages written in a shuffled order (log times kept)"


def _non_monotonic_stamps(bag, rng):
    connections, messages, storage = _read_all(bag)
    target = rng.choice(_joint_state_ids(connections))
    positions = [i for i, (cid, _, _) in enumerate(messages) if cid == target]
    a, b = sorted(rng.sample(positions, 2))
    (ca, la, ra), (cb, lb, rb) = messages[a], messages[b]
    messages[a], messages[b] = ((ca, la, _set_stamp(ra, _stamp(rb))),
                                (cb, lb, _set_stamp(rb, _stamp(ra))))
    _rewrite(bag, connections, messages, storage)
    topic = next(c.topic for c in connections if c.id == target)
    return (f"{topic}: header stamps of messages {positions.index(a)} and {positions.index(b)} "
            "swapped")


def _nan_inf(bag, rng):
    connections, messages, storage = _read_all(bag)
    ids = set(_joint_state_ids(connections))
    candidates = [i for i, (cid, _, raw) in enumerate(messages)
                  if cid in ids and any(count for _, count in JointStateLayout(raw).arrays)]
    index = rng.choice(candidates)
    cid, log, raw = messages[index]
    offset, count = rng.choice([(o, c) for o, c in JointStateLayout(raw).arrays if c])
    at = offset + 8 * rng.randrange(count)
    value = rng.choice([math.nan, math.inf, -math.inf])
    messages[index] = (cid, log, raw[:at] + struct.pack("<d", value) + raw[at + 8:])
    _rewrite(bag, connections, messages, storage)
    topic = next(c.topic for c in connections if c.id == cid)
    return f"{topic}: a value of message {index} set to {value}"


def second_bag(other: pathlib.Path):
    """A mutation that puts ``other`` (another trial's bag) in the bag's place, files and all."""
    def mutate(bag, rng):
        shutil.rmtree(bag)
        shutil.copytree(other, bag)
        return f"the directory holds {other.name}'s bag"
    return mutate


MUTATIONS: Dict[str, Callable[[pathlib.Path, random.Random], str]] = {
    "truncate": _truncate,
    "bit_flip_header": _bit_flip_in(0.0, 0.0),
    "bit_flip_anywhere": _bit_flip_in(0.0, 1.0),
    "bit_flip_tail": _bit_flip_in(0.9, 1.0),
    "byte_run": _byte_run,
    "metadata_truncated": _metadata_truncated,
    "metadata_bit_flip": _metadata_bit_flip,
    "metadata_count_lie": _metadata_lie(_lie_count),
    "metadata_type_lie": _metadata_lie(_lie_type),
    "metadata_storage_lie": _metadata_lie(_lie_storage),
    "metadata_version_lie": _metadata_lie(_lie_version),
    "metadata_duration_lie": _metadata_lie(_lie_duration),
    "metadata_custom_lie": _metadata_lie(_lie_custom),
    "metadata_files_lie": _metadata_lie(_lie_files),
    "wrong_type": _wrong_type,
    "missing_topic": _missing_topic,
    "duplicate_stamps": _duplicate_stamps,
    "shuffled_order": _shuffled,
    "non_monotonic_stamps": _non_monotonic_stamps,
    "nan_inf": _nan_inf,
}


def mutate(source: pathlib.Path, target: pathlib.Path, kind: str, rng: random.Random,
           other: Optional[pathlib.Path] = None) -> Mutation:
    """Copy the bag ``source`` to ``target`` and apply the mutation ``kind`` to the copy
    (``second_bag`` needs ``other``, the bag put in its place)."""
    shutil.copytree(source, target)
    function = second_bag(other) if kind == "second_bag" else MUTATIONS[kind]
    return Mutation(kind, function(target, rng))


KINDS: Tuple[str, ...] = (*MUTATIONS, "second_bag")
# the kinds that rewrite the messages with rosbags' writer (no CRCs)
REWRITES: Tuple[str, ...] = ("wrong_type", "missing_topic", "duplicate_stamps", "shuffled_order",
                             "non_monotonic_stamps", "nan_inf")


# --------------------------------------------------------------------------- rosbag2's MCAP layout
def rewrite_as_rosbag2_mcap(bag, chunk_size: int = 64 * 1024) -> pathlib.Path:
    """Rewrite an MCAP bag's data file as rosbag2's writer lays it out: chunked, zstd-compressed,
    with a CRC per chunk and over the data section (the mcap library's writer); the seal is
    removed, since the bytes changed. Messages, channels, schemas and metadata records are kept."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer
    bag = pathlib.Path(bag)
    file = data_file(bag)
    temporary = file.with_name(file.name + ".rewrite")
    with open(file, "rb") as stream, open(temporary, "wb") as out:
        reader = make_reader(stream)
        summary = reader.get_summary()
        writer = Writer(out, chunk_size=chunk_size, compression=CompressionType.ZSTD,
                        enable_crcs=True)
        writer.start(profile="ros2", library="rosbag2 layout (ilc_core.trial_bag.mutations)")
        schemas = {key: writer.register_schema(s.name, s.encoding, s.data)
                   for key, s in summary.schemas.items()}
        channels = {key: writer.register_channel(c.topic, c.message_encoding, schemas[c.schema_id],
                                                 c.metadata)
                    for key, c in summary.channels.items()}
        for _, channel, message in reader.iter_messages(log_time_order=False):
            writer.add_message(channels[channel.id], message.log_time, message.data,
                               message.publish_time, message.sequence)
        for record in reader.iter_metadata():
            writer.add_metadata(record.name, record.metadata)
        writer.finish()
    temporary.replace(file)
    return unseal_bag(bag)


__all__ = ["KINDS", "MUTATIONS", "REWRITES", "Mutation", "data_file", "mutate",
           "rewrite_as_rosbag2_mcap", "second_bag", "unseal_bag"]
