"""Writing a trial's per-sample messages in bulk, into the very file rosbags would write.

rosbags' Writer takes one message a call (``Writer.write``), and its MCAP storage serializes each
into a chunk with a handful of small writes: about 7 us a message, 0.9 s for the 135,000 messages
of the 9 s trial of the 1989 arm, and its API has no call for many messages at once. Our
per-sample records all have one layout (equal-length JointState CDR per topic), so
:class:`BulkWriter` -- rosbags' Writer, which still writes the connections, metadata.yaml and the
MCAP summary -- adds :meth:`BulkWriter.write_rows`: every sample's messages at once, laid out by
numpy as rosbags' MCAP storage lays them out one by one (Message records in write order, a chunk
closed after the message that takes it past 1 MiB, a message index per channel in the order the
channels first appear in the chunk, the chunk index). The file is byte for byte the one the
per-message calls give (the tests compare them), so every reader of rosbags' bags reads it.

A storage other than MCAP, a compressed one, or rows of unequal length: the messages go through
``Writer.write`` one by one, as before.
"""

from __future__ import annotations

import struct
from collections import defaultdict
from io import BytesIO
from typing import List, Sequence

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionMode
from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk


# rosbags' McapWriter closes a chunk once a message takes it past this many bytes
CHUNK_LIMIT = 1 << 20
_MESSAGE, _CHUNK, _MESSAGE_INDEX = 0x05, 0x06, 0x07
_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8      # opcode, length, channel, sequence, log, publish
_U64, _U32 = struct.Struct("<Q"), struct.Struct("<I")


def _record(opcode: int, body: bytes) -> bytes:
    return struct.pack("<BQ", opcode, len(body)) + body


def _string(text: str) -> bytes:
    raw = text.encode()
    return _U32.pack(len(raw)) + raw


class _BulkMcapStorage(McapWriter):
    """rosbags' MCAP storage with :meth:`write_rows`; its chunks' message indexes may hold numpy
    arrays of (log time, offset) pairs beside the tuples ``write`` appends."""

    def write_rows(self, channel_ids: Sequence[int], stamps: np.ndarray,
                   tables: Sequence[np.ndarray]) -> None:
        """For each sample i and each k in order: ``tables[k][i]`` on channel ``channel_ids[k]``
        at ``stamps[i]``; the bytes ``write`` would give, call by call."""
        n, width = stamps.size, len(tables)
        sizes = np.array([_MESSAGE_HEADER + table.shape[1] for table in tables], dtype=np.int64)
        rows = np.empty((n, int(sizes.sum())), dtype=np.uint8)
        stamp_bytes = stamps.astype("<u8").view(np.uint8).reshape(n, 8)
        column = 0
        for channel_id, table, size in zip(channel_ids, tables, sizes.tolist()):
            header = struct.pack("<BQHI", _MESSAGE, size - 9, channel_id, 0)  # sequence 0
            rows[:, column:column + 15] = np.frombuffer(header, dtype=np.uint8)
            rows[:, column + 15:column + 23] = stamp_bytes          # log time
            rows[:, column + 23:column + 31] = stamp_bytes          # publish time
            rows[:, column + 31:column + size] = table
            column += size
        flat = rows.reshape(-1)
        record_sizes = np.tile(sizes, n)                            # message j = i * width + k
        ends = np.cumsum(record_sizes)
        channels = np.tile(np.asarray(channel_ids, dtype=np.int64), n)
        times = np.repeat(stamps.astype(np.int64), width)
        first, total = 0, n * width
        while first < total:
            base = int(ends[first - 1]) if first else 0             # where message `first` starts
            filled = self.chunk.bio.tell()
            # the chunk closes after the first message whose end takes it past the limit
            closing = max(int(np.searchsorted(ends, CHUNK_LIMIT - filled + base, side="right")),
                          first)
            last = min(closing, total - 1)
            self.chunk.bio.write(memoryview(flat[base:int(ends[last])]))
            part = slice(first, last + 1)
            self._index(channels[part], times[part],
                        filled + ends[part] - record_sizes[part] - base)
            if closing < total:
                self.close_chunk()
            first = last + 1

    def _index(self, channels: np.ndarray, times: np.ndarray, offsets: np.ndarray) -> None:
        """Account for messages just put in the chunk (as ``write`` does for one)."""
        low, high = int(times.min()), int(times.max())
        self.message_start_time = min(low, self.message_start_time)
        self.message_end_time = max(high, self.message_end_time)
        self.chunk.message_start_time = min(low, self.chunk.message_start_time)
        self.chunk.message_end_time = max(high, self.chunk.message_end_time)
        present, first_seen = np.unique(channels, return_index=True)
        for channel_id in present[np.argsort(first_seen)].tolist():  # first appearance order
            mine = channels == channel_id
            self.channel_stats[channel_id] += int(np.count_nonzero(mine))
            self.chunk.msgs[channel_id].append(
                np.stack([times[mine], offsets[mine]], axis=1).astype("<u8"))

    def close_chunk(self) -> None:
        """rosbags' chunk, message indexes and chunk index, the indexes written with numpy."""
        chunk = self.chunk
        uncompressed = chunk.bio.tell()
        compressed = self.compressor(chunk.bio.getvalue())
        body = (struct.pack("<QQQI", chunk.message_start_time, chunk.message_end_time,
                            uncompressed, 0)
                + _string(self.compression) + _U64.pack(len(compressed)))
        chunk_start = self.bio.tell()
        self.bio.write(struct.pack("<BQ", _CHUNK, len(body) + len(compressed)))
        self.bio.write(body)
        self.bio.write(compressed)
        chunk_end = self.bio.tell()
        offsets = []
        for channel_id, entries in chunk.msgs.items():
            offsets.append((channel_id, self.bio.tell()))
            pairs = _pairs(entries)
            self.bio.write(_record(_MESSAGE_INDEX, struct.pack("<HI", channel_id, pairs.nbytes)
                                   + pairs.tobytes()))
        index = BytesIO()
        index.write(struct.pack("<QQQQI", chunk.message_start_time, chunk.message_end_time,
                                chunk_start, chunk_end - chunk_start, len(offsets) * 10))
        for channel_id, offset in offsets:
            index.write(struct.pack("<HQ", channel_id, offset))
        index.write(_U64.pack(self.bio.tell() - chunk_end) + _string(self.compression)
                    + struct.pack("<QQ", len(compressed), uncompressed))
        self.chunks.append(index)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))


