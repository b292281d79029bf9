"""An MCAP writer that takes messages in bulk, writing what ``mcap.writer.Writer`` writes, byte for byte.

mcap's Writer (1.6) builds each Message record field by field in Python (seven ``struct.pack``
calls, two seeks, a ``Message`` and its index entry): half the recorder's CPU per message at
1,000 robots. Here a batch of messages becomes one packed numpy array of record headers, joined
with the payloads in one call, and each chunk's message indexes are built from arrays. Everything
else (header, schemas, channels, metadata, chunks, chunk indexes, statistics, summary offsets,
footer) is written by mcap's own record classes, and the chunking follows the Writer's rule (a
chunk ends after the message that takes it past ``chunk_size``), so a file is the same bytes as
mcap's Writer makes of the same calls (tests/test_mcap_bulk.py checks that on random runs, and
mcap's reader and rosbags read them back).

Only what the recorder uses: chunked, lz4 or no compression, every index, CRCs of chunks and
summary, no attachments (their index group is written empty, as mcap's Writer does).

    >>> import io
    >>> w = BulkWriter(io.BytesIO(), chunk_size=1 << 20)
    >>> w.start("ros2", "zenswarm")
    >>> sid = w.register_schema("std_msgs/msg/Empty", "ros2msg", b"")
    >>> cid = w.register_channel("/a", "cdr", sid, {})
    >>> w.add_messages([cid, cid], [1, 2], [10, 20], [10, 20], [b"x", b"yz"])
    >>> w.finish()
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence
from typing import IO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

#: a Message record's opcode, length and fixed fields, packed as MCAP lays them out (31 bytes)
_MESSAGE_HEAD = np.dtype([("op", "u1"), ("len", "<u8"), ("channel", "<u2"), ("sequence", "<u4"),
                          ("log_time", "<u8"), ("publish_time", "<u8")])
_INDEX_HEAD = struct.Struct("<BQHI")        # a MessageIndex record: opcode, length, channel, array bytes


def _compressor(compression: str):
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.compress
    if compression == "":
        return None
    raise ValueError(f"compression must be 'lz4' or '', got {compression!r}")


class BulkWriter:
    """``start``, ``register_schema``/``register_channel``/``add_metadata``, ``add_messages`` (many at
    once), ``flush`` (ends the chunk in progress), ``finish``; the same calls as mcap's Writer."""

    def __init__(self, stream: IO[bytes], chunk_size: int = 1 << 20, compression: str = "lz4"):
        self._stream = stream
        self._pos = 0                   # bytes handed to the stream
        self._chunk_size = chunk_size
        self._compression = compression
        self._compress = _compressor(compression)
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._channel_counts: dict[int, int] = {}   # in order of each channel's first message, as mcap's
        self._message_count = 0
        self._start_time = self._end_time = 0
        self._new_chunk()

    # ---- the chunk in progress ----

    def _new_chunk(self) -> None:
        self._parts: list[bytes] = []       # the chunk's records, uncompressed
        self._chunk_len = 0
        self._index: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []   # (channel, log time, offset) per batch
        self._chunk_messages = 0

    def _put(self, data: bytes) -> None:
        self._stream.write(data)
        self._pos += len(data)

    def _record(self, record) -> bytes:
        b = RecordBuilder()
        record.write(b)
        return b.end()

    def _into_chunk(self, data: bytes) -> None:
        self._parts.append(data)
        self._chunk_len += len(data)
        if self._chunk_len > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        if self._chunk_messages == 0:       # schemas and channels alone wait for a message
            return
        data = b"".join(self._parts)
        channel, log_time, offset = (np.concatenate(a) for a in zip(*self._index))
        compressed = self._compress(data) if self._compress else data
        chunk = Chunk(compression=self._compression, data=compressed,
                      message_start_time=int(log_time.min()), message_end_time=int(log_time.max()),
                      uncompressed_crc=zlib.crc32(data), uncompressed_size=len(data))
        start = self._pos
        record = self._record(chunk)
        self._put(record)
        index = ChunkIndex(message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
                           chunk_start_offset=start, chunk_length=len(record), message_index_offsets={},
                           message_index_length=0, compression=self._compression,
                           compressed_size=len(compressed), uncompressed_size=len(data))
        # one MessageIndex per channel, channels in order of their first message in the chunk,
        # entries (log time, offset) in arrival order: a stable sort by channel groups them
        order = np.argsort(channel, kind="stable")
        ids, first, counts = np.unique(channel[order], return_index=True, return_counts=True)
        entries = np.empty((len(channel), 2), "<u8")
        entries[:, 0], entries[:, 1] = log_time[order], offset[order]
        by_arrival = np.argsort(order[first], kind="stable")
        out, at = [], self._pos
        for k in by_arrival:
            cid, lo, n = int(ids[k]), int(first[k]), int(counts[k])
            index.message_index_offsets[cid] = at
            rec = _INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n, cid, 16 * n) + entries[lo:lo + n].tobytes()
            out.append(rec)
            at += len(rec)
        index.message_index_length = at - self._pos
        self._put(b"".join(out))
        self._chunk_indexes.append(index)
        self._new_chunk()

    # ---- mcap Writer's calls ----

    def start(self, profile: str = "", library: str = "") -> None:
        self._put(MCAP0_MAGIC)
        self._put(self._record(Header(profile, library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._into_chunk(self._record(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int, metadata: dict[str, str]) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=metadata)
        self._channels.append(channel)
        self._into_chunk(self._record(channel))
        return channel.id

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = self._record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._pos, length=len(record), name=name))
        self._put(record)

    def add_messages(self, channel_ids: Sequence[int], sequences: Sequence[int], log_times: Sequence[int],
                     publish_times: Sequence[int], datas: Sequence[bytes]) -> None:
        """Messages in order: the i-th of each list is one message (times in ns, sequence 32 bits)."""
        n = len(datas)
        if n == 0:
            return
        head = np.empty(n, _MESSAGE_HEAD)
        head["op"] = Opcode.MESSAGE
        sizes = np.fromiter(map(len, datas), np.int64, n)
        head["len"] = sizes + 22
        head["channel"], head["sequence"] = channel_ids, sequences
        head["log_time"], head["publish_time"] = log_times, publish_times
        self._count(head["channel"], head["log_time"])
        ends = np.cumsum(sizes + 31)
        done = 0
        while done < n:
            # mcap's rule: the chunk ends after the message that takes it past chunk_size
            over = np.flatnonzero(self._chunk_len + ends[done:] - (ends[done - 1] if done else 0) > self._chunk_size)
            stop = n if len(over) == 0 else done + int(over[0]) + 1
            self._add(head[done:stop], datas[done:stop], ends[done:stop] - (ends[done - 1] if done else 0))
            done = stop
            if self._chunk_len > self._chunk_size:
                self._finish_chunk()

    def _add(self, head: np.ndarray, datas: Sequence[bytes], ends: np.ndarray) -> None:
        heads = memoryview(head.tobytes())
        self._parts.append(b"".join([p for i, d in enumerate(datas) for p in (heads[31 * i:31 * i + 31], d)]))
        offsets = self._chunk_len + ends - (head["len"].astype(np.int64) + 9)
        self._index.append((head["channel"].copy(), head["log_time"].copy(), offsets.astype("<u8")))
        self._chunk_len += int(ends[-1])
        self._chunk_messages += len(head)

    def _count(self, channel: np.ndarray, log_time: np.ndarray) -> None:
        ids, first, counts = np.unique(channel, return_index=True, return_counts=True)
        for k in np.argsort(first, kind="stable"):
            cid = int(ids[k])
            self._channel_counts[cid] = self._channel_counts.get(cid, 0) + int(counts[k])
        lo, hi = int(log_time.min()), int(log_time.max())
        self._start_time = lo if self._message_count == 0 else min(self._start_time, lo)
        self._end_time = max(self._end_time, hi)
        self._message_count += len(channel)

    def flush(self) -> None:
        """End the chunk in progress (if it holds a message) and hand everything to the stream."""
        self._finish_chunk()
        self._stream.flush()

    def finish(self) -> None:
        """The summary (schemas, channels, statistics, chunk/attachment/metadata indexes, their
        offsets), the footer and the closing magic; the stream stays open."""
        self._finish_chunk()
        self._put(self._record(DataEnd(0)))
        summary_start = self._pos
        stats = Statistics(attachment_count=0, channel_count=len(self._channels),
                           channel_message_counts=self._channel_counts, chunk_count=len(self._chunk_indexes),
                           message_count=self._message_count, metadata_count=len(self._metadata_indexes),
                           message_start_time=self._start_time, message_end_time=self._end_time,
                           schema_count=len(self._schemas))
        groups = [(Opcode.SCHEMA, self._schemas), (Opcode.CHANNEL, self._channels), (Opcode.STATISTICS, [stats]),
                  (Opcode.CHUNK_INDEX, self._chunk_indexes), (Opcode.ATTACHMENT_INDEX, []),
                  (Opcode.METADATA_INDEX, self._metadata_indexes)]
        summary = RecordBuilder()
        offsets = []
        for opcode, group in groups:
            start = summary.count
            for record in group:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))
        offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offset_start), zlib.crc32(data))
        self._put(data)
        self._put(self._record(Footer(summary_start=summary_start, summary_offset_start=offset_start,
                                      summary_crc=crc)))
        self._put(MCAP0_MAGIC)
