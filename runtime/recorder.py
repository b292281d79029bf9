"""The recorder: every bus message of a swarm into an MCAP file (the format: ``runtime/records.py``).

``RecordWriter`` is the file: one channel per key, chunked (lz4: cheap on the CPU the swarm needs),
a summary with indexes and statistics when it closes. It survives a kill: the MCAP writer writes
into memory and ``flush()`` (every ``FLUSH_EVERY_S`` from the recorder) hands the OS whole chunks
in one ``write``, so a SIGKILLed recorder leaves a file that ends on a record boundary and reads up
to its last flush (``records.read_samples``; mcap's own stream reader stops there with EndOfFile
where the footer would be).

``Recorder`` is the process shell: subscriptions on the swarm's keys (and the ROS 2 domain's)
into Zenoh's FIFO channels, and one thread that, every ``PUMP_EVERY_S``, takes what they hold and
writes it as one batch (``RecordWriter.write_many``: a message's own work is its decode and CDR,
its MCAP record is made with the others', ``runtime/mcap_bulk.py``). Nothing is dropped
on the way: a payload that is no wire message (or a ROS 2 type rosbags does not know) is counted
by reason and left out, since it has no schema.
"""

from __future__ import annotations

import json
import logging
import operator
import os
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import msgspec

from zenswarm.core import ros2
from zenswarm.runtime import records
from zenswarm.runtime.mcap_bulk import BulkWriter

log = logging.getLogger(__name__)

FLUSH_EVERY_S = 1.0            # what a kill may lose at most
CHUNK_BYTES = 4 << 20
FIFO_CAPACITY = 200_000        # samples held per subscription while the writer catches up (~10 s of 1,000 robots)
#: between looks at the channels: each look writes what came meanwhile as one batch (~400
#: messages at 1,000 robots and 20 Hz), and the recorder wakes 50 times a second, not 500
PUMP_EVERY_S = 0.02


_TOKEN = object()                 # a batch row that is a liveliness token's change, not data
_TIME = operator.itemgetter(2)


