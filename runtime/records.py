"""Run records in MCAP with ROS 2 schemas: what a recording holds, and how to read it back.

A recording (``zenswarm launch ... --record run.mcap``, ``runtime/recorder.py``) holds every bus
message of a run: zenswarm's own keys and the ROS 2 topics (rmw_zenoh's keys, ``core/ros2.py``).
It is an MCAP file of profile ``ros2``: schemas in ``ros2msg``, messages in ``cdr``, so rosbag2,
Foxglove and Rerun open it as they open a rosbag2 recording.

zenswarm's own messages are msgspec Structs sent as msgpack (``core/wire.py``). Each wire type gets
a ROS 2 message type derived from its Struct's fields, ``zenswarm_msgs/msg/<Struct name>``, which is
registered in a rosbags type store; rosbags writes and reads the CDR. Why derive rather than
write ``.msg`` files by hand or store msgpack as ``uint8[]``: the Struct is the one definition of a
message (a field added there is recorded at once, with no second file to forget), and every field
stays a named, typed field that Foxglove plots and rosbags deserialises. The mapping is exact both
ways, so a replay sends the original bytes again (``payload``, checked for every type in
tests/test_records.py):

    ===============================  ================  ====================================
    Struct field                     ROS 2 field       why
    ===============================  ================  ====================================
    float                            float64           msgpack floats are doubles
    int (constrained or not)         int64             msgpack ints fit
    bool, str                        bool, string
    bytes (packed batch entries)     uint8[]           the ``ENTRY`` records, as sent
    list[float], list[int]           float64[], int64[]
    float | None, int | None         float64[<=1] ...  ROS has no optional: empty is None
    dict (a density)                 string            its JSON; floats round-trip exactly (*)
    ===============================  ================  ====================================

(*) but a NaN's sign: JSON has one NaN. No receiver takes such a message (``wire.decode`` refuses
non-finite numbers), so its replay, +NaN where -NaN was sent, is refused alike.

The Struct's tag (``type`` on the wire) is the ROS type's name; ``v`` and ``stamp`` are fields.

    >>> print(msg_definition(wire.Command))
    int64 tick
    int64 id
    float64 vx_m_s
    float64 vy_m_s
    int64 v
    float64 stamp
    <BLANKLINE>
    >>> cmd = wire.Command(stamp=1.5, tick=7, id=3, vx_m_s=0.1, vy_m_s=-0.2)
    >>> cdr = to_cdr(cmd); cdr[:4].hex(), from_cdr(cdr, wire.Command) == cmd
    ('00010000', True)
    >>> claim = wire.PursuerClaim(id=2, t_s=1.0, time_to_target_s=None, active=False)
    >>> from_cdr(to_cdr(claim), wire.PursuerClaim) == claim
    True

Presence: every change of a liveliness token under ``zenswarm/<swarm>/alive/`` is recorded on the
token's key as ``zenswarm_msgs/msg/Liveliness`` (``bool alive``), so a replay declares and drops
the tokens again and a report knows who was alive when.

Topics: a zenswarm key is recorded on the topic ``/<key>`` made a valid ROS 2 name
(``core/ros2.key_topic``: a region ``1_2``, an id range ``0-49`` or an id ``3`` starts no ROS 2 name
token, so ``ros2 bag play`` refused them as they are), a ROS 2 key on its ROS topic
(``/zenswarm/robot_3/pose``); each channel's metadata keeps the exact key, which replay publishes
on (a channel without it, after a tool rewrote the file: the key read back from its topic).

    >>> topic_of("zenswarm/demo/sim/frame"), topic_of("zenswarm/demo/batch/1_2/0-49")
    (('/zenswarm/demo/sim/frame', None), ('/zenswarm/demo/batch/x1_5f2/x0_2d49', None))
    >>> topic_of("0/zenswarm/robot_3/pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3")
    ('/zenswarm/robot_3/pose', 'geometry_msgs/msg/PoseStamped')

Reading (the console's replay page, ``zenswarm replay``, ``zenswarm report run.mcap``):
``read_frames(path)`` yields ``(t, key, message)`` in recorded order, ``t`` the receive time in
seconds since the epoch, ``message`` a ``wire`` Struct for zenswarm keys and a rosbags message for
ROS 2 keys and token changes (``.alive``); ``read_samples`` yields the raw ``Sample`` (key, payload bytes as sent, times).
A recording cut by a kill is read up to its last flushed chunk.
"""

