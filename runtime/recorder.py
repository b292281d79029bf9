"""The recorder: every bus message of a swarm into an MCAP file (the format: ``runtime/records.py``).

``RecordWriter`` is the file: one channel per key, chunked (lz4: cheap on the CPU the swarm needs),
a summary with indexes and statistics when it closes. It survives a kill: the MCAP writer writes
into memory and ``flush()`` (every ``FLUSH_EVERY_S`` from the recorder) hands the OS whole chunks
in one ``write``, so a SIGKILLed recorder leaves a file that ends on a record boundary and reads up
to its last flush (``records.read_samples``; mcap's own stream reader stops there with EndOfFile
where the footer would be).

``Recorder`` is the process shell: subscriptions on the swarm's keys (and the ROS 2 domain's)
whose callbacks only stamp and queue, and one thread that converts and writes. Nothing is dropped
on the way: a payload that is no wire message (or a ROS 2 type rosbags does not know) is counted
by reason and left out, since it has no schema.
"""

from __future__ import annotations

import json
import logging
import os
import queue
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

from zenswarm.core import ros2
from zenswarm.runtime import records

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 1.0            # what a kill may lose at most
CHUNK_BYTES = 4 << 20


class _WholeWrites:
    """A stream for mcap's Writer that reaches the file only on ``flush``, in one ``os.write``."""

    def __init__(self, path: Path):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._buf = bytearray()
        self._pos = 0

    def write(self, data) -> int:
        self._buf += data
        self._pos += len(data)
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        data, self._buf = self._buf, bytearray()
        with memoryview(data) as view:
            done = 0
            while done < len(view):
                done += os.write(self._fd, view[done:])

    def close(self) -> None:
        self.flush()
        os.close(self._fd)


class RecordWriter:
    """An MCAP recording being written: ``write(key, payload, log_time_ns)``, then ``close()``.

    >>> import tempfile
    >>> from zenswarm.core import wire
    >>> path = Path(tempfile.mkdtemp()) / "r.mcap"
    >>> w = RecordWriter(path, {"swarm": "demo"})
    >>> w.write("zenswarm/demo/agent/3/cmd", wire.encode(wire.Command(tick=1, id=3, vx_m_s=0.1, vy_m_s=0.0)), 10)
    True
    >>> w.write("zenswarm/demo/agent/3/cmd", b"garbage", 11), dict(w.skipped)
    (False, {'not a wire message': 1})
    >>> w.close()
    >>> [(s.key, s.message().vx_m_s) for s in records.read_samples(path)], records.read_metadata(path)
    ([('zenswarm/demo/agent/3/cmd', 0.1)], {'swarm': 'demo'})
    """

    def __init__(self, path: Path, metadata: dict[str, Any] | None = None):
        from mcap.writer import CompressionType, Writer

        self.path = Path(path)
        self._stream = _WholeWrites(self.path)
        self._mcap = Writer(self._stream, chunk_size=CHUNK_BYTES, compression=CompressionType.LZ4)
        self._mcap.start(profile=records.PROFILE, library="zenswarm")
        if metadata:
            self._mcap.add_metadata(records.METADATA, {k: json.dumps(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._sequence: Counter[int] = Counter()
        self._last_ns = 0
        self.written = 0
        self.bytes = 0
        self.skipped: Counter[str] = Counter()
        self._mcap.flush()

    def _channel(self, key: str, topic: str, ros_type: str) -> int:
        cid = self._channels.get((key, ros_type))
        if cid is None:
            sid = self._schemas.get(ros_type)
            if sid is None:
                sid = self._schemas[ros_type] = self._mcap.register_schema(
                    ros_type, records.SCHEMA_ENCODING, records.schema(ros_type).encode())
            cid = self._channels[(key, ros_type)] = self._mcap.register_channel(
                topic, records.MESSAGE_ENCODING, sid, {"key": key})
        return cid

    def write(self, key: str, payload: bytes, log_time_ns: int, attachment: bytes | None = None) -> bool:
        """Record one bus message; False (and counted in ``skipped``) if it has no schema."""
        topic, ros_type = records.topic_of(key)
        if ros_type is None:
            try:
                msg = records.decode_any(payload)
            except Exception:  # noqa: BLE001 - msgspec's errors: whatever was sent, it is no wire message
                self.skipped["not a wire message"] += 1
                return False
            ros_type, data, publish_ns, seq = records.ros_type(type(msg)), records.to_cdr(msg), int(msg.stamp * 1e9), None
        else:
            if ros_type not in records.typestore().types:
                self.skipped[f"unknown ROS 2 type {ros_type}"] += 1
                return False
            meta = ros2.read_attachment(attachment)
            data, publish_ns = payload, meta.source_timestamp_ns if meta else log_time_ns
            seq = meta.sequence_number if meta else None
        # one clock for the file: receive times never go back (callbacks run on several threads)
        self._last_ns = log_time_ns = max(log_time_ns, self._last_ns)
        cid = self._channel(key, topic, ros_type)
        self._sequence[cid] += 1
        self._mcap.add_message(cid, log_time=log_time_ns, data=data, publish_time=max(publish_ns, 0),
                               sequence=self._sequence[cid] if seq is None else seq)
        self.written += 1
        self.bytes += len(data)
        return True

    def flush(self) -> None:
        """Finish the chunk in progress and put everything so far in the file."""
        self._mcap.flush()

    def close(self) -> None:
        """The summary (schemas, channels, statistics, chunk and message indexes), then the footer."""
        self._mcap.finish()
        self._stream.close()


class Recorder:
    """Subscribes to ``keys`` on ``session`` and writes what arrives through ``writer`` until stopped."""

    def __init__(self, session, writer: RecordWriter, key_exprs: list[str]):
        self.session, self.writer, self.key_exprs = session, writer, key_exprs
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._subs: list = []
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._done = threading.Event()
        self.received = 0
        self.max_backlog = 0

    def _on_sample(self, sample) -> None:
        att = sample.attachment
        self._queue.put((time.time_ns(), str(sample.key_expr), sample.payload.to_bytes(),
                         att.to_bytes() if att is not None else None))

    def start(self) -> None:
        records.typestore()    # built before the first message (~0.2 s), not while they queue
        self._thread.start()
        self._subs = [self.session.declare_subscriber(k, self._on_sample) for k in self.key_exprs]

    def _drain(self) -> None:
        next_flush = time.monotonic() + FLUSH_EVERY_S
        while not (self._done.is_set() and self._queue.empty()):
            try:
                item = self._queue.get(timeout=0.1)
            except queue.Empty:
                item = None
            if item is not None:
                self.received += 1
                self.writer.write(item[1], item[2], item[0], item[3])
                self.max_backlog = max(self.max_backlog, self._queue.qsize())
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_EVERY_S
                self.writer.flush()

    def stop(self, drain_s: float = 0.3) -> None:
        """Stop listening (after ``drain_s`` for what is still on its way), write what is queued, close."""
        time.sleep(drain_s)
        for sub in self._subs:
            sub.undeclare()
        self._subs = []
        self._done.set()
        self._thread.join()
        self.writer.close()
