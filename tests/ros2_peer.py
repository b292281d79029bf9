"""A ROS 2 participant written from rmw_zenoh's documented formats on plain zenoh + rosbags.

It shares NO code with zenswarm (it must not import it): the point of the tests that run it
(tests/test_ros2_processes.py) is that an independent implementation of the rmw_zenoh protocol
sees and drives the swarm. It plays what a ROS 2 machine would do:

    python tests/ros2_peer.py --connect tcp/127.0.0.1:PORT discover
    python tests/ros2_peer.py --connect tls/127.0.0.1:PORT --override "$ZENOH_CONFIG_OVERRIDE" discover
    python tests/ros2_peer.py ... echo /zenswarm/robot_3/pose --count 3
    python tests/ros2_peer.py ... click 0.8 0.2 --watch /zenswarm/density
    python tests/ros2_peer.py ... turtlebot --odom /tb3/odom --cmd-vel /tb3/cmd_vel --x 0.1 --y 0.1 --seconds 8

Every command prints one JSON line (its result) and exits 0, or prints the reason and exits 1.
"""

from __future__ import annotations

import argparse
import json
import math
import struct
import sys
import threading
import time

import numpy as np
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types
DOMAIN = 0


def dds(ros_type: str) -> str:
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def parse_token(key: str) -> dict | None:
    """@ros2_lv/<domain>/<zid>/<nid>/<eid>/<kind>/<enclave>/<ns>/<node>[/<topic>/<type>/<hash>/<qos>]"""
    p = key.split("/")
    if len(p) < 9 or p[0] != "@ros2_lv":
        return None
    out = {"domain": int(p[1]), "zid": p[2], "nid": p[3], "eid": p[4], "kind": p[5],
           "namespace": p[7].replace("%", "/"), "node": p[8]}
    if p[5] in ("MP", "MS"):
        if len(p) != 13:
            return None
        out.update(topic=p[9].replace("%", "/"), type=p[10], hash=p[11], qos=p[12])
    return out


def graph(session, wait_s: float = 3.0) -> list[dict]:
    tokens = []
    for reply in session.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=wait_s):
        if reply.ok is not None:
            t = parse_token(str(reply.ok.key_expr))
            if t is not None:
                tokens.append(t)
    return tokens


class Publisher:
    """One ROS 2 publisher as rmw_zenoh makes it: a node token, an MP token, data with the attachment."""

    def __init__(self, session, node: str, topic: str, ros_type: str, ids: list[int]):
        zid = str(session.zid())
        nid, eid = ids
        h = STORE.hash_rihs01(ros_type)
        self.node_token = session.liveliness().declare_token(f"@ros2_lv/{DOMAIN}/{zid}/{nid}/{nid}/NN/%/%/{node}")
        token = (f"@ros2_lv/{DOMAIN}/{zid}/{nid}/{eid}/MP/%/%/{node}/{topic.replace('/', '%')}/{dds(ros_type)}/{h}/"
                 "::,10:,:,:,,")
        self.token = session.liveliness().declare_token(token)
        d = xxhash.xxh3_128(token.encode()).intdigest()
        self.gid = struct.pack("<QQ", d & (2 ** 64 - 1), d >> 64)
        self.pub = session.declare_publisher(f"{DOMAIN}/{topic.strip('/')}/{dds(ros_type)}/{h}")
        self.ros_type, self.seq = ros_type, 0

    def publish(self, msg) -> None:
        self.seq += 1
        att = struct.pack("<qqB", self.seq, time.time_ns(), 16) + self.gid
        self.pub.put(bytes(STORE.serialize_cdr(msg, self.ros_type)), attachment=att)


def subscribe(session, tokens: list[dict], topic: str, callback):
    """Subscribe to ``topic`` at the key its publishers' tokens announce (type and hash from the graph)."""
    pubs = [t for t in tokens if t["kind"] == "MP" and t["topic"] == topic]
    if not pubs:
        raise SystemExit(f"no publisher of {topic} in the graph")
    t = pubs[0]
    ros_type = "/".join([t["type"].split("::")[0], t["type"].split("::")[1], t["type"].split("::")[3][:-1]])

    def on_sample(sample):
        att = sample.attachment.to_bytes() if sample.attachment is not None else b""
        callback(STORE.deserialize_cdr(sample.payload.to_bytes(), ros_type), att)

    return session.declare_subscriber(f"{DOMAIN}/{topic.strip('/')}/{t['type']}/{t['hash']}", on_sample)


