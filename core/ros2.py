"""rmw_zenoh's wire formats: data keys, liveliness tokens, the QoS string, GIDs and the attachment.

ROS 2's Zenoh middleware (rmw_zenoh, https://github.com/ros2/rmw_zenoh) is the spec: each format
below is built by one function whose docstring names the source file it follows. The formats are
those of rmw_zenoh 0.2.4 and later on Jazzy and of its main branch (Kilted, Rolling); the reader
of attachments also takes the layout of Jazzy releases up to 0.2.3. Types, CDR and RIHS01 hashes
are not here: they come from rosbags (``core/ros2_types.py``).

A publisher of robot 3's pose, in the swarm's namespace, on domain 0:

    >>> h = "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
    >>> data_key(0, "/zenswarm/robot_3/pose", dds_type_name("geometry_msgs/msg/PoseStamped"), h)
    '0/zenswarm/robot_3/pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8'
    >>> node = Node(domain_id=0, zid="a1b2", nid=0, namespace="/zenswarm", name="sim")
    >>> node_token(node)
    '@ros2_lv/0/a1b2/0/0/NN/%/%zenswarm/sim'
    >>> endpoint_token(node, 1, "MP", "/zenswarm/robot_3/pose", "geometry_msgs/msg/PoseStamped", h, Qos())
    '@ros2_lv/0/a1b2/0/1/MP/%/%zenswarm/sim/%zenswarm%robot_3%pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8/::,10:,:,:,,'

Every sample carries the publisher's attachment (rmw_zenoh's subscribers drop samples without):

    >>> gid = bytes(range(16))
    >>> a = attachment(7, 1_700_000_000_000_000_000, gid); len(a), a[16], a[17:] == gid
    (33, 16, True)
    >>> read_attachment(a)
    Attachment(sequence_number=7, source_timestamp_ns=1700000000000000000, gid=b'\\x00\\x01\\x02\\x03\\x04\\x05\\x06\\x07\\x08\\t\\n\\x0b\\x0c\\r\\x0e\\x0f')
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass

import xxhash

__all__ = ["ADMIN_SPACE", "HUMBLE_TYPE_HASH", "TOPIC_MAX_LENGTH", "Qos", "Node", "Attachment", "mangle", "demangle",
           "dds_type_name", "ros_type_name", "data_key", "data_key_sub", "qos_string", "parse_qos", "node_token",
           "endpoint_token", "graph_sub", "gid", "attachment", "read_attachment", "topic_name_problem", "key_topic",
           "topic_key"]

#: The liveliness admin space (liveliness_utils.cpp ``ADMIN_SPACE``).
ADMIN_SPACE = "@ros2_lv"
#: The type hash Humble's rmw_zenoh writes in keys and tokens (Humble has no RIHS01 type hashes).
HUMBLE_TYPE_HASH = "TypeHashNotSupported"
#: The entity kinds of a token (liveliness_utils.cpp ``entity_to_str``).
ENTITY_KINDS = ("NN", "MP", "MS", "SS", "SC")
#: rmw/types.h: RMW_DURATION_INFINITE as (sec, nsec).
INFINITE = (9223372036, 854775807)

# rmw/types.h enum values, by the names the scenario and the code use
RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2}
DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2}
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2}
LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_topic": 3}


@dataclass(frozen=True)
class Qos:
    """A ROS 2 QoS profile. The defaults are rclcpp's for a publisher (reliable, volatile, keep
    last 10), after rmw_zenoh fills the "default" durations with its own (infinite, ``qos.cpp``)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10
    deadline: tuple[int, int] = INFINITE
    lifespan: tuple[int, int] = INFINITE
    liveliness: str = "automatic"
    lease: tuple[int, int] = INFINITE


#: rmw_zenoh's default profile (``rmw_zenoh_cpp/src/detail/qos.cpp``, ``QoS::QoS``): the QoS
#: string leaves every field that equals it empty.
RMW_ZENOH_DEFAULT = Qos(depth=42)