from __future__ import annotations

import json
import types
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache, lru_cache
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

import msgspec
import numpy as np

from zenswarm.core import ros2, wire
from zenswarm.core.errors import ZenswarmError

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
PACKAGE = "zenswarm_msgs"
METADATA = "zenswarm"          # the MCAP metadata record the recorder writes (scenario, domain, ...)
#: a liveliness token appearing (alive) or going, on the token's own key: presence is no bus
#: message, but the console, the viewer and the report read it
LIVELINESS = f"{PACKAGE}/msg/Liveliness"
LIVELINESS_MSG = "bool alive\n"

# ---- zenswarm's wire types as ROS 2 types ------------------------------------------------------

_PRIMITIVE = {float: "float64", int: "int64", bool: "bool", str: "string"}


def _strip(t: Any) -> Any:
    return get_args(t)[0] if get_origin(t) is Annotated else t


def _field(t: Any) -> tuple[str, str]:
    """(ROS 2 field type, conversion) of one Struct field type."""
    t = _strip(t)
    if t in _PRIMITIVE:
        return _PRIMITIVE[t], "plain"
    if t is bytes:
        return "uint8[]", "bytes"
    origin, args = get_origin(t), [_strip(a) for a in get_args(t)]
    if origin is list and args[0] in (float, int):
        return f"{_PRIMITIVE[args[0]]}[]", "list"
    if origin in (Union, types.UnionType) and len(args) == 2 and type(None) in args:
        inner = next(a for a in args if a is not type(None))
        if inner in (float, int):
            return f"{_PRIMITIVE[inner]}[<=1]", "optional"
    if origin is dict:
        return "string", "json"
    raise TypeError(f"no ROS 2 field type for {t!r}")


@cache
def _fields(kind: type[wire.Message]) -> tuple[tuple[str, str, str, type], ...]:
    """(name, ROS 2 type, conversion, numpy dtype) of every field of ``kind``, in wire order."""
    out = []
    for f in msgspec.structs.fields(kind):
        ros_type, how = _field(f.type)
        out.append((f.name, ros_type, how, np.int64 if ros_type.startswith("int64") else
                    np.uint8 if ros_type == "uint8[]" else np.float64))
    return tuple(out)


def ros_type(kind: type[wire.Message]) -> str:
    """``wire.Frame`` -> ``'zenswarm_msgs/msg/Frame'``."""
    return f"{PACKAGE}/msg/{kind.__name__}"


def msg_definition(kind: type[wire.Message]) -> str:
    """The ``.msg`` text of a wire type, one line per Struct field."""
    return "".join(f"{ros} {name}\n" for name, ros, _, _ in _fields(kind))


@cache
def typestore():
    """rosbags' Jazzy type store (ROS 2's standard types) with every wire type registered."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for kind in wire.MESSAGES:
        store.register(get_types_from_msg(msg_definition(kind), ros_type(kind)))
    store.register(get_types_from_msg(LIVELINESS_MSG, LIVELINESS))
    return store


def schema(ros_type_name: str) -> str:
    """The ``ros2msg`` schema text MCAP carries for a type: its fields, then each nested type's."""
    return typestore().generate_msgdef(ros_type_name, ros_version=2)[0]


@cache
def _direct(kind: type[wire.Message]) -> bool:
    """Can rosbags serialise the Struct itself? Its generated serialisers only read each field as an
    attribute, so a type of plain fields with a string (a clock; those of fixed-size fields alone
    take ``cdr_packer``) needs no rosbags message built first."""
    return all(how == "plain" for _, _, how, _ in _fields(kind))


@cache
def cdr_packer(kind: type[wire.Message]):
    """``pack(*msgspec.structs.astuple(msg))`` -> the CDR rosbags writes, for a type whose fields
    are all numbers (a pose, a command, a vehicle's state: the bulk of a recording); None for
    others. The layout is ``core/ros2_cdr.CdrLayout``'s, walked once from rosbags' definition of
    the type: one C call a message instead of rosbags' generated Python (tests/test_records.py
    checks the bytes against rosbags' for every such type).

    >>> cdr_packer(wire.Command)(*msgspec.structs.astuple(wire.Command(tick=1, id=2, vx_m_s=0.5, vy_m_s=0.0)))[:12].hex()
    '000100000100000000000000'
    >>> cdr_packer(wire.Frame) is None
    True
    """
    from zenswarm.core.ros2_cdr import NUMBERS, CdrLayout

    fields = _fields(kind)
    if not all(ros in NUMBERS for _, ros, _, _ in fields):
        return None
    store, name = typestore(), ros_type(kind)
    return CdrLayout(store, store.types[name](**{f: 0 for f, _, _, _ in fields})).pack    # numbers: any example


