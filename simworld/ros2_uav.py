"""The UAV world in ROS 2: ``<ns>/uav_<id>/pose`` and ``<ns>/target/pose`` (PoseStamped in ``map``,
the simulated vehicles' and the target's truth, like motion capture), from the fleet's chase link
(``simworld/uav_fleet.py``) at most ``MAX_RATE_HZ``. Node ``sim``, as the ground robots' world; the
poses packed into one CDR layout (``core/ros2_cdr.py``), as the ground robots' are."""

from __future__ import annotations

import math
import time

from zenswarm.core.ros2_cdr import CdrLayout
from zenswarm.core.ros2_msgs import pose_stamped
from zenswarm.core.ros2_node import Ros2Participant, Ros2Settings
from zenswarm.core.ros2_types import stamp
from zenswarm.simworld.ros2_side import MAX_RATE_HZ, POSE


def heading(v) -> float:
    """The yaw of a ground velocity (0 when still: the vehicles carry no heading of their own).

    >>> round(heading([0.0, 2.0, 0.0]), 6), heading([0.0, 0.0, -1.0])
    (1.570796, 0.0)
    """
    return math.atan2(v[1], v[0]) if math.hypot(v[0], v[1]) > 1e-6 else 0.0


class UavRos2:
    def __init__(self, session, scenario, n: int):
        s = Ros2Settings.of(scenario.ros2)
        self.p = Ros2Participant(session, s)
        node = self.p.node("sim")
        self.uav_pubs = [node.publisher(s.topic(f"uav_{i}", "pose"), POSE) for i in range(n)]
        self.target_pub = node.publisher(s.topic("target", "pose"), POSE)
        self.pose = CdrLayout(self.p.types.store, pose_stamped(self.p.types, 0.0, 0.0, 0.0, 0.0))
        self.period, self.next = 1.0 / MAX_RATE_HZ, 0.0

    def on_tick(self, now: float, fleet, target) -> None:
        if now < self.next:
            return
        self.next = max(self.next + self.period, now)
        sec, nsec = stamp(time.time())
        for pub, a in zip(self.uav_pubs, fleet.autopilots if fleet is not None else ()):
            if pub.wanted:
                x, y, z = (float(c) for c in a.vehicle.position_m)
                half = heading(a.vehicle.ground_velocity_m_s) / 2      # the quaternion of Ros2Types.yaw
                pub.publish_cdr(self.pose.pack(sec, nsec, x, y, z, 0.0, 0.0, math.sin(half), math.cos(half)))
        if target is not None and self.target_pub.wanted:
            x, y = (float(c) for c in target.position[:2])
            self.target_pub.publish_cdr(self.pose.pack(sec, nsec, x, y, 0.0, 0.0, 0.0, 0.0, 1.0))
