"""rmw_zenoh's formats (core/ros2.py) and the ROS 2 types (core/ros2_types.py) against independent
references: the issue's and rmw_zenoh's own examples, zenoh-ext's serialiser (the one rmw_zenoh
writes attachments with), rosbags' deserialiser, and RIHS01 hashes as rmw_zenoh's generated code
carries them."""

import pytest
import zenoh.ext as ze
from hypothesis import given, settings
from hypothesis import strategies as st

from zenswarm.core import ros2
from zenswarm.core.ros2_types import USED_TYPES, Ros2Types

# RIHS01 hashes as the issue lists them (checked against rmw_zenoh's documents and generated code
# for PoseStamped, Twist, Point and String), and as rosbags computes them for the other types used
HASHES = {
    "geometry_msgs/msg/PoseStamped": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "geometry_msgs/msg/Twist": "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "geometry_msgs/msg/Point": "RIHS01_6963084842a9b04494d6b2941d11444708d892da2f4b09843b9c43f42a7f6881",
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "geometry_msgs/msg/PointStamped": "RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897",
    "tf2_msgs/msg/TFMessage": "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
    "visualization_msgs/msg/MarkerArray": "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf",
    "nav_msgs/msg/Odometry": "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
}


def test_the_issues_example_key():
    t = Ros2Types.of("jazzy")
    pose = "geometry_msgs/msg/PoseStamped"
    key = ros2.data_key(0, "/zenswarm/robot_3/pose", ros2.dds_type_name(pose), t.type_hash(pose))
    assert key == ("0/zenswarm/robot_3/pose/geometry_msgs::msg::dds_::PoseStamped_/"
                   "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")


@pytest.mark.parametrize("ros_type", sorted(set(HASHES) | set(USED_TYPES)))
def test_type_hashes(ros_type):
    assert ros_type in HASHES, f"{ros_type} is used but its hash is not pinned here"
    assert Ros2Types.of("jazzy").type_hash(ros_type) == HASHES[ros_type]
    assert Ros2Types.of("humble").type_hash(ros_type) == "TypeHashNotSupported"


def test_a_keep_last_10_publisher_writes_the_issues_qos_string():
    assert ros2.qos_string(ros2.Qos(depth=10)) == "::,10:,:,:,,"
    assert ros2.qos_string(ros2.RMW_ZENOH_DEFAULT) == "::,:,:,:,,"   # all default: all empty


def test_qos_strings_round_trip():
    profiles = [ros2.Qos(), ros2.Qos(reliability="best_effort", durability="transient_local", history="keep_all",
                                     depth=1, deadline=(2, 3), lifespan=(0, 5), liveliness="manual_by_topic",
                                     lease=(7, 0))]
    for q in profiles:
        assert ros2.parse_qos(ros2.qos_string(q)) == q
    assert ros2.qos_string(profiles[1]) == "2:1:2,1:2,3:0,5:3,7,0"
    for bad in ("", "1:2:1,10", "x::,10:,:,:,,", "::,10:,:,:,", "9::,10:,:,:,,"):
        assert ros2.parse_qos(bad) is None, bad


def test_tokens_follow_rmw_zenohs_layout():
    """Split as rmw_zenoh's Entity::make(keyexpr) does: 9 chunks for a node, 13 for an endpoint, none empty."""
    node = ros2.Node(domain_id=5, zid="1f2e3d", nid=3, namespace="/zenswarm", name="agent_7")
    t = Ros2Types.of("jazzy")
    nn = ros2.node_token(node).split("/")
    assert nn == ["@ros2_lv", "5", "1f2e3d", "3", "3", "NN", "%", "%zenswarm", "agent_7"]
    twist = "geometry_msgs/msg/Twist"
    mp = ros2.endpoint_token(node, 4, "MP", "/zenswarm/robot_7/cmd_vel", twist, t.type_hash(twist), ros2.Qos())
    parts = mp.split("/")
    assert len(parts) == 13 and all(parts)
    assert parts[:9] == ["@ros2_lv", "5", "1f2e3d", "3", "4", "MP", "%", "%zenswarm", "agent_7"]
    assert ros2.demangle(parts[9]) == "/zenswarm/robot_7/cmd_vel"
    assert ros2.ros_type_name(parts[10]) == twist
    assert parts[11] == HASHES[twist] and ros2.parse_qos(parts[12]) == ros2.Qos()
    root = ros2.Node(domain_id=0, zid="ab", nid=0, namespace="/", name="monitor")
    assert ros2.node_token(root) == "@ros2_lv/0/ab/0/0/NN/%/%/monitor"
    with pytest.raises(ValueError):
        ros2.endpoint_token(node, 4, "SS", "/x", twist, "h", ros2.Qos())


def test_gid_is_xxh3_128_of_the_token_low_half_first():
    # XXH3-128("abc") = 06b05ab6733a618578af5f94892f3950 (xxHash's reference, high 64 bits first)
    g = ros2.gid("abc")
    assert g[:8] == bytes.fromhex("78af5f94892f3950")[::-1] and g[8:] == bytes.fromhex("06b05ab6733a6185")[::-1]


def test_attachment_is_what_zenoh_ext_serialises():
    gid = ros2.gid("@ros2_lv/0/ab/0/1/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/h/::,10:,:,:,,")
    ours = ros2.attachment(42, -5, gid)
    ref = ze.z_serialize((ze.Int64(42), ze.Int64(-5), gid)).to_bytes()
    assert ours == ref and len(ours) == 33
    assert ros2.read_attachment(ref) == ros2.Attachment(42, -5, gid)


