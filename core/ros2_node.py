"""A zenswarm process as ROS 2 nodes: rmw_zenoh's entities over the process's own Zenoh session.

As in rmw_zenoh, one session (a ROS 2 "context") holds any number of nodes, and one counter
numbers its nodes and entities (``rmw_context_impl_s.cpp``, ``get_next_entity_id``). A node is a
liveliness token; a publisher is a Zenoh publisher on its data key plus a token, and stamps every
sample with the attachment (sequence number, source time, its GID); a subscription is a Zenoh
subscriber on the topic's key (any type hash) plus a token. The formats are ``core/ros2.py``'s,
the types and CDR ``core/ros2_types.py``'s. Thin shell: nothing here decides anything.

    participant = Ros2Participant(session, settings)            # settings: Ros2Settings
    sim = participant.node("sim")
    pose = sim.publisher("/zenswarm/robot_3/pose", "geometry_msgs/msg/PoseStamped")
    pose.publish(message)                                        # a rosbags message of that type
    sim.subscription("/clicked_point", ("geometry_msgs/msg/PointStamped",), on_point)
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from zenswarm.core import ros2
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.ros2_types import Ros2Types

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Ros2Settings:
    """What a process needs to speak ROS 2: the scenario's [ros2] table, resolved."""
    domain_id: int
    namespace: str
    distro: str

    @classmethod
    def of(cls, spec) -> Ros2Settings | None:
        """From a ``Ros2Spec``; None when the table is off."""
        from zenswarm.core.scenario_ros2 import domain_id

        return cls(domain_id(spec), spec.namespace, spec.distro) if spec.enabled else None

    def topic(self, *parts: str) -> str:
        """A topic under the swarm's namespace: ``topic("robot_3", "pose")`` -> /zenswarm/robot_3/pose."""
        return "/".join([self.namespace.rstrip("/"), *parts])


class Ros2Participant:
    """The ROS 2 side of one Zenoh session: its nodes, publishers and subscriptions."""

    def __init__(self, session, settings: Ros2Settings):
        self.session, self.settings = session, settings
        self.types = Ros2Types.of(settings.distro)
        self.zid = str(session.zid())
        self._ids = itertools.count()
        self._held: list = []          # tokens, publishers, subscribers: closed with the session

    def node(self, name: str) -> Ros2Node:
        s = self.settings
        node = ros2.Node(domain_id=s.domain_id, zid=self.zid, nid=next(self._ids), namespace=s.namespace, name=name)
        self._held.append(self.session.liveliness().declare_token(ros2.node_token(node)))
        return Ros2Node(self, node)

    def close(self) -> None:
        for entity in reversed(self._held):
            entity.undeclare()
        self._held.clear()


def _check_topic(topic: str) -> None:
    """rcl refuses an endpoint on an invalid name: no ROS 2 tool could use one, so neither do we."""
    problem = ros2.topic_name_problem(topic)
    if problem is not None:
        raise ZenswarmError(f"ROS 2 topic {topic!r}: {problem}")


class Ros2Node:
    def __init__(self, participant: Ros2Participant, node: ros2.Node):
        self.participant, self.node = participant, node

    def _token(self, kind: str, topic: str, ros_type: str, qos: ros2.Qos) -> str:
        p = self.participant
        token = ros2.endpoint_token(self.node, next(p._ids), kind, topic, ros_type, p.types.type_hash(ros_type), qos)
        p._held.append(p.session.liveliness().declare_token(token))
        return token

    def publisher(self, topic: str, ros_type: str, qos: ros2.Qos = ros2.Qos()) -> Ros2Publisher:
        import zenoh

        _check_topic(topic)
        p = self.participant
        key = ros2.data_key(self.node.domain_id, topic, ros2.dds_type_name(ros_type), p.types.type_hash(ros_type))
        # DROP: a ROS 2 viewer that falls behind must never slow the swarm's own loop down
        pub = p.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.DROP)
        p._held.append(pub)
        token = self._token("MP", topic, ros_type, qos)
        out = Ros2Publisher(pub, p.types, ros2.gid(token), topic)
        p._held.append(pub.declare_matching_listener(out._on_matching))
        return out

    def subscription(self, topic: str, ros_types: Sequence[str], callback: Callable[[str, object], None],
                     qos: ros2.Qos = ros2.Qos()) -> None:
        """Call ``callback(ros_type, message)`` for every sample of ``topic`` in one of ``ros_types``
        (a pose topic may be Odometry or PoseStamped: the data key names the type). A sample that is
        not CDR of its type, or comes without an attachment, is dropped and logged, never raised."""
        _check_topic(topic)
        p = self.participant
        by_dds = {ros2.dds_type_name(t): t for t in ros_types}

        def on_sample(sample) -> None:
            chunks = str(sample.key_expr).rsplit("/", 2)
            ros_type = by_dds.get(chunks[-2]) if len(chunks) == 3 else None
            if ros_type is None or ros2.read_attachment(sample.attachment and sample.attachment.to_bytes()) is None:
                log.debug("ROS 2 sample on %s dropped: unknown type or no attachment", sample.key_expr)
                return
            try:
                message = p.types.decode(sample.payload.to_bytes(), ros_type)
            except Exception as exc:  # noqa: BLE001 - rosbags raises several kinds on bad bytes
                log.warning("ROS 2 sample on %s dropped: not a CDR %s (%s)", sample.key_expr, ros_type, exc)
                return
            callback(ros_type, message)

        key = "/".join([str(self.node.domain_id), topic.strip("/"), "*", "*"])
        p._held.append(p.session.declare_subscriber(key, on_sample))
        for t in ros_types:
            self._token("MS", topic, t, qos)


class Ros2Publisher:
    """Publishes only while some subscriber matches its key (Zenoh's matching status): a topic
    nobody in ROS 2 listens to costs no message building, encoding or put."""

    def __init__(self, publisher, types: Ros2Types, gid: bytes, topic: str):
        self.publisher, self.types, self.gid, self.topic = publisher, types, gid, topic
        self.sequence_number = 0
        self.wanted = False

    def _on_matching(self, status) -> None:
        self.wanted = status.matching

    def publish(self, message) -> None:
        """A rosbags message, encoded by rosbags."""
        if self.wanted:
            self.publish_cdr(self.types.encode(message))

    def publish_cdr(self, payload: bytes) -> None:
        """A message already CDR (``core/ros2_cdr.py``'s layouts: a topic's samples without rosbags)."""
        if not self.wanted:
            return
        self.sequence_number += 1
        self.publisher.put(payload, attachment=ros2.attachment(self.sequence_number, time.time_ns(), self.gid))