def to_cdr(msg: wire.Message) -> bytes:
    """A wire message as CDR (little-endian, with its encapsulation header), by rosbags."""
    kind = type(msg)
    pack = cdr_packer(kind)
    if pack is not None:
        return pack(*msgspec.structs.astuple(msg))
    if _direct(kind):
        return bytes(typestore().serialize_cdr(msg, ros_type(kind)))
    values = {}
    for name, _, how, dtype in _fields(kind):
        v = getattr(msg, name)
        if how == "list":
            v = np.asarray(v, dtype=dtype)
        elif how == "bytes":
            v = np.frombuffer(v, dtype=np.uint8)
        elif how == "optional":
            v = np.asarray([] if v is None else [v], dtype=dtype)
        elif how == "json":
            v = json.dumps(v)
        values[name] = v
    store = typestore()
    name = ros_type(kind)
    return bytes(store.serialize_cdr(store.types[name](**values), name))


def from_cdr(data: bytes, kind: type[wire.Message]) -> wire.Message:
    """The wire message back from its CDR (raises on bytes that are not a CDR ``kind``)."""
    ros = typestore().deserialize_cdr(data, ros_type(kind))
    values = {}
    for name, _, how, _ in _fields(kind):
        v = getattr(ros, name)
        if how == "list":
            v = v.tolist()
        elif how == "bytes":
            v = v.tobytes()
        elif how == "optional":
            v = v.tolist()[0] if len(v) else None
        elif how == "json":
            v = json.loads(v)
        values[name] = v
    return kind(**values)


_any_decoder = msgspec.msgpack.Decoder(Union[wire.MESSAGES])  # noqa: UP007 - a tuple of types
_by_ros_type = {ros_type(k): k for k in wire.MESSAGES}


def decode_any(payload: bytes) -> wire.Message:
    """Any wire message, by its tag (raises msgspec's errors on bytes that are none). The recorder
    records what was sent, so it checks the structure only, not ``wire.decode``'s version and finite
    numbers."""
    return _any_decoder.decode(payload)


def wire_type(ros_type_name: str) -> type[wire.Message] | None:
    """The wire type of ``zenswarm_msgs/msg/<Name>``, None for other types."""
    return _by_ros_type.get(ros_type_name)


# ---- topics ---------------------------------------------------------------------------------------

def liveliness_cdr(alive: bool) -> bytes:
    """A token's change as CDR: ``liveliness_cdr(True)`` when it appears, False when it goes."""
    store = typestore()
    return bytes(store.serialize_cdr(store.types[LIVELINESS](alive=bool(alive)), LIVELINESS))


@lru_cache(maxsize=1 << 16)     # the recorder asks for every message; a swarm has a few thousand keys
def topic_of(key: str) -> tuple[str, str | None]:
    """(topic, ROS 2 type or None) of a bus key: a zenswarm key as ``/<key>``; a ROS 2 data key
    (``<domain>/<topic>/<dds type>/<hash>``, ``core/ros2.data_key``) as its ROS topic and type."""
    parts = key.split("/")
    if len(parts) >= 4 and parts[0].isdigit() and "::dds_::" in parts[-2]:
        return "/" + "/".join(parts[1:-2]), ros2.ros_type_name(parts[-2])
    return ros2.key_topic(key), None


def key_of(channel) -> str:
    """The bus key of an MCAP channel: its metadata's, else read back from its topic."""
    return channel.metadata.get("key") or ros2.topic_key(channel.topic) or channel.topic.lstrip("/")


# ---- reading --------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Sample:
    """One recorded bus message: its key, the payload as it was sent, and its times (ns since the epoch)."""

    log_time_ns: int        # when the recorder received it
    publish_time_ns: int    # the sender's stamp (zenswarm messages) or source timestamp (ROS 2)
    key: str
    ros_type: str
    data: bytes             # the CDR recorded
    sequence: int

    @property
    def is_liveliness(self) -> bool:
        """A token's change (``message().alive``), not a message that travelled as data."""
        return self.ros_type == LIVELINESS

    @property
    def payload(self) -> bytes:
        """The bytes that travelled on the bus: CDR for ROS 2 keys, the msgpack re-encoded for ours."""
        kind = wire_type(self.ros_type)
        return self.data if kind is None else wire.encode(from_cdr(self.data, kind))

    def message(self):
        """A ``wire`` Struct for zenswarm keys, a rosbags message for ROS 2 keys and token changes."""
        kind = wire_type(self.ros_type)
        return from_cdr(self.data, kind) if kind is not None else typestore().deserialize_cdr(self.data, self.ros_type)