def test_the_jazzy_0_2_3_attachment_is_read_too():
    gid = bytes(range(100, 116))
    old = ze.z_serialize(("sequence_number", ze.Int64(9), "source_timestamp", ze.Int64(123456789),
                          "source_gid", gid)).to_bytes()
    assert ros2.read_attachment(old) == ros2.Attachment(9, 123456789, gid)
    assert ros2.read_attachment(old[:-1]) is None
    assert ros2.read_attachment(b"\x00" * 33) is None and ros2.read_attachment(None) is None


def test_cdr_round_trips_through_rosbags():
    """What we encode, rosbags' own deserialiser reads, for a message of every kind we send."""
    t = Ros2Types.of("jazzy")
    pose = t.new("geometry_msgs/msg/Pose", position=t.point(1.5, -2.0), orientation=t.yaw(0.3))
    msg = t.new("geometry_msgs/msg/PoseStamped", header=t.header(1700000000.25, "map"), pose=pose)
    cdr = t.encode(msg)
    assert cdr[:4] == b"\x00\x01\x00\x00"
    back = t.store.deserialize_cdr(cdr, "geometry_msgs/msg/PoseStamped")
    assert back.header.frame_id == "map" and back.header.stamp.sec == 1700000000
    assert back.header.stamp.nanosec == 250_000_000 and back.pose.position.x == 1.5
    assert abs(back.pose.orientation.z ** 2 + back.pose.orientation.w ** 2 - 1) < 1e-12


def test_schemas_exist_for_every_type_used():
    for distro in ("jazzy", "humble"):
        t = Ros2Types.of(distro)
        for ros_type in USED_TYPES:
            assert t.schema(ros_type).strip(), (distro, ros_type)


# ---- ROS 2 names of zenswarm's keys (core/ros2.key_topic) -------------------------------------------

def rmw_accepts(name: str) -> bool:
    """rmw's ``rmw_validate_full_topic_name`` (rmw/src/validate_full_topic_name.c) written again, one
    character at a time as the C code walks it, to check ``ros2.topic_name_problem`` against."""
    if not name or name[0] != "/" or name[-1] == "/":
        return False
    if any(not (c.isascii() and (c.isalnum() or c in "_/")) for c in name):
        return False
    for a, b in zip(name, name[1:]):
        if a == "/" and (b == "/" or b in "0123456789"):
            return False
    return len(name) <= 247


def design_tokens(name: str) -> bool:
    """The ROS 2 names design's token rules (ros2/design 140_topic_and_service_name_mapping.md),
    which rcl does not all check: not empty, letters, digits and single underscores, not starting
    with a digit, not ending with '_' (its invalid example ``foo_/bar``); and not hidden (a leading '_')."""
    for token in name[1:].split("/"):
        if not token or not token[0].isalpha() or "__" in token or token.endswith("_"):
            return False
        if not all(c.isascii() and (c.isalnum() or c == "_") for c in token):
            return False
    return True


NAMES = st.text(alphabet="/_a0-~Zx", max_size=12)
CHUNKS = st.text(alphabet=st.characters(blacklist_characters="/", blacklist_categories=("Cs",)), max_size=24)
KEYS = st.lists(CHUNKS, min_size=1, max_size=14).map("/".join)


@given(NAMES)
@settings(max_examples=500, deadline=None)
def test_topic_name_problem_is_rmws_validation(name):
    assert (ros2.topic_name_problem(name) is None) == rmw_accepts(name)


@given(KEYS)
@settings(max_examples=300, deadline=None)
def test_every_key_becomes_a_valid_ros2_name_that_reads_back(key):
    topic = ros2.key_topic(key)
    assert ros2.topic_name_problem(topic) is None and rmw_accepts(topic) and design_tokens(topic), topic
    shortened = topic.rsplit("/", 1)[1].startswith("x_h")     # too long for ROS 2: its key is in the metadata
    assert ros2.topic_key(topic) == (None if shortened else key)
    assert not shortened or len(topic) > 200


@given(KEYS, KEYS)
@settings(max_examples=200, deadline=None)
def test_different_keys_get_different_names(a, b):
    if a != b:
        assert ros2.key_topic(a) != ros2.key_topic(b)


def test_the_swarms_keys_keep_readable_names():
    from zenswarm.core import keys

    assert ros2.key_topic(keys.sim_frame("demo")) == "/zenswarm/demo/sim/frame"
    assert ros2.key_topic(keys.batch("demo", (1, 2), 0, 49)) == "/zenswarm/demo/batch/x1_5f2/x0_2d49"
    assert ros2.key_topic(keys.health("demo", "agents-0-49", 4242)) == "/zenswarm/demo/health/xagents_2d0_2d49/x4242"
    assert ros2.key_topic(keys.alive("demo", "agent", 3)) == "/zenswarm/demo/alive/agent/x3"
    # a key whose name is too long keeps its start and ends in its hash
    long = keys.sim_frame("s" * 64) + "/-" * 40
    assert len(ros2.key_topic(long)) <= 247 and ros2.key_topic(long).startswith("/zenswarm/" + "s" * 64 + "/sim/frame/")