def header(frame: str):
    now = time.time()
    return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=int(now), nanosec=int(now % 1 * 1e9)),
                                    frame_id=frame)


def cmd_discover(session, args) -> dict:
    tokens = graph(session)
    nodes = sorted({t["namespace"].rstrip("/") + "/" + t["node"] for t in tokens if t["kind"] == "NN"})
    topics = sorted({(t["topic"], t["type"], t["hash"]) for t in tokens if t["kind"] == "MP"})
    return {"nodes": nodes, "topics": [list(x) for x in topics],
            "subscriptions": sorted({t["topic"] for t in tokens if t["kind"] == "MS"})}


def cmd_echo(session, args) -> dict:
    got, done = [], threading.Event()

    def on(msg, att):
        if msg.__msgtype__ == "geometry_msgs/msg/Twist":
            fields = {"linear": [msg.linear.x, msg.linear.y, msg.linear.z],
                      "angular": [msg.angular.x, msg.angular.y, msg.angular.z]}
        elif msg.__msgtype__ == "tf2_msgs/msg/TFMessage":
            fields = {"frames": [[t.header.frame_id, t.child_frame_id] for t in msg.transforms],
                      "xy": [[t.transform.translation.x, t.transform.translation.y] for t in msg.transforms]}
        else:
            fields = {"x": msg.pose.position.x, "y": msg.pose.position.y, "frame": msg.header.frame_id}
        got.append({**fields, "attachment_bytes": len(att),
                    "seq": struct.unpack_from("<q", att)[0] if len(att) >= 8 else None})
        if len(got) >= args.count:
            done.set()

    sub = subscribe(session, graph(session), args.topic, on)
    done.wait(args.seconds)
    sub.undeclare()
    return {"samples": got[: args.count]}


def version_of(markers) -> int:
    """The density version the swarm's density markers state in their labels ("... v3")."""
    texts = [m.text for m in markers.markers if m.text]
    return max((int(t.rsplit("v", 1)[1]) for t in texts), default=0)


def cmd_click(session, args) -> dict:
    versions = []
    sub = subscribe(session, graph(session), args.watch, lambda m, a: versions.append(version_of(m)))
    deadline = time.monotonic() + args.seconds
    while not versions and time.monotonic() < deadline:
        time.sleep(0.05)
    before = max(versions, default=0)
    pub = Publisher(session, "rviz2", args.topic, "geometry_msgs/msg/PointStamped", [0, 1])
    time.sleep(0.5)   # let the swarm's subscriber hear of this publisher's key
    pub.publish(T["geometry_msgs/msg/PointStamped"](header=header("map"),
                                                    point=T["geometry_msgs/msg/Point"](x=args.x, y=args.y, z=0.0)))
    while time.monotonic() < deadline and max(versions, default=0) <= before:
        time.sleep(0.05)
    sub.undeclare()
    return {"before": before, "after": max(versions, default=0)}


def cmd_turtlebot(session, args) -> dict:
    """A differential-drive robot: odometry at 20 Hz, unicycle integration of the latest cmd_vel."""
    x, y, th = args.x, args.y, args.theta
    cmd = [0.0, 0.0]
    lock = threading.Lock()
    cmds = []

    def on_cmd(sample):
        m = STORE.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/Twist")
        with lock:
            cmd[:] = [m.linear.x, m.angular.z]
        cmds.append([round(time.monotonic() - start, 3), m.linear.x, m.angular.z])

    start = time.monotonic()
    # the swarm's publisher of our cmd_vel is found by its key, any type hash
    sub = session.declare_subscriber(f"{DOMAIN}/{args.cmd_vel.strip('/')}/{dds('geometry_msgs/msg/Twist')}/*", on_cmd)
    odom = Publisher(session, "turtlebot3", args.odom, "nav_msgs/msg/Odometry", [0, 1])
    cells = []
    cell_sub = subscribe(session, graph(session), args.cells, lambda m, a: cells.append(m)) if args.cells else None
    track, dt = [], 0.05
    while time.monotonic() - start < args.seconds:
        with lock:
            v, w = cmd
        x, y, th = x + v * math.cos(th) * dt, y + v * math.sin(th) * dt, th + w * dt
        q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
        pose = T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0), orientation=q)
        cov = np.zeros(36)
        msg = T["nav_msgs/msg/Odometry"](
            header=header("odom"), child_frame_id="base_footprint",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=T["geometry_msgs/msg/Twist"](
                linear=T["geometry_msgs/msg/Vector3"](x=v, y=0.0, z=0.0),
                angular=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=w)), covariance=cov))
        if not (args.silent_from <= time.monotonic() - start < args.silent_to):
            odom.publish(msg)
        track.append([round(time.monotonic() - start, 3), x, y])
        time.sleep(dt)
    sub.undeclare()
    if cell_sub is not None:
        cell_sub.undeclare()
    return {"track": track, "commands": cmds, "own_centroid": own_centroid(cells[-1], x, y) if cells else None}


