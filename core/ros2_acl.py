"""The ROS 2 rows of the hub's access control (``core/acl.py``), for a run with [ros2] on.

The swarm's own processes may publish, in ROS 2 form, exactly what they own (the sim its robots'
poses, /tf, the density markers and the real robots' cmd_vel; each agent identity its robots'
cmd_vel; the viewer, whose session the monitor uses, the cells; the UAV pursuit's fleet its
vehicles' and the target's poses) and declare the tokens of their own nodes. The ``ros2`` identity, for ROS 2 machines and tools, may read every ROS 2 topic of the
domain and declare any node and subscription, and publish no data unless the scenario lets it:
the clicked-point topic with ``[ros2] edit_density = true``, and each ``[[ros2.robot]]``'s pose
topic. A run without [ros2] gives no ROS 2 rights at all.

Data keys are ``<domain>/<topic>/<type>/<hash>`` (``core/ros2.py``), so one topic is
``<domain>/<topic>/*/*`` whatever its type hash; a node's tokens are
``@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<namespace>/<node>[/...]``.

    >>> a = Ros2Access(0, "/zenswarm", clicked_topic=None, robot_poses=(), robot_cmd_vels=())
    >>> topic_key(a, "/zenswarm/robot_3/cmd_vel"), node_tokens(a, "sim")
    ('0/zenswarm/robot_3/cmd_vel/*/*', '@ros2_lv/0/*/*/*/*/*/%zenswarm/sim/**')
    >>> Ros2Access.from_json(a.to_json()) == a
    True
    >>> rows("fleet", None, a)
    [('publish', ['0/zenswarm/*/pose/*/*']), ('token', ['@ros2_lv/0/*/*/*/*/*/%zenswarm/sim/**'])]
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

from zenswarm.core import ros2

#: where the launcher leaves the run's ROS 2 grants for the hub, in the credentials folder
ACCESS_FILE = "ros2-access.json"


@dataclass(frozen=True)
class Ros2Access:
    domain_id: int
    namespace: str
    clicked_topic: str | None          # the ros2 identity may publish it (edit_density = true)
    robot_poses: tuple[str, ...]       # ... and these (real robots' pose topics)
    robot_cmd_vels: tuple[str, ...]    # the sim publishes these

    @classmethod
    def of(cls, spec) -> Ros2Access | None:
        """From a scenario's ``Ros2Spec``; None when [ros2] is off."""
        from zenswarm.core.scenario_ros2 import domain_id

        if not spec.enabled:
            return None
        return cls(domain_id(spec), spec.namespace, spec.clicked_point.topic if spec.edit_density else None,
                   tuple(r.pose for r in spec.robot), tuple(r.cmd_vel for r in spec.robot))

    def to_json(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str) -> Ros2Access:
        d = json.loads(text)
        return cls(int(d["domain_id"]), d["namespace"], d["clicked_topic"], tuple(d["robot_poses"]),
                   tuple(d["robot_cmd_vels"]))


def write_access(folder: Path, access: Ros2Access | None) -> None:
    """The launcher's side: this run's grants (or none: the file goes) before the hub starts."""
    path = Path(folder) / ACCESS_FILE
    if access is None:
        path.unlink(missing_ok=True)
    else:
        path.write_text(access.to_json())


def read_access(folder: Path) -> Ros2Access | None:
    path = Path(folder) / ACCESS_FILE
    return Ros2Access.from_json(path.read_text()) if path.is_file() else None


def topic_key(a: Ros2Access, topic: str) -> str:
    return ros2.data_key(a.domain_id, topic, "*", "*")


def node_tokens(a: Ros2Access, node: str) -> str:
    """Every token of one node of the swarm's namespace (its own, and its endpoints')."""
    return f"{ros2.ADMIN_SPACE}/{a.domain_id}/*/*/*/*/*/{ros2.mangle(a.namespace)}/{node}/**"


def _ns(a: Ros2Access, *parts: str) -> str:
    return "/".join([a.namespace.rstrip("/"), *parts])


