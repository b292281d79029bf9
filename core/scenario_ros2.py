"""The [ros2] table of the scenario schema: the swarm in ROS 2 over rmw_zenoh (docs/ros2.md).

Imported by core/scenario.py (one field of ``Scenario``). Off by default; ``zenswarm launch
... --ros2`` turns it on for one run.

    >>> s = Ros2Spec(); s.enabled, s.namespace, s.distro, s.clicked_point.topic
    (False, '/zenswarm', 'jazzy', '/clicked_point')
    >>> domain_id(Ros2Spec(), {"ROS_DOMAIN_ID": "7"}), domain_id(Ros2Spec(domain_id=3), {"ROS_DOMAIN_ID": "7"})
    (7, 3)
    >>> domain_id(Ros2Spec(), {})
    0
    >>> robots = [Ros2Robot(id=2, pose="/tb3/odom", cmd_vel="/tb3/cmd_vel")]
    >>> check_ros2(Ros2Spec(robot=robots), n_robots=4)
    >>> check_ros2(Ros2Spec(robot=robots), n_robots=2)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: ros2.robot[0].id = 2 is not a robot of this scenario (ids 0..1)
    >>> check_ros2(Ros2Spec(namespace="zenswarm"), n_robots=2)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: ros2.namespace 'zenswarm' must be an absolute ROS name like /zenswarm
"""

from __future__ import annotations

import math
import os
import re
from typing import Literal, Mapping

import msgspec

from zenswarm.core.errors import ZenswarmError

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)

#: an absolute ROS 2 name: /-separated tokens of letters, digits and underscores, none starting with a digit
_ABSOLUTE_NAME = re.compile(r"(/[A-Za-z_][A-Za-z0-9_]*)+")


class ClickedPointSpec(msgspec.Struct, **_STRUCT):
    """[ros2.clicked_point] RViz2's Publish Point tool adds a Gaussian (sigma m, weight) where clicked."""
    topic: str = "/clicked_point"
    sigma: float = 0.1
    weight: float = 1.0


class Ros2Robot(msgspec.Struct, **_STRUCT):
    """[[ros2.robot]] a real ROS 2 robot as swarm robot ``id``: its pose from ``pose``
    (nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped), its commands to ``cmd_vel`` (Twist)."""
    id: int
    pose: str
    cmd_vel: str


class Ros2Spec(msgspec.Struct, **_STRUCT):
    """[ros2] publish the swarm as ROS 2 topics (rmw_zenoh's keys) and let ROS 2 drive it."""
    enabled: bool = False
    domain_id: int | None = None           # default: $ROS_DOMAIN_ID, else 0
    namespace: str = "/zenswarm"           # the swarm's nodes and topics live under it
    distro: Literal["jazzy", "humble"] = "jazzy"   # jazzy: RIHS01 type hashes (Jazzy and later)
    edit_density: bool = False             # may ROS 2 add Gaussians (the clicked point)?
    pose_timeout_s: float = 1.0            # a real robot without a pose this long leaves the swarm
    clicked_point: ClickedPointSpec = msgspec.field(default_factory=ClickedPointSpec)
    robot: list[Ros2Robot] = msgspec.field(default_factory=list)


def domain_id(spec: Ros2Spec, environ: Mapping[str, str] = os.environ) -> int:
    """The ROS domain: the table's, else ``ROS_DOMAIN_ID`` as ROS 2 reads it, else 0."""
    if spec.domain_id is not None:
        return spec.domain_id
    text = environ.get("ROS_DOMAIN_ID", "").strip()
    if not text:
        return 0
    if not text.isdigit():
        raise ZenswarmError(f"ROS_DOMAIN_ID must be a non-negative integer, got {text!r}")
    return int(text)


def _absolute(field: str, name: str) -> None:
    if not _ABSOLUTE_NAME.fullmatch(name):
        raise ZenswarmError(f"{field} {name!r} must be an absolute ROS name like /{name.strip('/') or 'name'}")


def check_ros2(spec: Ros2Spec, n_robots: int) -> None:
    """Value checks beyond types, as one-line errors naming the field."""
    if spec.domain_id is not None and spec.domain_id < 0:
        raise ZenswarmError(f"ros2.domain_id must be >= 0, got {spec.domain_id}")
    _absolute("ros2.namespace", spec.namespace)
    _absolute("ros2.clicked_point.topic", spec.clicked_point.topic)
    cp = spec.clicked_point
    for name, value in (("sigma", cp.sigma), ("weight", cp.weight)):
        if not (math.isfinite(value) and value > 0):
            raise ZenswarmError(f"ros2.clicked_point.{name} must be > 0, got {value}")
    if not (math.isfinite(spec.pose_timeout_s) and spec.pose_timeout_s > 0):
        raise ZenswarmError(f"ros2.pose_timeout_s must be > 0, got {spec.pose_timeout_s}")
    seen: set[int] = set()
    for n, r in enumerate(spec.robot):
        if not 0 <= r.id < n_robots:
            raise ZenswarmError(f"ros2.robot[{n}].id = {r.id} is not a robot of this scenario (ids 0..{n_robots - 1})")
        if r.id in seen:
            raise ZenswarmError(f"ros2.robot[{n}].id = {r.id} is listed twice")
        seen.add(r.id)
        _absolute(f"ros2.robot[{n}].pose", r.pose)
        _absolute(f"ros2.robot[{n}].cmd_vel", r.cmd_vel)


def with_ros2(scenario, on: bool):
    """The scenario with [ros2] turned on (``--ros2``); unchanged when ``on`` is False."""
    if not on or scenario.ros2.enabled:
        return scenario
    return msgspec.structs.replace(scenario, ros2=msgspec.structs.replace(scenario.ros2, enabled=True))
