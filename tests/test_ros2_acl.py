"""The ROS 2 rows of the hub's access control (core/ros2_acl.py), read back with acl.allowed."""

from zenswarm.core.acl import acl_config, allowed
from zenswarm.core.identity import parse_identity, swarm_identities
from zenswarm.core.ros2_acl import Ros2Access, read_access, write_access
from zenswarm.core.scenario import Scenario, convert_toml_text

BASE = "[agents]\ncount = 4\nseed = 1\n[ros2]\nenabled = true\ndomain_id = 5\n"
ROBOT = '[[ros2.robot]]\nid = 1\npose = "/tb3/odom"\ncmd_vel = "/tb3/cmd_vel"\n'


def acl_for(extra: str = "") -> dict:
    access = Ros2Access.of(convert_toml_text(BASE + extra, Scenario).ros2)
    return acl_config("demo", swarm_identities([[0, 1], [2, 3]]), access)


def test_without_ros2_nobody_gets_ros2_rights():
    acl = acl_config("demo", swarm_identities([[0, 1]]))
    for who in ("ros2", "sim", "agents-0-1"):
        for message in ("put", "declare_subscriber", "liveliness_token"):
            assert not [k for k in allowed(acl, who, "ingress", message) if not k.startswith("zenswarm/")], (who, message)


def test_the_ros2_identity_reads_everything_and_publishes_nothing_by_default():
    acl = acl_for()
    assert allowed(acl, "ros2", "ingress", "put") == []
    assert allowed(acl, "ros2", "ingress", "declare_subscriber") == ["5/**"]
    assert allowed(acl, "ros2", "ingress", "liveliness_token") == ["@ros2_lv/5/**"]
    assert "@ros2_lv/5/**" in allowed(acl, "ros2", "ingress", "liveliness_query")


def test_edit_density_and_real_robots_open_exactly_their_topics():
    acl = acl_for("edit_density = true\n" + ROBOT)
    assert allowed(acl, "ros2", "ingress", "put") == ["5/tb3/odom/*/*", "5/clicked_point/*/*"]
    sim_puts = allowed(acl, "sim", "ingress", "put")
    assert {"5/zenswarm/*/pose/*/*", "5/tf/*/*", "5/zenswarm/density/*/*", "5/tb3/cmd_vel/*/*"} <= set(sim_puts)
    assert {"5/tb3/odom/*/*", "5/clicked_point/*/*"} <= set(allowed(acl, "sim", "ingress", "declare_subscriber"))


def test_each_agent_identity_publishes_its_own_robots_cmd_vel():
    acl = acl_for()
    assert [k for k in allowed(acl, "agents-2-3", "ingress", "put") if k.startswith("5/")] == [
        "5/zenswarm/robot_2/cmd_vel/*/*", "5/zenswarm/robot_3/cmd_vel/*/*"]
    assert [k for k in allowed(acl, "agents-2-3", "ingress", "liveliness_token") if k.startswith("@ros2_lv")] == [
        "@ros2_lv/5/*/*/*/*/*/%zenswarm/host_2_3/**"]
    assert "5/zenswarm/cells/*/*" in allowed(acl, "viewer", "ingress", "put")
    assert parse_identity("ros2").role == "ros2"


def test_the_launcher_leaves_the_grants_for_the_hub(tmp_path):
    access = Ros2Access.of(convert_toml_text(BASE + ROBOT, Scenario).ros2)
    write_access(tmp_path, access)
    assert read_access(tmp_path) == access
    write_access(tmp_path, None)
    assert read_access(tmp_path) is None