def cmd_relay(session, args) -> dict:
    """Publish ``--count`` PointStamped on a topic from this session and count what a second session
    of the same identity receives through the router: 0 where the router's access control denies it."""
    got = []
    other = zenoh.open(args.conf)
    try:
        point = dds("geometry_msgs/msg/PointStamped")   # only ours: the swarm may publish other types there
        sub = other.declare_subscriber(f"{DOMAIN}/{args.topic.strip('/')}/{point}/*", lambda s: got.append(1))
        pub = Publisher(session, "relay", args.topic, "geometry_msgs/msg/PointStamped", [0, 1])
        time.sleep(1.0)
        for _ in range(args.count):
            pub.publish(T["geometry_msgs/msg/PointStamped"](header=header("map"),
                                                            point=T["geometry_msgs/msg/Point"](x=0.5, y=0.5, z=0.0)))
            time.sleep(0.02)
        time.sleep(1.0)
        sub.undeclare()
    finally:
        other.close()
    return {"received": len(got)}


def own_centroid(markers, x: float, y: float):
    """The centroid of the cell (line strip) that holds (x, y): cells and centroids come in one order."""
    strips = [m for m in markers.markers if m.ns == "cells"]
    points = [m for m in markers.markers if m.ns == "centroids"]
    for n, s in enumerate(strips):
        poly = [(p.x, p.y) for p in s.points]
        inside = False
        for (x0, y0), (x1, y1) in zip(poly, poly[1:]):
            if (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                inside = not inside
        if inside and points:
            c = points[0].points[n]
            return [c.x, c.y]
    return None


def config(args):
    """The session as rmw_zenoh's is configured: a client of the router, then the overrides in
    ``ZENOH_CONFIG_OVERRIDE``'s own syntax (``key=json5;key=json5``), as docs/ros2.md gives them."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    for item in filter(None, (args.override or "").split(";")):
        key, _, value = item.partition("=")
        conf.insert_json5(key.strip(), value.strip())
    return conf


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--override", default=None, help="ZENOH_CONFIG_OVERRIDE-style settings (e.g. TLS with an identity)")
    sub = ap.add_subparsers(dest="command", required=True)
    sub.add_parser("discover")
    e = sub.add_parser("echo")
    e.add_argument("topic")
    e.add_argument("--count", type=int, default=3)
    e.add_argument("--seconds", type=float, default=20.0)
    c = sub.add_parser("click")
    c.add_argument("x", type=float)
    c.add_argument("y", type=float)
    c.add_argument("--topic", default="/clicked_point")
    c.add_argument("--watch", default="/zenswarm/density")
    c.add_argument("--seconds", type=float, default=20.0)
    b = sub.add_parser("turtlebot")
    b.add_argument("--odom", required=True)
    b.add_argument("--cmd-vel", required=True)
    b.add_argument("--cells", default=None)
    b.add_argument("--x", type=float, required=True)
    b.add_argument("--y", type=float, required=True)
    b.add_argument("--theta", type=float, default=0.0)
    b.add_argument("--seconds", type=float, default=8.0)
    b.add_argument("--silent-from", type=float, default=math.inf, help="stop publishing odom at this second...")
    b.add_argument("--silent-to", type=float, default=math.inf, help="...and resume at this one")
    r = sub.add_parser("relay")
    r.add_argument("topic")
    r.add_argument("--count", type=int, default=20)
    args = ap.parse_args()
    args.conf = config(args)
    session = zenoh.open(args.conf)
    try:
        result = {"discover": cmd_discover, "echo": cmd_echo, "click": cmd_click, "turtlebot": cmd_turtlebot,
                  "relay": cmd_relay}[args.command](session, args)
    finally:
        session.close()
    # this participant is an independent implementation: nothing of the product may have come in
    result["imported_zenswarm"] = any(m.split(".")[0] == "zenswarm" for m in sys.modules)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
