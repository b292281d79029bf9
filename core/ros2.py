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

import struct
from dataclasses import dataclass

import xxhash

__all__ = ["ADMIN_SPACE", "HUMBLE_TYPE_HASH", "Qos", "Node", "Attachment", "mangle", "demangle", "dds_type_name",
           "ros_type_name", "data_key", "data_key_sub", "qos_string", "parse_qos", "node_token", "endpoint_token",
           "graph_sub", "gid", "attachment", "read_attachment"]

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
