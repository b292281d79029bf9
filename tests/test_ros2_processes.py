"""The swarm seen and driven from ROS 2, with real processes: ``zenswarm launch --ros2`` on one
side, and on the other ``tests/ros2_peer.py``, a ROS 2 participant written on plain zenoh +
rosbags that shares no code with zenswarm. It discovers the swarm from the liveliness tokens,
receives robot 3's pose, clicks a point and sees the density version rise, and plays a
TurtleBot (odometry out, cmd_vel in) that covers with the simulated robots. The run is on the
secure default: the peer is a client of the hub as identity ``ros2``, with the
``ZENOH_CONFIG_OVERRIDE`` docs/ros2.md gives rmw_zenoh, and may publish only what the scenario
lists."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from runtime_helpers import stop, wait_until, zenswarm

from zenswarm.core.identity import default_credentials_dir
from zenswarm.core.ros2_acl import zenoh_config_override
from zenswarm.core.session import free_port

pytestmark = pytest.mark.processes

PEER = Path(__file__).with_name("ros2_peer.py")
ROOT = Path(__file__).resolve().parents[1]
SCENARIO = """
[domain]
polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]
[agents]
positions = [[0.5, 0.5], [0.2, 0.15], [0.15, 0.3], [0.35, 0.2], [0.3, 0.35], [0.12, 0.5]]
[density]
floor = 0.2
[[density.gaussian]]
name = "blob"
weight = 1.0
sigma = 0.2
mean = [0.5, 0.5]
[control]
law = "tvd-d1"
dt = 0.05
[sim]
mode = "realtime"
[runtime]
agents_per_process = 3
[ros2]
edit_density = true
[[ros2.robot]]
id = 0
pose = "/tb3/odom"
cmd_vel = "/tb3/cmd_vel"
"""


@dataclass(frozen=True)
class Swarm:
    endpoint: str
    override: str          # ZENOH_CONFIG_OVERRIDE of a ROS 2 node on the ros2 identity


def peer(swarm: Swarm, *args: str, timeout: float = 60.0) -> dict:
    done = subprocess.run([sys.executable, str(PEER), "--connect", swarm.endpoint, "--override", swarm.override, *args],
                          capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result.pop("imported_zenswarm") is False
    return result


@pytest.fixture(scope="module")
def swarm(tmp_path_factory):
    """A secure launch (mutual TLS, default-deny access control): the peer joins as identity ros2."""
    folder = tmp_path_factory.mktemp("ros2")
    (folder / "scn.toml").write_text(SCENARIO)
    endpoint = f"tls/127.0.0.1:{free_port()}"
    env = dict(os.environ, XDG_STATE_HOME=str(folder / "state"))
    proc = zenswarm("launch", str(folder / "scn.toml"), "--ros2", "--headless", "--duration", "120",
                    "--swarm", "ros2test", "--endpoint", endpoint, cwd=folder, env=env)
    lines: list[str] = []

    def started() -> bool:
        line = proc.stdout.readline()
        lines.append(line)
        return line.lstrip().startswith("t =") or proc.poll() is not None   # the sim ticks
    try:
        assert wait_until(started, 120, 0), "".join(lines)
        assert proc.poll() is None, "".join(lines) + proc.stderr.read()
        assert any("identity 'ros2'" in line for line in lines), "".join(lines)
        identity = default_credentials_dir("ros2test", env) / "ros2"
        yield Swarm(endpoint, zenoh_config_override(identity, endpoint))
    finally:
        stop(proc, timeout=30)


def test_an_independent_ros2_participant_discovers_the_swarm(swarm):
    g = peer(swarm, "discover")
    assert {"/zenswarm/sim", "/zenswarm/density", "/zenswarm/monitor", "/zenswarm/host_0_2",
            "/zenswarm/host_3_5"} <= set(g["nodes"])
    topics = {name: (dds, h) for name, dds, h in g["topics"]}
    assert topics["/zenswarm/robot_3/pose"] == (
        "geometry_msgs::msg::dds_::PoseStamped_", "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8")
    assert topics["/zenswarm/robot_3/cmd_vel"][0] == "geometry_msgs::msg::dds_::Twist_"
    assert topics["/tb3/cmd_vel"][0] == "geometry_msgs::msg::dds_::Twist_"      # the real robot's commands
    assert "/zenswarm/robot_0/pose" in topics and "/zenswarm/robot_0/cmd_vel" not in topics
    for name in ("/tf", "/zenswarm/density", "/zenswarm/cells"):
        assert name in topics, name
    assert {"/clicked_point", "/tb3/odom"} <= set(g["subscriptions"])


def test_it_receives_robot_3s_pose(swarm):
    samples = peer(swarm, "echo", "/zenswarm/robot_3/pose", "--count", "3")["samples"]
    assert len(samples) == 3
    for s in samples:
        assert s["frame"] == "map" and s["attachment_bytes"] == 33
        assert 0 <= s["x"] <= 1 and 0 <= s["y"] <= 1
    assert [s["seq"] for s in samples] == sorted(s["seq"] for s in samples)


def test_it_receives_a_hosted_robots_twist_and_the_tf_of_all(swarm):
    """The hosts' Twist and the sim's /tf, packed without rosbags, decode by rosbags in the peer."""
    samples = peer(swarm, "echo", "/zenswarm/robot_3/cmd_vel", "--count", "3")["samples"]
    assert len(samples) == 3
    for s in samples:     # a unicycle command: forward speed and turn rate, nothing else
        assert s["linear"][1:] == [0.0, 0.0] and s["angular"][:2] == [0.0, 0.0] and s["attachment_bytes"] == 33
        assert all(math.isfinite(v) for v in s["linear"] + s["angular"])
    assert [s["seq"] for s in samples] == sorted(s["seq"] for s in samples)
    tf = peer(swarm, "echo", "/tf", "--count", "1")["samples"][0]
    assert {tuple(f) for f in tf["frames"]} >= {("map", f"zenswarm/robot_{i}") for i in range(1, 6)}
    assert all(0 <= x <= 1 and 0 <= y <= 1 for x, y in tf["xy"])


def test_a_clicked_point_raises_the_density_version(swarm):
    r = peer(swarm, "click", "0.8", "0.2")
    assert r["after"] == r["before"] + 1


def test_a_turtlebot_covers_with_the_swarm_and_stops_without_odometry(swarm):
    """Robot 0 is a ROS 2 robot: odometry out, cmd_vel in. It starts far from its centroid and
    ends near it; silent for 3 s, it gets a zero Twist and no other command until it speaks again."""
    quiet = (5.0, 8.0)
    r = peer(swarm, "turtlebot", "--odom", "/tb3/odom", "--cmd-vel", "/tb3/cmd_vel", "--cells", "/zenswarm/cells",
             "--x", "0.9", "--y", "0.9", "--seconds", "14", "--silent-from", str(quiet[0]),
             "--silent-to", str(quiet[1]))
    track, cmds, c = r["track"], r["commands"], r["own_centroid"]
    assert c is not None, "no cell holds the TurtleBot: it did not join the coverage"
    start, end = track[0][1:], track[-1][1:]
    assert math.dist(end, c) < 0.3 * math.dist(start, c), (start, end, c)
    during = [x for x in cmds if quiet[0] <= x[0] < quiet[1]]
    zero = [n for n, x in enumerate(during) if x[1:] == [0.0, 0.0]]
    assert zero, f"no zero Twist while silent: {during}"
    assert all(x[1:] == [0.0, 0.0] for x in during[zero[0]:]), during
    assert any(x[0] >= quiet[1] and x[1:] != [0.0, 0.0] for x in cmds), "no command after it came back"


def test_the_ros2_identity_publishes_only_what_the_scenario_lists(swarm):
    """The hub relays its real robot's pose topic, and drops a put on a swarm topic it does not own."""
    assert peer(swarm, "relay", "/tb3/odom")["received"] > 0
    assert peer(swarm, "relay", "/zenswarm/robot_3/pose")["received"] == 0


