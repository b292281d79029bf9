"""The [ros2] scenario table: defaults, strictness (a typo is one line naming key and line), checks."""

import pytest

from zenswarm.core.errors import ScenarioError
from zenswarm.core.scenario import Scenario, convert_toml_text

BASE = "[agents]\ncount = 4\nseed = 1\n"


def test_defaults_and_a_full_table():
    assert convert_toml_text(BASE, Scenario).ros2.enabled is False
    s = convert_toml_text(BASE + """
[ros2]
enabled = true
domain_id = 3
namespace = "/lab/swarm"
distro = "humble"
edit_density = true
[ros2.clicked_point]
topic = "/goal_point"
sigma = 0.2
weight = 2.0
[[ros2.robot]]
id = 1
pose = "/tb3_0/odom"
cmd_vel = "/tb3_0/cmd_vel"
""", Scenario)
    r = s.ros2
    assert (r.enabled, r.domain_id, r.namespace, r.distro, r.edit_density) == (True, 3, "/lab/swarm", "humble", True)
    assert (r.clicked_point.topic, r.clicked_point.sigma, r.clicked_point.weight) == ("/goal_point", 0.2, 2.0)
    assert [(b.id, b.pose, b.cmd_vel) for b in r.robot] == [(1, "/tb3_0/odom", "/tb3_0/cmd_vel")]


@pytest.mark.parametrize("table, message", [
    ("[ros2]\nenabeld = true\n", "enabeld"),
    ("[ros2]\ndistro = \"iron\"\n", "distro"),
    ("[ros2.clicked_point]\nsigmaa = 0.1\n", "sigmaa"),
    ("[[ros2.robot]]\nid = 1\npose = \"/odom\"\n", "cmd_vel"),
    ("[[ros2.robot]]\nid = 9\npose = \"/odom\"\ncmd_vel = \"/cmd_vel\"\n", "ros2.robot[0].id = 9"),
    ("[[ros2.robot]]\nid = 1\npose = \"odom\"\ncmd_vel = \"/cmd_vel\"\n", "ros2.robot[0].pose 'odom'"),
    ("[[ros2.robot]]\nid = 1\npose = \"/a\"\ncmd_vel = \"/b\"\n[[ros2.robot]]\nid = 1\npose = \"/c\"\ncmd_vel = \"/d\"\n",
     "listed twice"),
    ("[ros2.clicked_point]\nsigma = 0.0\n", "ros2.clicked_point.sigma must be > 0"),
    ("[ros2]\nnamespace = \"/bad name\"\n", "ros2.namespace"),
])
def test_bad_tables_are_one_line_errors(table, message):
    with pytest.raises(ScenarioError) as err:
        convert_toml_text(BASE + table, Scenario, "scn.toml")
    text = str(err.value)
    assert message in text and "\n" not in text, text


def test_real_robots_refuse_lockstep(tmp_path):
    import threading

    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.session import SessionOptions
    from zenswarm.simworld.process import Sim, settings_from

    s = convert_toml_text(BASE + '[ros2]\nenabled = true\n[[ros2.robot]]\nid = 1\npose = "/odom"\ncmd_vel = "/cmd_vel"\n',
                          Scenario)
    opts = SessionOptions(swarm="t", endpoint="tcp/127.0.0.1:1", insecure=True)
    with pytest.raises(ZenswarmError, match="real robots run in real time"):
        Sim(s, opts, settings_from(s, "lockstep", 1.0, "client"), threading.Event())
    Sim(s, opts, settings_from(s, "realtime", 1.0, "client"), threading.Event())      # real time: fine


def test_the_world_places_a_real_robot_where_it_is():
    import numpy as np

    from zenswarm.simworld.world import World

    w = World([[0, 0], [1, 0], [1, 1], [0, 1]], [[0.2, 0.2], [0.8, 0.8]])
    w.place(1, 0.5, 0.4, 1.0)
    w.step({}, 0.05)
    assert np.allclose(w.pose(1), (0.5, 0.4, 1.0), atol=1e-6)
