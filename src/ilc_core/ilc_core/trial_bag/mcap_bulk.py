"""Reading our own trial bags in bulk: the MCAP chunks' message records parsed with numpy.

A controller's trial bag holds six per-sample JointState topics of 22,501 messages each (the 9 s
trial of the 1989 arm); rosbags' Reader handles them one by one (``msgsrc``, ``read_sized``),
which is most of a learner update. Our writer lays every per-sample message of a topic out the
same way (equal-length CDR records, in write order, in uncompressed chunks, each chunk followed by
a message index per channel), so for a bag that is *ours* -- sealed, the seal verified before a
byte of data is read -- the records of a channel are found from the message indexes and sliced
out of the file as one table (a strided view where they lie at a fixed stride).

Nothing is taken on trust: every byte of every chunk must belong to exactly one record, every
message record must be indexed under its own channel and log time, and the only other records in
a chunk may be schemas and channels. Anything else (a compressed chunk, an unknown opcode, an
unindexed message, a CRC, records that overlap) makes :meth:`BulkMcapReader.open` return None,
and the caller reads the bag through rosbags instead. What the bulk reader yields is what
rosbags' Reader yields for the same file, in the same order: by log time, then file position (its
``heapq.merge`` of the chunks, each sorted stably by log time), and only the messages inside their
chunk's time range.
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import struct
from typing import Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np
from numpy.lib.stride_tricks import as_strided

from ilc_core.trial_bag.integrity import BagIntegrity, Integrity, data_files
from ilc_core.trial_bag.schema import typestore

_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _MESSAGE_INDEX = 0x03, 0x04, 0x05, 0x06, 0x07
_IN_CHUNK = (_SCHEMA, _CHANNEL)             # the records a chunk may hold besides messages
_RECORD_HEADER = 9                          # opcode u8, length u64
_MESSAGE_FIELDS = 22                        # channel u16, sequence u32, log u64, publish u64
_MESSAGE_HEADER = _RECORD_HEADER + _MESSAGE_FIELDS
_CHUNK_FIXED = 8 + 8 + 8 + 4                # start, end, uncompressed size, CRC
_OPCODE_LENGTH = struct.Struct("<BQ")


@functools.lru_cache(maxsize=1)
def shared_typestore():
    """One type store, kept, for the trial bag writer and reader, which only look types up in it
    and (de)serialize with it: building one parses every .msg file, and each new store compiles
    its (de)serializers again (0.04 s a trial bag). Not to be registered into."""
    return typestore()


class _NotBulk(Exception):
    """The file is not laid out as the bulk reader expects: read it through rosbags."""


@dataclasses.dataclass(frozen=True)
class BulkConnection:
    """A channel of the bag, with the fields the trial reader uses of a rosbags Connection."""

    id: int
    topic: str
    msgtype: str


@dataclasses.dataclass(frozen=True)
class _ChannelRecords:
    """Where a channel's messages lie in the file: log times, record starts, data lengths."""

    logs: np.ndarray       # int64
    starts: np.ndarray     # int64, the file offset of each Message record's opcode
    lengths: np.ndarray    # int64, bytes of each message's data


@dataclasses.dataclass(frozen=True)
class RawTable:
    """Equal-length messages of some connections: row i is the i-th message rosbags yields."""

    logs: np.ndarray       # (m,) int64 log times
    table: np.ndarray      # (m, length) uint8, one serialized message per row