def rows(role: str, who, a: Ros2Access) -> list[tuple[str, list[str]]]:
    """(capability, keys) rows of one identity for this run's ROS 2 side."""
    if role == "sim":
        return [("publish", [topic_key(a, _ns(a, "*", "pose")), topic_key(a, "/tf"),
                             topic_key(a, _ns(a, "density")), *(topic_key(a, t) for t in a.robot_cmd_vels)]),
                ("subscribe", [topic_key(a, t) for t in (*a.robot_poses, *([a.clicked_topic] if a.clicked_topic else []))]),
                ("token", [node_tokens(a, "sim"), node_tokens(a, "density")])]
    if role == "fleet":     # the UAV world (simworld/ros2_uav.py): the vehicles' and the target's poses
        return [("publish", [topic_key(a, _ns(a, "*", "pose"))]), ("token", [node_tokens(a, "sim")])]
    if role == "agent":
        ids = sorted(who.ids)
        node = f"agent_{ids[0]}" if len(ids) == 1 else f"host_{ids[0]}_{ids[-1]}"
        return [("publish", [topic_key(a, _ns(a, f"robot_{i}", "cmd_vel")) for i in ids]),
                ("token", [node_tokens(a, node)])]
    if role == "viewer":    # the launcher's monitor runs on the viewer identity; the recorder too (every topic)
        return [("publish", [topic_key(a, _ns(a, "cells"))]), ("token", [node_tokens(a, "monitor")]),
                ("subscribe", [f"{a.domain_id}/**"])]
    if role == "replay":    # zenswarm replay: a recording's topics, from its node "replay" (runtime/replay.py)
        return [("publish", [f"{a.domain_id}/**"]), ("token", [f"{ros2.ADMIN_SPACE}/{a.domain_id}/**"])]
    if role == "ros2":
        may_publish = [*a.robot_poses, *([a.clicked_topic] if a.clicked_topic else [])]
        return [("subscribe", [f"{a.domain_id}/**"]), ("token", [f"{ros2.ADMIN_SPACE}/{a.domain_id}/**"]),
                *([("publish", [topic_key(a, t) for t in may_publish])] if may_publish else [])]
    return []


def common(a: Ros2Access) -> list[tuple[str, tuple[str, ...], str]]:
    """Granted to every identity, as ``acl.COMMON``: subscriber declarations flowing out (a publisher
    that hears of none drops its puts) and watching the ROS 2 graph."""
    lv = f"{ros2.ADMIN_SPACE}/{a.domain_id}/**"
    return [("egress", ("declare_subscriber", "declare_queryable"), f"{a.domain_id}/**"),
            ("ingress", ("declare_liveliness_subscriber", "liveliness_query"), lv),
            ("egress", ("liveliness_token", "reply"), lv)]


def zenoh_config_override(identity: Path, endpoint: str) -> str:
    """rmw_zenoh's ``ZENOH_CONFIG_OVERRIDE`` (``key=json5;...``) for a ROS 2 node that joins the
    swarm's secure hub as identity ``identity`` (a folder with ca.pem, cert.pem, key.pem): a client
    of the hub (so every message passes its access control) over mutual TLS only.

    >>> print(zenoh_config_override(Path("/c/ros2"), "tls/10.0.0.5:7447").replace(";", ";\\n"))
    mode="client";
    connect/endpoints=["tls/10.0.0.5:7447"];
    transport/link/protocols=["tls"];
    transport/link/tls/root_ca_certificate="/c/ros2/ca.pem";
    transport/link/tls/enable_mtls=true;
    transport/link/tls/connect_certificate="/c/ros2/cert.pem";
    transport/link/tls/connect_private_key="/c/ros2/key.pem"
    """
    d = Path(identity)
    items = {"mode": "client", "connect/endpoints": [endpoint], "transport/link/protocols": ["tls"],
             "transport/link/tls/root_ca_certificate": str(d / "ca.pem"), "transport/link/tls/enable_mtls": True,
             "transport/link/tls/connect_certificate": str(d / "cert.pem"),
             "transport/link/tls/connect_private_key": str(d / "key.pem")}
    return ";".join(f"{k}={json.dumps(v)}" for k, v in items.items())
