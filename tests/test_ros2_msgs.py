"""The swarm's state as ROS 2 messages (core/ros2_msgs.py): built for Jazzy and Humble, encoded, and
read back by rosbags' own deserialiser; and a ROS 2 pose back to numbers."""

import math

import numpy as np
import pytest

from zenswarm.core import ros2_msgs as m
from zenswarm.core.ros2_types import Ros2Types
from zenswarm.core.scenario import Scenario, convert_toml_text

SCN = convert_toml_text("""
[agents]
count = 3
[[density.gaussian]]
name = "a"
mean = [0.3, 0.4]
sigma = 0.1
[[density.gaussian]]
name = "b"
mean = [0.7, 0.6]
cov = [[0.04, 0.01], [0.01, 0.02]]
weight = 2.0
""", Scenario)


@pytest.fixture(params=["jazzy", "humble"])
def types(request):
    return Ros2Types.of(request.param)


def back(t, msg):
    return t.store.deserialize_cdr(t.encode(msg), msg.__msgtype__)


def test_density_markers_label_every_gaussian_with_the_version(types):
    got = back(types, m.density_markers(types, 5.0, SCN.density_field(), 0.0, 7))
    marker = types.store.types["visualization_msgs/msg/Marker"]
    assert got.markers[0].action == marker.DELETEALL
    rings = [k for k in got.markers[1:] if k.type == marker.LINE_STRIP]
    labels = [k.text for k in got.markers[1:] if k.type == marker.TEXT_VIEW_FACING]
    assert len(rings) == 2 and labels == ["a w=1 v7", "b w=2 v7"]
    pts = np.array([[p.x, p.y] for p in rings[1].points]) - [0.7, 0.6]      # on b's 1-sigma ellipse
    inv = np.linalg.inv([[0.04, 0.01], [0.01, 0.02]])
    assert np.allclose(np.einsum("ni,ij,nj->n", pts, inv, pts), 1.0)


def test_cells_and_centroids(types):
    got = back(types, m.cell_markers(types, 1.0, [np.array([[0, 0], [1, 0], [1, 1]])], [[0.6, 0.3]]))
    strip, cents = got.markers[1], got.markers[2]
    assert [(p.x, p.y) for p in strip.points] == [(0, 0), (1, 0), (1, 1), (0, 0)]      # closed
    assert (cents.ns, cents.points[0].x, cents.points[0].y) == ("centroids", 0.6, 0.3)


def test_tf_and_poses(types):
    got = back(types, m.tf_message(types, 3.5, "/lab/swarm", [4, 9], [[1.0, 2.0], [3.0, 4.0]], [0.0, math.pi / 2]))
    assert [t.child_frame_id for t in got.transforms] == ["lab/swarm/robot_4", "lab/swarm/robot_9"]
    assert got.transforms[1].header.stamp.sec == 3 and got.transforms[1].header.stamp.nanosec == 500_000_000
    ps = back(types, m.pose_stamped(types, 0.0, 1.0, 2.0, -2.5))
    assert m.pose_of("geometry_msgs/msg/PoseStamped", ps) == pytest.approx((1.0, 2.0, -2.5))


def test_a_real_robots_odometry_gives_its_pose(types):
    t = types
    pose = t.new("geometry_msgs/msg/Pose", position=t.point(0.4, 0.5), orientation=t.yaw(3.0))
    odom = t.new("nav_msgs/msg/Odometry", header=t.header(0.0, "odom"), child_frame_id="base_footprint",
                 pose=t.new("geometry_msgs/msg/PoseWithCovariance", pose=pose, covariance=np.zeros(36)),
                 twist=t.new("geometry_msgs/msg/TwistWithCovariance", twist=m.twist(t, 0.0, 0.0),
                             covariance=np.zeros(36)))
    assert m.pose_of("nav_msgs/msg/Odometry", back(t, odom)) == pytest.approx((0.4, 0.5, 3.0))
    with pytest.raises(ValueError):
        m.pose_of("geometry_msgs/msg/Twist", m.twist(t, 0.0, 0.0))
    point = t.new("geometry_msgs/msg/PointStamped", header=t.header(0.0, "map"), point=t.point(0.8, 0.2))
    assert m.point_of(back(t, point)) == (0.8, 0.2)
