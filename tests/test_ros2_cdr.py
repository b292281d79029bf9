"""core/ros2_cdr.py's packed CDR against rosbags' serialiser: the same bytes for every type the
swarm publishes with a layout, for frame ids and child frames of several lengths (each shifts
the alignment of what follows), sequences of 0 to several transforms, and every edge number."""

import math
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rosbags.typesys.store import Nodetype

from zenswarm.core.ros2_cdr import CdrLayout
from zenswarm.core.ros2_msgs import pose_stamped, tf_message, twist
from zenswarm.core.ros2_types import Ros2Types, stamp

FRAMES = ["", "m", "map", "odom", "zenswarm/robot_3", "zenswarm/robot_123", "wörld"]

FLOATS64 = st.floats(width=64) | st.sampled_from([0.0, -0.0, math.inf, -math.inf, 5e-324, 1.7976931348623157e308])
NUMBERS = {
    "float64": FLOATS64,
    "float32": st.floats(width=32, allow_nan=False),
    "int32": st.integers(-2**31, 2**31 - 1),
    "uint32": st.integers(0, 2**32 - 1),
    "int8": st.integers(-128, 127),
    "uint8": st.integers(0, 255),
    "bool": st.booleans(),
}
DTYPES = {"float64": np.float64, "float32": np.float32, "int32": np.int32, "uint32": np.uint32, "int8": np.int8,
          "uint8": np.uint8, "bool": np.bool_}


def number_kinds(store, message) -> list[str]:
    """The primitive type of each number of ``message``, in the order of its definition."""
    out = []

    def value(node, v):
        kind, detail = node
        if kind == Nodetype.BASE:
            if detail[0] != "string":
                out.append(detail[0])
        elif kind == Nodetype.NAME:
            walk(detail, v)
        else:
            for item in v:
                value(detail[0], item)

    def walk(ros_type, m):
        for name, node in store.fielddefs[ros_type][1]:
            value(node, getattr(m, name))
    walk(message.__msgtype__, message)
    return out


def with_numbers(store, example, numbers):
    """``example`` rebuilt by rosbags' own constructors with ``numbers`` in place of its numbers."""
    it = iter(numbers)

    def value(node, old):
        kind, detail = node
        if kind == Nodetype.BASE:
            return old if detail[0] == "string" else next(it)
        if kind == Nodetype.NAME:
            return message(detail, old)
        item = detail[0]
        if item[0] == Nodetype.BASE and item[1][0] != "string":
            return np.array([next(it) for _ in old], dtype=DTYPES[item[1][0]])
        return [value(item, o) for o in old]

    def message(ros_type, old):
        return store.types[ros_type](**{n: value(node, getattr(old, n)) for n, node in store.fielddefs[ros_type][1]})
    return message(example.__msgtype__, example)


def examples(t: Ros2Types, frame: str, child_frames: list[str]):
    """One message of each type the swarm packs, with the given strings."""
    tf = tf_message(t, 1.0, "/", range(len(child_frames)), [[0.0, 0.0]] * len(child_frames), [0.0] * len(child_frames))
    for transform, child in zip(tf.transforms, child_frames):
        transform.child_frame_id = child
        transform.header.frame_id = frame
    odom = t.new("nav_msgs/msg/Odometry", header=t.header(0.0, frame), child_frame_id=child_frames[0] if child_frames else "",
                 pose=t.new("geometry_msgs/msg/PoseWithCovariance", pose=pose_stamped(t, 0, 0, 0, 0).pose,
                            covariance=np.zeros(36)),
                 twist=t.new("geometry_msgs/msg/TwistWithCovariance", twist=twist(t, 0, 0), covariance=np.zeros(36)))
    point = t.new("geometry_msgs/msg/PointStamped", header=t.header(0.0, frame), point=t.point())
    return [twist(t, 0.0, 0.0), pose_stamped(t, 0.0, 0.0, 0.0, 0.0, frame), tf, odom, point]


@settings(max_examples=300, deadline=None)
@given(distro=st.sampled_from(["jazzy", "humble"]), frame=st.sampled_from(FRAMES),
       child_frames=st.lists(st.sampled_from(FRAMES), max_size=4), which=st.integers(0, 4), data=st.data())
def test_packed_bytes_are_rosbags_own(distro, frame, child_frames, which, data):
    t = Ros2Types.of(distro)
    example = examples(t, frame, child_frames)[which]
    kinds = number_kinds(t.store, example)
    numbers = [data.draw(NUMBERS[k]) for k in kinds]
    layout = CdrLayout(t.store, example)
    assert layout.count == len(kinds)
    theirs = t.encode(with_numbers(t.store, example, numbers))
    assert layout.pack(*numbers) == theirs
    assert layout.size == len(theirs)


def test_a_twist_is_six_float64_after_the_header():
    t = Ros2Types.of("jazzy")
    tw = CdrLayout(t.store, twist(t, 0.0, 0.0))
    assert tw.pack(0.2, 0.0, 0.0, 0.0, 0.0, -0.5) == b"\x00\x01\x00\x00" + struct.pack("<6d", 0.2, 0, 0, 0, 0, -0.5)
    assert t.decode(tw.pack(math.nan, 0, 0, 0, 0, math.inf), "geometry_msgs/msg/Twist").angular.z == math.inf


@pytest.mark.parametrize("stamp_s", [0.0, 12.5, -0.25, 3.9999999999, 1.7e9 + 0.123456789])
def test_a_pose_packs_as_the_builder_builds_it(stamp_s):
    """The sim's pose numbers (stamp, position, the heading's quaternion) as ``pose_stamped`` builds them."""
    t = Ros2Types.of("jazzy")
    layout = CdrLayout(t.store, pose_stamped(t, 0.0, 0.0, 0.0, 0.0))
    theta = 2.5
    packed = layout.pack(*stamp(stamp_s), 1.0, -2.0, 0.3, 0.0, 0.0, math.sin(theta / 2), math.cos(theta / 2))
    assert packed == t.encode(pose_stamped(t, stamp_s, 1.0, -2.0, theta, z_m=0.3))


def test_a_wrong_count_of_numbers_is_refused():
    t = Ros2Types.of("jazzy")
    layout = CdrLayout(t.store, pose_stamped(t, 0.0, 0.0, 0.0, 0.0))
    with pytest.raises((ValueError, struct.error)):
        layout.pack(1, 2, 3)
    text = t.new("std_msgs/msg/String", data="no numbers")
    assert CdrLayout(t.store, text).pack() == t.encode(text)