class _WholeWrites:
    """A stream for the MCAP writer that reaches the file only on ``flush``, in one ``os.write``."""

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
    """An MCAP recording being written: ``write_many(samples)`` (or ``write`` one), then ``close()``.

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
        self.path = Path(path)
        self._stream = _WholeWrites(self.path)
        self._mcap = BulkWriter(self._stream, chunk_size=CHUNK_BYTES, compression="lz4")
        self._mcap.start(profile=records.PROFILE, library="zenswarm")
        if metadata:
            self._mcap.add_metadata(records.METADATA, {k: json.dumps(v) for k, v in metadata.items()})
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._topics: dict[str, tuple[str, str | None]] = {}      # key -> (topic, ROS 2 type of a ROS 2 key)
        self._kinds: dict[type, tuple[Any, str]] = {}              # wire type -> (CDR packer or None, ROS 2 type)
        self._sequence: dict[int, int] = {}
        self._last_ns = 0
        self.written = 0
        self.bytes = 0
        self.skipped: Counter[str] = Counter()
        self._mcap.flush()

    def _channel(self, key: str, topic: str, ros_type: str) -> int:
        sid = self._schemas.get(ros_type)
        if sid is None:
            sid = self._schemas[ros_type] = self._mcap.register_schema(
                ros_type, records.SCHEMA_ENCODING, records.schema(ros_type).encode())
        cid = self._channels[(key, ros_type)] = self._mcap.register_channel(
            topic, records.MESSAGE_ENCODING, sid, {"key": key})
        return cid

    def _ros2(self, ros_type: str, payload: bytes, log_time_ns: int, attachment: bytes | None):
        """(CDR, publish time, sequence) of a ROS 2 sample as it travelled, or None (counted) if it has no schema."""
        store = records.typestore()
        if ros_type not in store.types:
            self.skipped[f"unknown ROS 2 type {ros_type}"] += 1
            return None
        try:    # a reader deserialises every message of a recording: so must each one here
            store.deserialize_cdr(payload, ros_type)
        except Exception:  # noqa: BLE001 - rosbags raises several kinds on bad bytes
            self.skipped[f"not a CDR {ros_type}"] += 1
            return None
        meta = ros2.read_attachment(attachment)
        return (payload, meta.source_timestamp_ns if meta else log_time_ns,
                meta.sequence_number & 0xFFFF_FFFF if meta else None)      # MCAP's sequence is 32 bits

    def write(self, key: str, payload: bytes, log_time_ns: int, attachment: bytes | None = None) -> bool:
        """Record one bus message; False (and counted in ``skipped``) if it has no schema."""
        return self.write_many([(key, payload, log_time_ns, attachment)]) == 1

    def write_many(self, samples) -> int:
        """Record bus messages in order, each ``(key, payload, log_time_ns, attachment or None)``;
        how many were recorded (the others have no schema and are counted in ``skipped``).

        One pass per message that does only what differs per message (decode, CDR, stamps), then
        one call that makes their MCAP records: the recorder hands it what arrived since its last
        look, a few thousand messages at 1,000 robots."""
        cids, seqs, logs, pubs, datas, done = [], [], [], [], [], 0
        topics, channels, sequence, kinds, last = self._topics, self._channels, self._sequence, self._kinds, self._last_ns
        decode, astuple = records.decode_any, msgspec.structs.astuple
        for key, payload, log_time_ns, attachment in samples:
            route = topics.get(key)
            if route is None:
                route = topics[key] = records.topic_of(key)
            topic, name = route
            if name is None:
                try:
                    msg = decode(payload)
                except Exception:  # noqa: BLE001 - msgspec's errors: whatever was sent, it is no wire message
                    self.skipped["not a wire message"] += 1
                    continue
                kind = type(msg)
                how = kinds.get(kind)
                if how is None:
                    how = kinds[kind] = (records.cdr_packer(kind), records.ros_type(kind))
                pack, name = how
                try:
                    data = pack(*astuple(msg)) if pack is not None else records.to_cdr(msg)
                except Exception:  # noqa: BLE001 - struct.error, rosbags', numpy's OverflowError: an int wider than int64
                    self.skipped["not representable in CDR"] += 1
                    continue
                seq, stamp = None, msg.stamp
                publish_ns = int(stamp * 1e9) if 0 <= stamp < 1e11 else log_time_ns   # NaN fails both
            else:
                got = self._ros2(name, payload, log_time_ns, attachment)
                if got is None:
                    continue
                data, publish_ns, seq = got
            # one clock for the file: receive times never go back (a sample routed just before the
            # last look's newest arrives in this look: it is stamped at that one's time)
            last = log_time_ns = max(log_time_ns, last)
            cid = channels.get((key, name))
            if cid is None:     # its channel record goes after the messages before it, as mcap's Writer puts it
                self._add(cids, seqs, logs, pubs, datas)
                done += len(datas)
                cids, seqs, logs, pubs, datas = [], [], [], [], []
                cid = self._channel(key, topic, name)
            n = sequence[cid] = sequence.get(cid, 0) + 1
            cids.append(cid)
            seqs.append(n if seq is None else seq)
            logs.append(log_time_ns)
            pubs.append(max(publish_ns, 0))
            datas.append(data)
        self._last_ns = last
        self._add(cids, seqs, logs, pubs, datas)
        return done + len(datas)

    def _add(self, cids, seqs, logs, pubs, datas) -> None:
        if not datas:
            return
        self._mcap.add_messages(cids, seqs, logs, pubs, datas)
        self.written += len(datas)
        self.bytes += sum(map(len, datas))

    def write_liveliness(self, key: str, alive: bool, log_time_ns: int) -> None:
        """Record a liveliness token appearing (``alive``) or going, on its own key."""
        self._last_ns = log_time_ns = max(log_time_ns, self._last_ns)
        cid = self._channels.get((key, records.LIVELINESS)) or self._channel(key, records.topic_of(key)[0],
                                                                            records.LIVELINESS)
        n = self._sequence[cid] = self._sequence.get(cid, 0) + 1
        self._add([cid], [n], [log_time_ns], [log_time_ns], [records.liveliness_cdr(alive)])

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
        self._look_ns = time.time_ns()    # the last look at the channels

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
        """Write what the channels hold now; how many samples that was.

        The channels' samples are merged in time order before they are written (the file's clock
        never goes back, so a sample behind one of another channel would be stamped at that one's
        time): token changes first, stamped at the look before they came, then the data, whose router
        timestamps place them before or after each change."""
        batch = []
        take = batch.append
        # a token change taken now came after the last look: stamped then, it sorts before the data the
        # router stamped after it (the sim's first frame, sent once it saw the token), not after
        since, self._look_ns = self._look_ns, time.time_ns()
        for sub in self._tokens:
            while (sample := sub.try_recv()) is not None:
                take((str(sample.key_expr), sample.kind == self._put, since, _TOKEN))
        for sub in self._subs:
            recv = sub.try_recv
            while (sample := recv()) is not None:
                ts = sample.timestamp       # NTP64 since the Unix epoch; as_nanos is a tenth of get_time's datetime
                att = sample.attachment
                take((str(sample.key_expr), sample.payload.to_bytes(),
                      ts.get_time_as_ntp64().as_nanos() if ts is not None else time.time_ns(),
                      att.to_bytes() if att is not None else None))
        if not batch:
            return 0
        batch.sort(key=_TIME)       # stable: each channel's own order stays
        run = []
        for row in batch:
            if row[3] is _TOKEN:
                self.writer.write_many(run)
                run = []
                self.writer.write_liveliness(row[0], row[1], row[2])
            else:
                run.append(row)
        self.writer.write_many(run)
        self.max_lag_s = max(self.max_lag_s, (time.time_ns() - batch[0][2]) / 1e9)
        self.received += len(batch)
        self._last_arrival = time.monotonic()
        return len(batch)

    def _drain(self) -> None:
        next_flush = time.monotonic() + FLUSH_EVERY_S
        while True:
            if not self._pump() and self._done.is_set():
                return
            if time.monotonic() >= next_flush:
                next_flush = time.monotonic() + FLUSH_EVERY_S
                self.writer.flush()
            time.sleep(PUMP_EVERY_S)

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