def mangle(name: str) -> str:
    """A name as one key chunk: '/' becomes '%' (liveliness_utils.cpp ``mangle_name``); an empty
    name is '%' too, since a key has no empty chunks (rcl gives "/" for the root namespace).

    >>> mangle("/zenswarm/robot_3/pose"), mangle("/"), mangle(""), mangle("sim")
    ('%zenswarm%robot_3%pose', '%', '%', 'sim')
    """
    return name.replace("/", "%") or "%"


def demangle(chunk: str) -> str:
    """The inverse of ``mangle`` (liveliness_utils.cpp ``demangle_name``).

    >>> demangle("%zenswarm%robot_3%pose"), demangle("%")
    ('/zenswarm/robot_3/pose', '/')
    """
    return chunk.replace("%", "/")


def dds_type_name(ros_type: str) -> str:
    """The type as rmw_zenoh names it in keys and tokens: the DDS-style name of its type support
    (``rmw_zenoh_cpp/src/detail/type_support_common.cpp``, ``_create_type_name``).

    >>> dds_type_name("geometry_msgs/msg/Twist")
    'geometry_msgs::msg::dds_::Twist_'
    """
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def ros_type_name(dds_type: str) -> str:
    """The ROS name back from the DDS-style one (graph_cache.cpp ``_demangle_if_ros_type``).

    >>> ros_type_name("geometry_msgs::msg::dds_::Twist_")
    'geometry_msgs/msg/Twist'
    """
    pkg, kind, _, name = dds_type.split("::")
    return f"{pkg}/{kind}/{name.removesuffix('_')}"