class BulkMcapReader:
    """Our sealed, uncompressed MCAP trial bag, read with numpy (:meth:`open`); offers what the
    trial reader asks of a rosbags reader (``connections``, ``messages``, ``deserialize``) and
    :meth:`table`, a connection's messages as one byte table."""

    def __init__(self, buffer: np.ndarray, connections: List[BulkConnection],
                 records: Dict[int, _ChannelRecords], store):
        self._buffer, self.connections, self._records, self._store = (buffer, connections,
                                                                      records, store)

    @classmethod
    def open(cls, bag, information: Mapping,
             integrity: BagIntegrity) -> Optional["BulkMcapReader"]:
        """The bulk reader of ``bag``, or None when the bag is not one it reads (not sealed, not
        one uncompressed MCAP file, or anything in the file it does not expect). ``integrity``:
        what ``verify_bag`` found, which must already have been checked."""
        if integrity.status is not Integrity.SEALED:
            return None
        if information.get("storage_identifier") != "mcap" or information.get(
                "compression_mode") not in (None, ""):
            return None
        files = list(data_files(pathlib.Path(bag), information).values())
        if len(files) != 1 or files[0].suffix != ".mcap":
            return None
        return cls.from_file(files[0])

    @classmethod
    def from_file(cls, file) -> Optional["BulkMcapReader"]:
        """The bulk reader of one MCAP file, or None when it is not laid out as ours are. Checks
        no seal: :meth:`open` does, and scripts/fuzz_bags.py feeds this damaged files."""
        try:
            buffer = np.fromfile(file, dtype=np.uint8)
            connections, records = _parse(pathlib.Path(file), buffer)
        except _NotBulk:
            return None
        return cls(buffer, connections, records, shared_typestore())

    def deserialize(self, raw, msgtype: str):
        return self._store.deserialize_cdr(raw, msgtype)

    def _ordered(self, connections: Sequence[BulkConnection]):
        """(connection ids, logs, starts, lengths) of ``connections``' messages in rosbags'
        order."""
        parts = [(c.id, self._records[c.id]) for c in connections if c.id in self._records]
        if not parts:
            empty = np.zeros(0, dtype=np.int64)
            return empty, empty, empty, empty
        ids = np.concatenate([np.full(r.logs.size, cid, dtype=np.int64) for cid, r in parts])
        logs, starts, lengths = (np.concatenate([getattr(r, name) for _, r in parts])
                                 for name in ("logs", "starts", "lengths"))
        order = np.lexsort((starts, logs))  # by log time, then file position
        return ids[order], logs[order], starts[order], lengths[order]

    def messages(self, connections: Sequence[BulkConnection]) -> Iterator[Tuple]:
        """(connection, log time, data) of ``connections``' messages, as rosbags yields them."""
        by_id = {c.id: c for c in connections}
        ids, logs, starts, lengths = self._ordered(connections)
        for cid, log, start, length in zip(ids.tolist(), logs.tolist(), starts.tolist(),
                                           lengths.tolist()):
            data = self._buffer[start + _MESSAGE_HEADER:start + _MESSAGE_HEADER + length]
            yield by_id[cid], log, data.tobytes()

    def table(self, connections: Sequence[BulkConnection]) -> Optional[RawTable]:
        """``connections``' messages as one (m, length) table, or None when they differ in
        length (then :meth:`messages` gives them)."""
        _, logs, starts, lengths = self._ordered(connections)
        if not logs.size or np.any(lengths != lengths[0]):
            return None
        return RawTable(logs, _rows(self._buffer, starts + _MESSAGE_HEADER, int(lengths[0])))


def _rows(buffer: np.ndarray, starts: np.ndarray, length: int) -> np.ndarray:
    """buffer[s:s + length] for each s in ``starts``, as an (m, length) table: each run of starts
    at a fixed stride copied as one strided view."""
    out = np.empty((starts.size, length), dtype=np.uint8)
    if starts.size == 0:
        return out
    strides = np.diff(starts)
    # index into strides where the stride differs from the one before it
    changes = np.flatnonzero(strides[1:] != strides[:-1]) + 1
    i = 0
    while i < starts.size:
        if i == starts.size - 1 or strides[i] <= 0:
            out[i] = buffer[starts[i]:starts[i] + length]
            i += 1
            continue
        following = changes[np.searchsorted(changes, i, side="right"):]
        end = int(following[0]) if following.size else strides.size  # strides[i:end] equal
        count = end - i + 1
        out[i:i + count] = as_strided(buffer[starts[i]:], shape=(count, length),
                                      strides=(int(strides[i]), 1))
        i += count
    return out


