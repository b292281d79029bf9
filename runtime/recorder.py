"""The recorder: every bus message of a swarm into an MCAP file (the format: ``runtime/records.py``).

``RecordWriter`` is the file: one channel per key, chunked (lz4: cheap on the CPU the swarm needs),
a summary with indexes and statistics when it closes. It survives a kill: the MCAP writer writes
into memory and ``flush()`` (every ``FLUSH_EVERY_S`` from the recorder) hands the OS whole chunks
in one ``write``, so a SIGKILLed recorder leaves a file that ends on a record boundary and reads up
to its last flush (``records.read_samples``; mcap's own stream reader stops there with EndOfFile
where the footer would be).

``Recorder`` is the process shell: subscriptions on the swarm's keys (and the ROS 2 domain's)
into Zenoh's FIFO channels, and one thread that takes, converts and writes. Nothing is dropped
on the way: a payload that is no wire message (or a ROS 2 type rosbags does not know) is counted
by reason and left out, since it has no schema.
"""

from __future__ import annotations

import json
import logging
import os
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
FIFO_CAPACITY = 200_000        # samples held per subscription while the writer catches up (~10 s of 1,000 robots)
IDLE_S = 0.002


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
            try:
                data = records.to_cdr(msg)
            except Exception:  # noqa: BLE001 - rosbags' struct.error, numpy's OverflowError: an int wider than int64
                self.skipped["not representable in CDR"] += 1
                return False
            ros_type, seq = records.ros_type(type(msg)), None
            publish_ns = int(msg.stamp * 1e9) if 0 <= msg.stamp < 1e11 else log_time_ns   # NaN fails both
        else:
            store = records.typestore()
            if ros_type not in store.types:
                self.skipped[f"unknown ROS 2 type {ros_type}"] += 1
                return False
            try:    # a reader deserialises every message of a recording: so must each one here
                store.deserialize_cdr(payload, ros_type)
            except Exception:  # noqa: BLE001 - rosbags raises several kinds on bad bytes
                self.skipped[f"not a CDR {ros_type}"] += 1
                return False
            meta = ros2.read_attachment(attachment)
            data, publish_ns = payload, meta.source_timestamp_ns if meta else log_time_ns
            seq = meta.sequence_number & 0xFFFF_FFFF if meta else None      # MCAP's sequence is 32 bits
        # one clock for the file: receive times never go back (the channels are drained in turn)
        self._last_ns = log_time_ns = max(log_time_ns, self._last_ns)
        cid = self._channel(key, topic, ros_type)
        self._sequence[cid] += 1
        self._mcap.add_message(cid, log_time=log_time_ns, data=data, publish_time=max(publish_ns, 0),
                               sequence=self._sequence[cid] if seq is None else seq)
        self.written += 1
        self.bytes += len(data)
        return True

    def write_liveliness(self, key: str, alive: bool, log_time_ns: int) -> None:
        """Record a liveliness token appearing (``alive``) or going, on its own key."""
        self._last_ns = log_time_ns = max(log_time_ns, self._last_ns)
        cid = self._channel(key, records.topic_of(key)[0], records.LIVELINESS)
        self._sequence[cid] += 1
        data = records.liveliness_cdr(alive)
        self._mcap.add_message(cid, log_time=log_time_ns, data=data, publish_time=log_time_ns,
                               sequence=self._sequence[cid])
        self.written += 1
        self.bytes += len(data)

    def flush(self) -> None:
        """Finish the chunk in progress and put everything so far in the file."""
        self._mcap.flush()

    def close(self) -> None:
        """The summary (schemas, channels, statistics, chunk and message indexes), then the footer."""
        self._mcap.finish()
        self._stream.close()


class Recorder:
    """Subscribes to ``key_exprs`` on ``session`` and writes what arrives through ``writer`` until stopped.

    Samples wait in Zenoh's own FIFO channels (``FIFO_CAPACITY`` each), not in Python callbacks:
    Zenoh's receive threads then never wait for the GIL, so a writer busy converting a large
    frame, or a recorder the machine schedules late, holds the samples back instead of the
    router's queue to it filling up (where it drops). A sample's receive time is the router's
    timestamp (the hub stamps every sample it routes), else the time it is taken from the channel.
    """

    def __init__(self, session, writer: RecordWriter, key_exprs: list[str], liveliness_exprs: list[str] = ()):
        self.session, self.writer, self.key_exprs, self.liveliness_exprs = session, writer, key_exprs, liveliness_exprs
        self._subs: list = []
        self._tokens: list = []
        self._thread = threading.Thread(target=self._drain, name="recorder", daemon=True)
        self._done = threading.Event()
        self.received = 0
        self.max_lag_s = 0.0          # the longest a sample waited between the router and the file
        self._last_arrival = time.monotonic()

    def start(self) -> None:
        import zenoh

        records.typestore()    # built before the first message (~0.2 s), not while they queue
        self._put = zenoh.SampleKind.PUT
        self._subs = [self.session.declare_subscriber(k, zenoh.handlers.FifoChannel(FIFO_CAPACITY))
                      for k in self.key_exprs]
        # the tokens alive now (history), then every change
        self._tokens = [self.session.liveliness().declare_subscriber(k, zenoh.handlers.FifoChannel(FIFO_CAPACITY),
                                                                     history=True) for k in self.liveliness_exprs]
        self._thread.start()

    def _pump(self) -> int:
        """Write what the channels hold now; how many samples that was."""
        n = 0
        for sub in self._subs:
            while (sample := sub.try_recv()) is not None:
                now = time.time_ns()
                ts = sample.timestamp       # NTP64 since the Unix epoch; as_nanos is a tenth of get_time's datetime
                t_ns = ts.get_time_as_ntp64().as_nanos() if ts is not None else now
                att = sample.attachment
                self.writer.write(str(sample.key_expr), sample.payload.to_bytes(), t_ns,
                                  att.to_bytes() if att is not None else None)
                self.max_lag_s = max(self.max_lag_s, (now - t_ns) / 1e9)
                n += 1
        for sub in self._tokens:
            while (sample := sub.try_recv()) is not None:
                self.writer.write_liveliness(str(sample.key_expr), sample.kind == self._put, time.time_ns())
                n += 1
        self.received += n
        if n:
            self._last_arrival = time.monotonic()
        return n

    def _drain(self) -> None:
        next_flush = time.monotonic() + FLUSH_EVERY_S
        while True:
            if not self._pump():
                if self._done.is_set():
                    return
                time.sleep(IDLE_S)
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_EVERY_S
                self.writer.flush()

    def stop(self, quiet_s: float = 0.5, within_s: float = 2.0) -> None:
        """Keep listening until nothing has arrived for ``quiet_s`` (at most ``within_s``): what the
        others sent before they stopped may still be on its way. Then write what is queued, close."""
        deadline = time.monotonic() + within_s
        while time.monotonic() < min(deadline, self._last_arrival + quiet_s):
            time.sleep(0.05)
        self._done.set()
        self._thread.join()
        for sub in [*self._subs, *self._tokens]:
            sub.undeclare()
        self._subs = self._tokens = []
        self.writer.close()