def data_key(domain_id: int, topic: str, dds_type: str, type_hash: str) -> str:
    """The key a topic's samples travel on: ``<domain>/<topic without slashes at its ends>/<type>/<hash>``
    (liveliness_utils.cpp, ``TopicInfo::TopicInfo``, which strips the slashes)."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type}/{type_hash}"


def data_key_sub(domain_id: int, topic: str, dds_type: str) -> str:
    """A subscription to a topic whatever its type hash, so Jazzy's RIHS01 and Humble's placeholder
    publishers both reach it.

    >>> data_key_sub(0, "/clicked_point", "geometry_msgs::msg::dds_::PointStamped_")
    '0/clicked_point/geometry_msgs::msg::dds_::PointStamped_/*'
    """
    return data_key(domain_id, topic, dds_type, "*")


def _duration(value: tuple[int, int], default: tuple[int, int]) -> tuple[str, str]:
    return tuple("" if v == d else str(v) for v, d in zip(value, default))


def qos_string(qos: Qos) -> str:
    """The token's QoS chunk, ``reliability:durability:history,depth:deadline_s,deadline_ns:
    lifespan_s,lifespan_ns:liveliness,lease_s,lease_ns`` with rmw/types.h enum values, each left
    empty where it equals rmw_zenoh's default (liveliness_utils.cpp ``qos_to_keyexpr``,
    defaults from ``qos.cpp``).

    >>> qos_string(Qos()), qos_string(Qos(reliability="best_effort", durability="transient_local", depth=1))
    ('::,10:,:,:,,', '2:1:,1:,:,:,,')
    >>> qos_string(Qos(history="keep_all", deadline=(1, 500)))
    '::2,10:1,500:,:,,'
    """
    d = RMW_ZENOH_DEFAULT

    def enum(table: dict[str, int], value: str, default: str) -> str:
        return "" if value == default else str(table[value])

    return ":".join([
        enum(RELIABILITY, qos.reliability, d.reliability),
        enum(DURABILITY, qos.durability, d.durability),
        ",".join([enum(HISTORY, qos.history, d.history), "" if qos.depth == d.depth else str(qos.depth)]),
        ",".join(_duration(qos.deadline, d.deadline)),
        ",".join(_duration(qos.lifespan, d.lifespan)),
        ",".join([enum(LIVELINESS, qos.liveliness, d.liveliness), *_duration(qos.lease, d.lease)]),
    ])


def parse_qos(text: str) -> Qos | None:
    """The profile a QoS chunk states (liveliness_utils.cpp ``keyexpr_to_qos``); None if malformed.

    >>> parse_qos("::,10:,:,:,,") == Qos(), parse_qos("2:1:,1:,:,:,,").reliability, parse_qos("1:2")
    (True, 'best_effort', None)
    """
    parts = text.split(":")
    if len(parts) != 6:
        return None
    hist, deadline, lifespan, live = (p.split(",") for p in parts[2:])
    if (len(hist), len(deadline), len(lifespan), len(live)) != (2, 2, 2, 3):
        return None
    d = RMW_ZENOH_DEFAULT

    def enum(table: dict[str, int], value: str, default: str) -> str:
        names = {v: k for k, v in table.items()}
        return default if value == "" else names[int(value)]

    def num(value: str, default: int) -> int:
        return default if value == "" else int(value)

    try:
        return Qos(reliability=enum(RELIABILITY, parts[0], d.reliability),
                   durability=enum(DURABILITY, parts[1], d.durability),
                   history=enum(HISTORY, hist[0], d.history), depth=num(hist[1], d.depth),
                   deadline=(num(deadline[0], d.deadline[0]), num(deadline[1], d.deadline[1])),
                   lifespan=(num(lifespan[0], d.lifespan[0]), num(lifespan[1], d.lifespan[1])),
                   liveliness=enum(LIVELINESS, live[0], d.liveliness),
                   lease=(num(live[1], d.lease[0]), num(live[2], d.lease[1])))
    except (KeyError, ValueError):
        return None


@dataclass(frozen=True)
class Node:
    """One ROS 2 node: its domain, its session's Zenoh id, its id within the session (rmw_zenoh
    numbers nodes and entities from one counter per context), namespace, name and enclave."""

    domain_id: int
    zid: str
    nid: int
    namespace: str
    name: str
    enclave: str = "/"


def node_token(node: Node) -> str:
    """A node's liveliness token, ``@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<namespace>/<name>``
    (liveliness_utils.cpp ``Entity::Entity``: a node is an entity whose id is its node id)."""
    return "/".join([ADMIN_SPACE, str(node.domain_id), node.zid, str(node.nid), str(node.nid), "NN",
                     mangle(node.enclave), mangle(node.namespace), mangle(node.name)])


def endpoint_token(node: Node, eid: int, kind: str, topic: str, ros_type: str, type_hash: str, qos: Qos) -> str:
    """A publisher's (``MP``) or subscription's (``MS``) token: the node's chunks with its own id,
    then ``<topic>/<type>/<hash>/<qos>`` (liveliness_utils.cpp ``Entity::Entity``)."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"endpoint kind must be MP or MS, got {kind!r}")
    return "/".join([ADMIN_SPACE, str(node.domain_id), node.zid, str(node.nid), str(eid), kind,
                     mangle(node.enclave), mangle(node.namespace), mangle(node.name), mangle(topic),
                     dds_type_name(ros_type), mangle(type_hash), qos_string(qos)])


def graph_sub(domain_id: int) -> str:
    """What a graph cache subscribes to (liveliness_utils.cpp ``subscription_token``).

    >>> graph_sub(0)
    '@ros2_lv/0/**'
    """
    return f"{ADMIN_SPACE}/{domain_id}/**"


def gid(token: str) -> bytes:
    """An entity's 16-byte GID: the XXH3-128 of its token string, low 64 bits then high 64 bits,
    each in the machine's (little-endian) order (liveliness_utils.cpp ``Entity::Entity``, which
    memcpys ``low64`` then ``high64`` of ``simplified_XXH3_128bits``).

    >>> gid("").hex()        # XXH3-128 of nothing is 99aa06d3014798d8 6001c324468d497f
    '7f498d4624c30160d8984701d306aa99'
    """
    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(16, "little")


