"""ROS 2 message types, CDR and RIHS01 type hashes, all from rosbags (no hand-written codec).

One ``Ros2Types`` per distro holds rosbags' type store for it: Jazzy (and later) carry RIHS01
hashes; Humble has none, and its rmw_zenoh writes ``TypeHashNotSupported`` in their place
(``core/ros2.py``). Payloads are CDR little-endian with the 4-byte encapsulation header
``00 01 00 00``, the format rmw_zenoh sends (``rmw_zenoh_cpp/src/detail/cdr.cpp``, fastcdr).

    >>> t = Ros2Types.of("jazzy")
    >>> t.type_hash("geometry_msgs/msg/Twist")
    'RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a'
    >>> Ros2Types.of("humble").type_hash("geometry_msgs/msg/Twist")
    'TypeHashNotSupported'
    >>> twist = t.new("geometry_msgs/msg/Twist", linear=t.vector3(0.2), angular=t.vector3(z=0.5))
    >>> cdr = t.encode(twist); cdr[:4].hex(), t.decode(cdr, "geometry_msgs/msg/Twist").angular.z
    ('00010000', 0.5)
    >>> t.schema("geometry_msgs/msg/Twist").splitlines()[:2]     # ros2msg text, as MCAP records it
    ['geometry_msgs/Vector3 linear', 'geometry_msgs/Vector3 angular']
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

from rosbags.typesys import Stores, get_typestore

from zenswarm.core.ros2 import HUMBLE_TYPE_HASH

__all__ = ["DISTROS", "USED_TYPES", "Ros2Types", "stamp"]

DISTROS = {"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE}

#: Every type zenswarm publishes or reads on the ROS 2 side.
USED_TYPES = (
    "geometry_msgs/msg/PoseStamped",      # robots', UAVs' and the target's poses; a real robot's mocap pose
    "tf2_msgs/msg/TFMessage",             # /tf: map -> <ns>/robot_<id>
    "geometry_msgs/msg/Twist",            # each agent's cmd_vel
    "visualization_msgs/msg/MarkerArray",  # the density's Gaussians, the monitor's cells
    "geometry_msgs/msg/PointStamped",     # RViz2's /clicked_point
    "nav_msgs/msg/Odometry",              # a real robot's odom
)


class Ros2Types:
    """rosbags' type store of one distro: message constructors, CDR both ways, hashes, schemas."""

    def __init__(self, distro: str):
        if distro not in DISTROS:
            raise ValueError(f"ROS 2 distro must be one of {', '.join(DISTROS)}, got {distro!r}")
        self.distro = distro
        self.store = get_typestore(DISTROS[distro])

    @staticmethod
    @cache
    def of(distro: str) -> Ros2Types:
        """One shared instance per distro (building a type store takes ~0.1 s)."""
        return Ros2Types(distro)

    def new(self, ros_type: str, **fields: Any):
        return self.store.types[ros_type](**fields)

    @cache  # noqa: B019 - a handful of types, one instance per distro
    def type_hash(self, ros_type: str) -> str:
        """The hash rmw_zenoh puts in keys and tokens: RIHS01 (REP 2011) on Jazzy, the placeholder on Humble."""
        return HUMBLE_TYPE_HASH if self.distro == "humble" else self.store.hash_rihs01(ros_type)

    def schema(self, ros_type: str) -> str:
        """The ``ros2msg`` definition text, the message's fields then each nested type's."""
        return self.store.generate_msgdef(ros_type, ros_version=2)[0]

    def encode(self, message) -> bytes:
        return bytes(self.store.serialize_cdr(message, message.__msgtype__))

    def decode(self, payload: bytes, ros_type: str):
        """The message, or raises (rosbags' errors) on bytes that are not a CDR ``ros_type``."""
        return self.store.deserialize_cdr(bytes(payload), ros_type)

    # the few nested values every builder needs ------------------------------------------------------
    def vector3(self, x: float = 0.0, y: float = 0.0, z: float = 0.0):
        return self.new("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))

    def point(self, x: float = 0.0, y: float = 0.0, z: float = 0.0):
        return self.new("geometry_msgs/msg/Point", x=float(x), y=float(y), z=float(z))

    def yaw(self, theta_rad: float):
        """The quaternion of a rotation by ``theta_rad`` about z."""
        return self.new("geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(theta_rad / 2),
                        w=math.cos(theta_rad / 2))

    def header(self, stamp_s: float, frame_id: str):
        sec, nsec = stamp(stamp_s)
        return self.new("std_msgs/msg/Header", stamp=self.new("builtin_interfaces/msg/Time", sec=sec, nanosec=nsec),
                        frame_id=frame_id)


def stamp(stamp_s: float) -> tuple[int, int]:
    """(sec, nanosec) of a time in seconds, as builtin_interfaces/msg/Time holds it.

    >>> stamp(12.5), stamp(-0.25), stamp(3.9999999999)
    ((12, 500000000), (-1, 750000000), (3, 999999999))
    """
    sec = math.floor(stamp_s)
    return int(sec), min(int(round((stamp_s - sec) * 1e9)), 999_999_999)
