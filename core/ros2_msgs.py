"""The swarm's state as ROS 2 messages, and ROS 2 messages back as the swarm's values (pure).

Builders take plain numbers and return rosbags messages of the distro's type store; readers take
rosbags messages and return plain numbers. Frames: the world is ``map``; robot i's body frame is
``<namespace>/robot_<i>`` without the leading slash (tf2 frame ids carry none).

    >>> from zenswarm.core.ros2_types import Ros2Types
    >>> t = Ros2Types.of("jazzy")
    >>> m = pose_stamped(t, 12.5, 1.0, 2.0, math.pi / 2)
    >>> m.header.frame_id, m.pose.position.x, round(pose_of("geometry_msgs/msg/PoseStamped", m)[2], 12)
    ('map', 1.0, 1.570796326795)
    >>> tf = tf_message(t, 12.5, "/zenswarm", [3], [[1.0, 2.0]], [0.0])
    >>> tf.transforms[0].header.frame_id, tf.transforms[0].child_frame_id
    ('map', 'zenswarm/robot_3')
    >>> tw = twist(t, 0.2, -0.5); tw.linear.x, tw.angular.z
    (0.2, -0.5)
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from zenswarm.core.ros2_types import Ros2Types

WORLD_FRAME = "map"


def pose_stamped(t: Ros2Types, stamp_s: float, x: float, y: float, theta_rad: float, frame: str = WORLD_FRAME,
                 z_m: float = 0.0):
    """geometry_msgs/msg/PoseStamped of a pose with a heading (a UAV's altitude in ``z_m``)."""
    pose = t.new("geometry_msgs/msg/Pose", position=t.point(x, y, z_m), orientation=t.yaw(theta_rad))
    return t.new("geometry_msgs/msg/PoseStamped", header=t.header(stamp_s, frame), pose=pose)


def robot_frame(namespace: str, robot_id: int) -> str:
    """tf2 frame of robot ``robot_id``: ``zenswarm/robot_3`` for namespace /zenswarm."""
    return f"{namespace.strip('/')}/robot_{robot_id}".lstrip("/")


def tf_message(t: Ros2Types, stamp_s: float, namespace: str, ids, xy, theta):
    """tf2_msgs/msg/TFMessage: one ``map`` -> ``<ns>/robot_<id>`` transform per robot."""
    header = t.header(stamp_s, WORLD_FRAME)
    transforms = [
        t.new("geometry_msgs/msg/TransformStamped", header=header, child_frame_id=robot_frame(namespace, int(i)),
              transform=t.new("geometry_msgs/msg/Transform", translation=t.vector3(p[0], p[1]),
                              rotation=t.yaw(float(th))))
        for i, p, th in zip(ids, xy, theta)]
    return t.new("tf2_msgs/msg/TFMessage", transforms=transforms)


def twist(t: Ros2Types, v_m_s: float, omega_rad_s: float):
    """geometry_msgs/msg/Twist of a unicycle command: linear.x forward, angular.z turn rate."""
    return t.new("geometry_msgs/msg/Twist", linear=t.vector3(v_m_s), angular=t.vector3(z=omega_rad_s))


def _color(t: Ros2Types, r: float, g: float, b: float, a: float = 1.0):
    return t.new("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a)


def _marker(t: Ros2Types, header, ns: str, marker_id: int, kind: int, pose=None, scale=(1.0, 1.0, 1.0),
            color=(1.0, 1.0, 1.0, 1.0), points=(), text: str = ""):
    M = t.store.types["visualization_msgs/msg/Marker"]
    fields = dict(header=header, ns=ns, id=marker_id, type=kind, action=M.ADD,
                  pose=pose or t.new("geometry_msgs/msg/Pose", position=t.point(), orientation=t.yaw(0.0)),
                  scale=t.vector3(*scale), color=_color(t, *color),
                  lifetime=t.new("builtin_interfaces/msg/Duration", sec=0, nanosec=0), frame_locked=False,
                  points=list(points), colors=[], text=text, mesh_resource="", mesh_use_embedded_materials=False)
    if "texture_resource" in M.__dataclass_fields__:    # Iron and later (Jazzy); Humble's Marker has none
        fields.update(texture_resource="", uv_coordinates=[], mesh_file=t.new(
            "visualization_msgs/msg/MeshFile", filename="", data=np.zeros(0, dtype=np.uint8)),
            texture=t.new("sensor_msgs/msg/CompressedImage", header=header, format="", data=np.zeros(0, dtype=np.uint8)))
    return M(**fields)


def _delete_all(t: Ros2Types, header):
    """The marker that clears what an earlier array showed (a removed Gaussian, a departed robot's cell)."""
    M = t.store.types["visualization_msgs/msg/Marker"]
    return dataclasses.replace(_marker(t, header, "", 0, M.CUBE), action=M.DELETEALL)


def ellipse_1sigma(mean, cov, n: int = 32) -> np.ndarray:
    """(n + 1, 2) points of the 1-sigma ellipse {x : (x - mean)^T cov^-1 (x - mean) = 1}, closed.

    >>> pts = ellipse_1sigma([1.0, 0.0], [[4.0, 0.0], [0.0, 1.0]], 64)     # sigma_x = 2, sigma_y = 1
    >>> d = pts - [1.0, 0.0]; bool(np.allclose((d[:, 0] / 2) ** 2 + d[:, 1] ** 2, 1.0)), np.abs(d).max(axis=0).round(3).tolist()
    (True, [2.0, 1.0])
    """
    w, v = np.linalg.eigh(np.asarray(cov, dtype=float))
    a = np.linspace(0.0, 2 * math.pi, n + 1)
    unit = np.stack([np.cos(a), np.sin(a)], axis=1)
    return np.asarray(mean, dtype=float) + (unit * np.sqrt(w)) @ v.T


def density_markers(t: Ros2Types, stamp_s: float, density, at_s: float, version: int):
    """visualization_msgs/msg/MarkerArray: per Gaussian a 1-sigma ellipse (line strip) and its
    label (name, weight, the density version), at the density's time ``at_s``; DELETEALL first,
    so a removed Gaussian disappears."""
    M = t.store.types["visualization_msgs/msg/Marker"]
    header = t.header(stamp_s, WORLD_FRAME)
    markers = [_delete_all(t, header)]
    for n, c in enumerate(density.components):
        mean = c.mean(at_s)
        ring = [t.point(x, y) for x, y in ellipse_1sigma(mean, c.cov)]
        markers.append(_marker(t, header, "density", 2 * n, M.LINE_STRIP, scale=(0.01, 0, 0),
                               color=(1.0, 0.5, 0.0, 1.0), points=ring))
        label = t.new("geometry_msgs/msg/Pose", position=t.point(mean[0], mean[1], 0.05), orientation=t.yaw(0.0))
        markers.append(_marker(t, header, "density", 2 * n + 1, M.TEXT_VIEW_FACING, pose=label,
                               scale=(0, 0, 0.05), text=f"{c.name} w={c.weight_at(at_s):.2g} v{version}"))
    return t.new("visualization_msgs/msg/MarkerArray", markers=markers)


def cell_markers(t: Ros2Types, stamp_s: float, cells, centroids):
    """visualization_msgs/msg/MarkerArray: the Voronoi cells (one closed line strip each) and the
    centroids (one POINTS marker)."""
    M = t.store.types["visualization_msgs/msg/Marker"]
    header = t.header(stamp_s, WORLD_FRAME)
    markers = [_delete_all(t, header)]
    for n, cell in enumerate(cells):
        ring = [t.point(x, y) for x, y in [*cell, cell[0]]]
        markers.append(_marker(t, header, "cells", n, M.LINE_STRIP, scale=(0.005, 0, 0),
                               color=(0.2, 0.6, 1.0, 1.0), points=ring))
    markers.append(_marker(t, header, "centroids", 0, M.POINTS, scale=(0.02, 0.02, 0),
                           color=(1.0, 0.1, 0.1, 1.0), points=[t.point(x, y) for x, y in centroids]))
    return t.new("visualization_msgs/msg/MarkerArray", markers=markers)


def _yaw(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_of(ros_type: str, message) -> tuple[float, float, float]:
    """(x, y, theta) of a nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped."""
    if ros_type == "nav_msgs/msg/Odometry":
        pose = message.pose.pose
    elif ros_type == "geometry_msgs/msg/PoseStamped":
        pose = message.pose
    else:
        raise ValueError(f"a robot's pose is nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped, not {ros_type}")
    return float(pose.position.x), float(pose.position.y), _yaw(pose.orientation)


def point_of(message) -> tuple[float, float]:
    """(x, y) of a geometry_msgs/msg/PointStamped."""
    return float(message.point.x), float(message.point.y)