def _pairs(entries) -> np.ndarray:
    """(k, 2) little-endian uint64 (log time, offset) of a channel's entries: tuples from
    ``write``, arrays from ``write_rows``."""
    parts: List[np.ndarray] = []
    loose: list = []
    for entry in entries:
        if isinstance(entry, np.ndarray):
            if loose:
                parts.append(np.array(loose, dtype="<u8").reshape(-1, 2))
                loose = []
            parts.append(entry)
        else:
            loose.append(entry)
    if loose:
        parts.append(np.array(loose, dtype="<u8").reshape(-1, 2))
    return np.concatenate(parts).astype("<u8") if parts else np.zeros((0, 2), dtype="<u8")


class BulkWriter(Writer):
    """rosbags' rosbag2 Writer whose MCAP storage also takes a trial's rows at once
    (:meth:`write_rows`)."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: _BulkMcapStorage}

    def write_rows(self, connections: Sequence, stamps, tables: Sequence) -> None:
        """Write, for each sample i, ``tables[k][i]`` on ``connections[k]`` at ``stamps[i]``
        (ns), k in order: what ``write`` called for every message in that order does.
        ``tables``: (n, length_k) uint8 arrays, or sequences of n bytes each (any lengths)."""
        stamps, given = np.asarray(stamps, dtype=np.int64), list(tables)
        tables = [_table(rows, stamps.size) for rows in given]
        bulk = (isinstance(self.storage, _BulkMcapStorage)
                and self.compression_mode == CompressionMode.NONE
                and all(table is not None for table in tables)
                and all(connection in self.connections for connection in connections)
                and (not stamps.size or stamps.min() >= 0))
        if not stamps.size:
            return
        if not bulk:  # message by message, which checks each as rosbags does
            for i, stamp in enumerate(stamps.tolist()):
                for connection, rows in zip(connections, given):
                    self.write(connection, stamp,
                               rows[i].tobytes() if isinstance(rows, np.ndarray) else rows[i])
            return
        self.storage.write_rows([connection.id for connection in connections], stamps, tables)
        for connection in connections:
            self.counts[connection.id] += stamps.size
        self.min_timestamp = min(int(stamps.min()), self.min_timestamp)
        self.max_timestamp = max(int(stamps.max()), self.max_timestamp)


def _table(rows, n: int):
    """``rows`` as an (n, length) uint8 table, or None when they are not n rows of one length."""
    if isinstance(rows, np.ndarray):
        return rows if rows.ndim == 2 and rows.shape[0] == n and rows.dtype == np.uint8 else None
    rows = list(rows)
    if len(rows) != n or len({len(row) for row in rows}) > 1:
        return None
    if not n:
        return np.zeros((0, 0), dtype=np.uint8)
    return np.frombuffer(b"".join(rows), dtype=np.uint8).reshape(n, -1)
