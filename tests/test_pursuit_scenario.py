"""End to end with real processes: simulated vehicles, bridge, pursuer agents, evader/referee.

The section-3.4 scenario captures the target, and the relay captures faster than the
single-pursuer baseline; killing the active pursuer's process hands the role to another, never
with two active for longer than about one round.
"""

import json
import math
import re
import subprocess
import sys

import pytest
from mavlink_helpers import free_port_offset

from zenswarm.bridge.pursuit_launch import launch_pursuit
from zenswarm.cli.report import active_segments
from zenswarm.core.session import free_port

pytestmark = pytest.mark.processes
ROUND_S = 0.1


def copy_scenario(tmp_path, **replace):
    """The section-3.4 scenario on MAVLink ports free now (fixed ones collide between test runs)."""
    text = open("scenarios/pursuit_wind.toml").read()
    text = text.replace("port_offset = 0", f"port_offset = {free_port_offset(12)}")
    for key, value in replace.items():
        text = re.sub(rf"(?m)^{key} = .*$", f"{key} = {value}", text)
    path = tmp_path / "scenario.toml"
    path.write_text(text)
    return path


def test_relay_captures_and_beats_the_single_pursuer(tmp_path, section_34_chase):
    path = copy_scenario(tmp_path)
    relay, _ = section_34_chase
    single = launch_pursuit(path, single_pursuer=relay["active_sequence"][0], zenoh_port=free_port())
    assert relay["captured"] and relay["vehicles_ready_at_start"] == 12
    assert relay["active_sequence"][0] == relay["offline"]["active_sequence"][0] == 11
    assert len(relay["active_sequence"]) >= 2  # a real relay: the role was handed over
    assert relay["max_overlap_s"] <= 2 * ROUND_S
    single_time = single["capture_time_s"] if single["captured"] else float("inf")
    assert relay["capture_time_s"] < single_time
    assert single["active_sequence"] == [11]
    for v in relay["mavlink"]:
        assert v["bad_datagrams"] == 0 and v["vehicle_setpoints"] > 0 and v["bridge_received"] > 0
    assert relay["latency_setpoint_to_motion"]["n"] >= 1
    assert relay["failsafes_in_chase"] == 0
    # the target's truth is simworld's: integrated there from the evader's commands (v_T from t0)
    world = relay["target_world"]
    assert world["commands"] > 0 and world["published"] > 0
    # on the straight line from (4, 4) along v_T = (-0.4, -0.5), about |v_T| t_capture along it: not
    # exactly, since real processes under load start and stop it a few commands early or late (the
    # world holds a command for 0.5 s, the referee hears the capture one state late)
    offset = [world["position_m"][0] - 4.0, world["position_m"][1] - 4.0]
    along = -(offset[0] * 0.4 + offset[1] * 0.5) / math.hypot(0.4, 0.5)
    assert abs(offset[0] * 0.5 - offset[1] * 0.4) / math.hypot(0.4, 0.5) < 0.05
    assert along == pytest.approx(math.hypot(0.4, 0.5) * relay["capture_time_s"], rel=0.2)
    assert relay["target_final_m"] == pytest.approx(world["position_m"], abs=0.05)


SMALL = """
[agents]
positions = [[-0.8, -0.1], [1.8, 0.9], [2.6, 7.3], [6.5, 4.9]]
"""


def test_killed_active_pursuer_is_replaced(tmp_path):
    path = copy_scenario(tmp_path, start_s="10.0")
    text = path.read_text()
    text = re.sub(r"(?ms)^positions = \[.*?^\]\n", "positions = [[-0.8, -0.1], [1.8, 0.9], [2.6, 7.3], [6.5, 4.9]]\n",
                  text)
    path.write_text(text)
    result = launch_pursuit(path, zenoh_port=free_port(), kill={3: 0.5})  # pursuer 3 is the first active one; killed at tau = 0.5 s
    seq = result["active_sequence"]
    assert seq[0] == 3 and len(seq) >= 2 and 3 not in seq[1:]
    assert result["captured"] and result["captured_by"] != 3
    assert result["max_overlap_s"] <= 2 * ROUND_S
    # the referee's paths and capture point, as the report's map draws them
    paths, catcher = result["paths"], result["captured_by"]
    assert len(paths["pursuers"]) == 4 and len(paths["t"]) == len(paths["target"]) > 10
    assert paths["t"][-1] == pytest.approx(result["capture_time_s"], abs=0.2)
    last = paths["pursuers"][catcher][-1]
    assert math.dist(last, result["capture_point_m"]) <= 0.5 + 0.2  # capture radius + one sample of motion
    assert math.dist(paths["target"][-1], result["capture_point_m"]) <= 0.2
    segments = active_segments(result)
    assert [p for p, _, _ in segments] == seq and segments[0][1] == 0.0
    assert segments[-1][2] == result["capture_time_s"]
    (tmp_path / "run.json").write_text(json.dumps(result))
    rep = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "report", str(tmp_path / "run.json"),
                          "--png", str(tmp_path / "run.png"), "--json"], capture_output=True, text=True, timeout=60)
    assert rep.returncode == 0 and json.loads(rep.stdout)["kind"] == "pursuit", rep.stderr
    assert (tmp_path / "run.png").stat().st_size > 20_000


def test_spdg_evader_turns_away_and_is_still_captured(tmp_path):
    """The suicidal-pedestrian target (evader.strategy = "spdg") end to end with 4 pursuers: the
    world integrates its turning path (far from the straight line), the relay still captures.
    (The relay's overlap bound is asserted by the two tests above and the pure relay tests.)"""
    path = copy_scenario(tmp_path, start_s="10.0", strategy='"spdg"')
    text = re.sub(r"(?ms)^positions = \[.*?^\]\n", "positions = [[-0.8, -0.1], [1.8, 0.9], [2.6, 7.3], [6.5, 4.9]]\n",
                  path.read_text())
    path.write_text(text)
    result = launch_pursuit(path, zenoh_port=free_port())
    assert result["captured"] and result["evader_strategy"] == "spdg"
    t, world = result["capture_time_s"], result["target_world"]
    straight = [4.0 - 0.4 * t, 4.0 - 0.5 * t]
    assert world["commands"] > 0 and math.dist(world["position_m"], straight) > 0.5
    assert math.dist(world["position_m"], [4.0, 4.0]) <= 0.64 * t + 0.1  # never faster than v_e


def test_hosted_pursuers_capture_as_one_process_per_pursuer_does(tmp_path):
    path = copy_scenario(tmp_path)
    relay = launch_pursuit(path, zenoh_port=free_port(), agents_per_process=6)    # two hosts of six pursuers
    assert relay["captured"] and relay["vehicles_ready_at_start"] == 12
    assert relay["active_sequence"][0] == relay["offline"]["active_sequence"][0] == 11
    assert len(relay["active_sequence"]) >= 2 and relay["max_overlap_s"] <= 2 * ROUND_S
    assert relay["failsafes_in_chase"] == 0