@pytest.mark.parametrize("distro", ["jazzy", "humble"])
def test_the_uav_world_publishes_the_vehicles_and_the_target(tmp_path, distro):
    """A pursuit scenario's simulated fleet with [ros2] on: each UAV's pose and the target's; for
    Humble with its placeholder hash in the keys and tokens, which the peer takes from the graph."""
    from mavlink_helpers import free_port_offset
    from runtime_helpers import hub, options

    text = (ROOT / "scenarios" / "pursuit_wind.toml").read_text()
    text = text.replace("port_offset = 0", f"port_offset = {free_port_offset(12)}\ngcs_port = 0")
    (tmp_path / "uav.toml").write_text(text + f'\n[ros2]\nenabled = true\ndistro = "{distro}"\n')
    opts = options("ros2uav")
    with hub(opts):
        fleet = zenswarm("sim", str(tmp_path / "uav.toml"), "--swarm", opts.swarm, "--endpoint", opts.endpoint,
                         "--insecure")
        try:
            assert '"ready": true' in fleet.stdout.readline()      # its one line before it stops
            plain = Swarm(opts.endpoint, "")
            assert wait_until(lambda: "/zenswarm/uav_11/pose" in {t[0] for t in peer(plain, "discover")["topics"]}, 30)
            hashes = {h for name, _, h in peer(plain, "discover")["topics"] if name.startswith("/zenswarm/")}
            assert hashes == ({"TypeHashNotSupported"} if distro == "humble" else
                              {"RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"})
            uav = peer(plain, "echo", "/zenswarm/uav_0/pose", "--count", "1")["samples"][0]
            target = peer(plain, "echo", "/zenswarm/target/pose", "--count", "1")["samples"][0]
            assert uav["frame"] == "map" and uav["attachment_bytes"] == 33
            assert (round(target["x"], 6), round(target["y"], 6)) == (4.0, 4.0)       # evader.start, before the chase
        finally:
            stop(fleet)