def _u64(buffer: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """The little-endian uint64 at each of ``positions`` (int64, in range)."""
    return buffer[positions[:, None] + np.arange(8)].copy().view("<u8")[:, 0]


def _u16(buffer: np.ndarray, positions: np.ndarray) -> np.ndarray:
    return buffer[positions[:, None] + np.arange(2)].copy().view("<u2")[:, 0]


def _parse(file: pathlib.Path, buffer: np.ndarray):
    """(connections, channel id -> _ChannelRecords) of the MCAP file read into ``buffer``;
    _NotBulk for anything the bulk reader does not read."""
    from mcap.reader import make_reader
    try:
        with open(file, "rb") as stream:
            summary = make_reader(stream).get_summary()
    except Exception as error:  # mcap raises several kinds for what it cannot parse
        raise _NotBulk(f"summary: {error}") from None
    if summary is None or not summary.chunk_indexes:
        raise _NotBulk("no summary or no chunk index")
    connections = []
    for channel_id, channel in summary.channels.items():
        schema = summary.schemas.get(channel.schema_id)
        if schema is None or channel.message_encoding != "cdr":
            raise _NotBulk(f"channel {channel_id}: no schema or not CDR")
        connections.append(BulkConnection(channel_id, channel.topic, schema.name))
    found: Dict[int, List[Tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    for chunk in sorted(summary.chunk_indexes, key=lambda index: index.chunk_start_offset):
        for channel_id, logs, starts, lengths in _chunk_messages(buffer, chunk):
            if channel_id not in summary.channels:
                raise _NotBulk(f"messages of an unknown channel {channel_id}")
            found.setdefault(channel_id, []).append((logs, starts, lengths))
    records = {channel_id: _ChannelRecords(*(np.concatenate(column) for column in zip(*parts)))
               for channel_id, parts in found.items()}
    return connections, records


def _chunk_messages(buffer: np.ndarray, chunk):
    """[(channel id, logs, record starts, data lengths)] of one chunk, from its message indexes,
    after checking that its records tile it exactly."""
    start, size = chunk.chunk_start_offset, buffer.size
    if chunk.compression != "" or chunk.compressed_size != chunk.uncompressed_size:
        raise _NotBulk(f"chunk at {start}: compressed ({chunk.compression!r})")
    header = _RECORD_HEADER + _CHUNK_FIXED
    if start + header + 12 > size or buffer[start] != _CHUNK:
        raise _NotBulk(f"no chunk record at {start}")
    opcode, length = _OPCODE_LENGTH.unpack_from(buffer, start)
    fixed = buffer[start + _RECORD_HEADER:start + header].tobytes()
    first, last, uncompressed, crc = struct.unpack("<QQQI", fixed)
    if (length + _RECORD_HEADER != chunk.chunk_length or crc != 0
            or uncompressed != chunk.uncompressed_size
            or (first, last) != (chunk.message_start_time, chunk.message_end_time)):
        raise _NotBulk(f"chunk at {start}: its record and its index disagree, or it has a CRC")
    (name_length,) = struct.unpack_from("<I", buffer, start + header)
    (stored,) = struct.unpack_from("<Q", buffer, start + header + 4)
    data_start = start + header + 4 + 8
    data_end = data_start + uncompressed
    if (name_length or stored != uncompressed or data_end != start + chunk.chunk_length
            or data_end > size):
        raise _NotBulk(f"chunk at {start}: its data does not end where the record does")
    per_channel = _message_indexes(buffer, chunk, data_end)
    offsets = np.concatenate([index[:, 1] for _, index in per_channel]).astype(np.int64)
    logs = np.concatenate([index[:, 0] for _, index in per_channel])
    channels = np.concatenate([np.full(len(index), cid, dtype=np.int64)
                               for cid, index in per_channel])
    order = np.argsort(offsets, kind="stable")
    offsets, logs, channels = offsets[order], logs[order], channels[order]
    if offsets.size:
        if offsets[0] < 0 or offsets[-1] + _MESSAGE_HEADER > uncompressed:
            raise _NotBulk(f"chunk at {start}: a message index points outside the chunk")
        positions = data_start + offsets
        lengths = _u64(buffer, positions + 1)
        if np.any(lengths > uncompressed):
            raise _NotBulk(f"chunk at {start}: a message longer than its chunk")
        lengths = lengths.astype(np.int64)
        ends = offsets + _RECORD_HEADER + lengths
        if (np.any(buffer[positions] != _MESSAGE) or np.any(lengths < _MESSAGE_FIELDS)
                or np.any(ends > uncompressed)
                or np.any(_u16(buffer, positions + 9) != channels)
                or np.any(_u64(buffer, positions + 15) != logs)):
            raise _NotBulk(f"chunk at {start}: an indexed record is not the message it says")
    else:
        positions, lengths, ends = offsets, offsets, offsets
    _check_tiling(buffer, data_start, uncompressed, offsets, ends)
    # rosbags yields only the messages inside their chunk's time range
    inside = (logs >= chunk.message_start_time) & (logs <= chunk.message_end_time)
    logs = logs.astype(np.int64)
    return [(cid, logs[mask], positions[mask], lengths[mask] - _MESSAGE_FIELDS)
            for cid in np.unique(channels).tolist()
            for mask in [inside & (channels == cid)]]


def _message_indexes(buffer: np.ndarray, chunk, chunk_end: int):
    """[(channel id, (k, 2) uint64 [log time, offset in chunk])] of the chunk's message index
    records, which must follow it back to back, each under its own channel."""
    per_channel, cursor = [], chunk_end
    for channel_id, position in sorted(chunk.message_index_offsets.items(),
                                       key=lambda item: item[1]):
        if position != cursor or position + 15 > buffer.size or buffer[position] != _MESSAGE_INDEX:
            raise _NotBulk(f"message index of channel {channel_id} not where it should be")
        _, length = _OPCODE_LENGTH.unpack_from(buffer, position)
        cid, array_length = struct.unpack_from("<HI", buffer, position + _RECORD_HEADER)
        body_end = position + _RECORD_HEADER + length
        if (cid != channel_id or array_length % 16 or length != 6 + array_length
                or body_end > buffer.size):
            raise _NotBulk(f"message index of channel {channel_id} is malformed")
        entries = buffer[position + 15:body_end].view("<u8").reshape(-1, 2)
        per_channel.append((channel_id, entries))
        cursor = body_end
    if cursor != chunk_end + chunk.message_index_length:
        raise _NotBulk("message indexes do not fill their announced length")
    if not per_channel:
        per_channel.append((0, np.zeros((0, 2), dtype="<u8")))
    return per_channel


def _check_tiling(buffer: np.ndarray, data_start: int, size: int, offsets: np.ndarray,
                  ends: np.ndarray) -> None:
    """Every byte of the chunk's data in exactly one record: the indexed messages, and between
    them only schema and channel records (walked one by one: a few, in the first chunk)."""
    gap_starts = np.concatenate([[0], ends])
    gap_ends = np.concatenate([offsets, [size]])
    if np.any(gap_ends < gap_starts):
        raise _NotBulk("message records overlap")
    for low, high in zip(gap_starts[gap_ends > gap_starts].tolist(),
                         gap_ends[gap_ends > gap_starts].tolist()):
        cursor = low
        while cursor < high:
            if cursor + _RECORD_HEADER > high:
                raise _NotBulk("a record header crosses a message")
            opcode, length = _OPCODE_LENGTH.unpack_from(buffer, data_start + cursor)
            if opcode not in _IN_CHUNK:
                raise _NotBulk(f"record of opcode {opcode:#04x} in a chunk")
            cursor += _RECORD_HEADER + length
        if cursor != high:
            raise _NotBulk("a record crosses a message")