@dataclass(frozen=True)
class Attachment:
    sequence_number: int
    source_timestamp_ns: int
    gid: bytes


_ATTACHMENT = struct.Struct("<qqB16s")
_OLD_KEYS = (b"sequence_number", b"source_timestamp", b"source_gid")


def attachment(sequence_number: int, source_timestamp_ns: int, gid16: bytes) -> bytes:
    """A sample's attachment: int64 LE sequence number, int64 LE source timestamp (ns), then the
    16-byte GID as a zenoh-ext serialised sequence (its length, 0x10, as one LEB128 byte, then the
    bytes) (attachment_helpers.cpp ``AttachmentData::serialize_to_zbytes``)."""
    return _ATTACHMENT.pack(sequence_number, source_timestamp_ns, 16, gid16)


def _old_attachment(data: bytes) -> Attachment | None:
    """Jazzy up to 0.2.3: each field preceded by its name as a zenoh-ext string (one LEB128 length
    byte, then the text): "sequence_number" int64, "source_timestamp" int64, "source_gid" 16 bytes."""
    at, values = 0, []
    for name, size in zip(_OLD_KEYS, (8, 8, 17)):
        if data[at:at + 1 + len(name)] != bytes([len(name)]) + name:
            return None
        at += 1 + len(name)
        values.append(data[at:at + size])
        at += size
    if at != len(data) or values[2][0] != 16:
        return None
    return Attachment(int.from_bytes(values[0], "little", signed=True),
                      int.from_bytes(values[1], "little", signed=True), values[2][1:])


def read_attachment(data: bytes | None) -> Attachment | None:
    """A sample's attachment in either layout (the 33-byte one, or Jazzy <= 0.2.3's named fields);
    None if it is neither (attachment_helpers.cpp ``AttachmentData::AttachmentData(bytes)``)."""
    if data is None:
        return None
    data = bytes(data)
    if len(data) == _ATTACHMENT.size:
        seq, stamp, n, g = _ATTACHMENT.unpack(data)
        return Attachment(seq, stamp, g) if n == 16 else None
    return _old_attachment(data)


# ---- ROS 2 names for zenswarm's keys ---------------------------------------------------------------

#: rmw/validate_full_topic_name.h ``RMW_TOPIC_MAX_NAME_LENGTH``: 255 less 8 kept for DDS prefixes
TOPIC_MAX_LENGTH = 255 - 8


def topic_name_problem(name: str) -> str | None:
    """Why ``name`` is no valid fully qualified ROS 2 topic name, or None if it is one: the checks of
    rmw's ``rmw_validate_full_topic_name`` (rmw/src/validate_full_topic_name.c), in its order and
    with its messages, which rcl runs on every name a publisher or subscription is created with.

    >>> topic_name_problem("/zenswarm/robot_3/pose") is None
    True
    >>> [topic_name_problem(n) for n in ("zenswarm/x", "/a/", "/a-b", "/a//b", "/zenswarm/demo/batch/1_2")]
    ["topic name must be absolute, it must lead with a '/'", "topic name must not end with a '/'", \
"topic name must not contain characters other than alphanumerics, '_', or '/'", \
"topic name must not contain repeated '/'", 'topic name must not have a token that starts with a number']
    """
    if not name:
        return "topic name must not be empty"
    if name[0] != "/":
        return "topic name must be absolute, it must lead with a '/'"
    if name[-1] == "/":
        return "topic name must not end with a '/'"
    if not re.fullmatch(r"[A-Za-z0-9_/]*", name):
        return "topic name must not contain characters other than alphanumerics, '_', or '/'"
    if "//" in name:
        return "topic name must not contain repeated '/'"
    if re.search(r"/[0-9]", name):
        return "topic name must not have a token that starts with a number"
    if len(name) > TOPIC_MAX_LENGTH:
        return f"topic length should not exceed '{TOPIC_MAX_LENGTH}'"
    return None