def _open(path: Path):
    path = Path(path)
    try:
        f = path.open("rb")
    except OSError as exc:
        raise ZenswarmError(f"cannot read recording {path}: {exc.strerror}") from None
    return f


def read_metadata(path: Path) -> dict[str, Any]:
    """The recorder's metadata (``scenario``, ``swarm``, ``domain``, ``density``, ...), values
    JSON-decoded; empty if there is none."""
    from mcap.records import Message, Metadata

    for record in _records(path):
        if isinstance(record, Metadata) and record.name == METADATA:
            return {k: json.loads(v) for k, v in record.metadata.items()}
        if isinstance(record, Message):     # the recorder writes it before any message
            break
    return {}


def _records(path: Path):
    """Every record of the file in order, stopping cleanly where a killed recorder's file ends."""
    from mcap.exceptions import EndOfFile
    from mcap.stream_reader import StreamReader
    from mcap.writer import MCAP0_MAGIC

    with _open(path) as f:
        if f.read(len(MCAP0_MAGIC)) != MCAP0_MAGIC:
            raise ZenswarmError(f"{path} is not an MCAP file")
        f.seek(0)
        try:
            yield from StreamReader(f).records
        except EndOfFile:       # no footer: the recorder was killed; every flushed chunk is whole
            return


def span_ns(path: Path) -> tuple[int, int, int]:
    """(first, last) receive time in ns and the message count: from the summary's statistics, or
    by reading the whole file when a kill left it none."""
    from mcap.reader import SeekingReader

    with _open(path) as f:
        try:
            stats = SeekingReader(f).get_summary().statistics
            return stats.message_start_time, stats.message_end_time, stats.message_count
        except Exception:  # noqa: BLE001 - no footer or summary (a killed recorder), or not MCAP: read it all
            pass
    first = last = count = 0
    for s in read_samples(path):
        first, last, count = first or s.log_time_ns, s.log_time_ns, count + 1
    return first, last, count


def channels(path: Path) -> list[tuple[str, str]]:
    """(key, ROS 2 type) of every channel, from the summary (or by reading the file, after a kill)."""
    from mcap.reader import SeekingReader
    from mcap.records import Channel, Schema

    with _open(path) as f:
        try:
            summary = SeekingReader(f).get_summary()
            if summary is not None:
                return [(key_of(c), summary.schemas[c.schema_id].name)
                        for c in summary.channels.values()]
        except Exception:  # noqa: BLE001 - no footer (a killed recorder): read it all below
            pass
    schemas, out = {}, []
    for record in _records(path):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            out.append((key_of(record), schemas.get(record.schema_id, "")))
    return out


def read_samples(path: Path, from_s: float | None = None, to_s: float | None = None) -> Iterator[Sample]:
    """Every recorded message in recorded order; ``from_s``/``to_s`` in seconds after the first one."""
    from mcap.records import Channel, Message, Schema

    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    t0 = None
    for record in _records(path):
        if isinstance(record, Schema):
            schemas[record.id] = record.name
        elif isinstance(record, Channel):
            channels[record.id] = (key_of(record), schemas.get(record.schema_id, ""))
        elif isinstance(record, Message):
            t0 = record.log_time if t0 is None else t0
            rel = (record.log_time - t0) / 1e9
            if from_s is not None and rel < from_s:
                continue
            if to_s is not None and rel > to_s:
                return
            key, name = channels[record.channel_id]
            yield Sample(record.log_time, record.publish_time, key, name, bytes(record.data), record.sequence)


def read_frames(path: Path, from_s: float | None = None, to_s: float | None = None) -> Iterator[tuple[float, str, Any]]:
    """``(t, key, message)`` of every recorded message in order: ``t`` the receive time (s since the
    epoch), ``message`` a ``wire`` Struct (zenswarm keys) or a rosbags message (ROS 2 keys)."""
    for s in read_samples(path, from_s, to_s):
        yield s.log_time_ns / 1e9, s.key, s.message()