#: a chunk kept as it is: a name token by the ROS 2 names design (ros2/design, articles/
#: 140_topic_and_service_name_mapping.md, "Name Tokens": letters, digits and *single* underscores,
#: not starting with a digit), and stricter: starting with a letter (a leading '_' hides a topic
#: from ``ros2 topic list`` and ``ros2 bag record``), no '_' at its end, and not starting with the
#: escape letter
_PLAIN_TOKEN = re.compile(r"[A-Za-wyzA-Z][A-Za-z0-9]*(?:_[A-Za-z0-9]+)*")
_ESCAPE = "x"
_HEX = "0123456789abcdef"
_ALNUM = frozenset(b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789")
#: the last token of a name shortened to TOPIC_MAX_LENGTH: an escape no chunk encodes to
#: ('_' then 'h', not two hex digits), then the key's 64-bit hash
_HASHED = "x_h"


def _token(chunk: str) -> str:
    if _PLAIN_TOKEN.fullmatch(chunk):
        return chunk
    return _ESCAPE + "".join(chr(b) if b in _ALNUM else f"_{b:02x}" for b in chunk.encode())


def _chunk(token: str) -> str | None:
    if not token.startswith(_ESCAPE):
        return token if _PLAIN_TOKEN.fullmatch(token) else None
    out, at, body = bytearray(), 0, token[1:].encode()
    while at < len(body):
        if body[at] in _ALNUM:
            out.append(body[at])
            at += 1
        elif body[at:at + 1] == b"_" and len(body) >= at + 3 and all(c in _HEX.encode() for c in body[at + 1:at + 3]):
            out.append(int(body[at + 1:at + 3], 16))
            at += 3
        else:
            return None
    try:
        return out.decode()
    except UnicodeDecodeError:
        return None


def key_topic(key: str) -> str:
    """The ROS 2 topic a zenswarm key is recorded on (MCAP channels, ``runtime/recorder.py``):
    ``/<key>``, each chunk that is no safe name token (``topic_name_problem``; region chunks
    ``1_2``, id ranges ``0-49``, ids ``3``) written as ``x`` and its UTF-8 bytes, letters and digits
    as they are and every other byte as ``_`` and two hex digits. A chunk starting with ``x`` is
    escaped too, so ``topic_key`` reads every name back. A name longer than ROS 2 allows keeps its
    first tokens and ends in ``x_h`` and the key's XXH3-64 (read back from the channel's metadata).

    >>> key_topic("zenswarm/demo/sim/frame"), key_topic("zenswarm/demo/batch/1_2/0-49")
    ('/zenswarm/demo/sim/frame', '/zenswarm/demo/batch/x1_5f2/x0_2d49')
    >>> key_topic("zenswarm/demo/agent/3/state/1_2"), key_topic("zenswarm/my-swarm/alive/agent/x7")
    ('/zenswarm/demo/agent/x3/state/x1_5f2', '/zenswarm/xmy_2dswarm/alive/agent/xx7')
    >>> topic_key('/zenswarm/demo/batch/x1_5f2/x0_2d49'), topic_key("/zenswarm/robot_3/pose")
    ('zenswarm/demo/batch/1_2/0-49', 'zenswarm/robot_3/pose')
    """
    name = "/" + "/".join(_token(c) for c in key.split("/"))
    if len(name) <= TOPIC_MAX_LENGTH:
        return name
    tail = f"/{_HASHED}{xxhash.xxh3_64_hexdigest(key.encode())}"
    head = name[:TOPIC_MAX_LENGTH - len(tail)].rstrip("_/")
    return head + tail


def topic_key(topic: str) -> str | None:
    """The key ``key_topic`` wrote as ``topic``; None for a name it does not write (or a shortened one)."""
    if not topic.startswith("/"):
        return None
    chunks = [_chunk(t) for t in topic[1:].split("/")]
    return None if any(c is None for c in chunks) else "/".join(chunks)
