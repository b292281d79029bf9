"""The leader-follower loop in one process: marks reached, distances kept, force resists."""

import json
import subprocess
import sys
from pathlib import Path

import msgspec
import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi import loop
from zenswarm.hsi.devices import KeyboardDevice, ScriptedDevice, load_path, path_through_marks
from zenswarm.hsi.settings import LeaderFollower, load_leader_follower

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "leader_follower.toml"


def test_shipped_scenario_and_script_reach_both_marks():
    s = load_leader_follower(SCENARIO)
    device = load_path(SCENARIO.parent / s.script)
    trace = loop.run(s, device)
    summary = loop.summarise(trace, s)
    assert summary["reached_all"] and summary["time_to_mark"][0] < summary["time_to_mark"][1]
    assert summary["max_edge_error_m"] < 0.08                  # followers keep their distances
    assert 0 <= summary["M_min"] < summary["M_max"] <= 4 + 1e-9
    # the leader ends on the last mark, as the script was built to do (up to one tick, 0.1 m/s * 0.05 s,
    # at each of the two switches that fall between ticks)
    assert np.linalg.norm(trace.positions[-1][4] - np.array(s.marks[1])) < 2 * 0.1 * 0.05 + 1e-9
    for (fx, fy, fz), m, t in zip(trace.force, trace.m, trace.t):
        x, z = device.sample(t)
        assert fy == 0.0 and fx * x <= 0 and fz * z <= 0          # always resists
        assert np.hypot(fx, fz) <= np.hypot(x, z) + 1e-15          # never harder than the push
        assert (m is None) == (x == 0 and z == 0)


def test_script_builder_is_exact_for_an_integrating_leader():
    dev = path_through_marks([0.0, 0.0], [[1.0, 0.0], [1.0, 1.0]], speed=0.2, device_gain=10.0, pause=0.5)
    dt, p = 0.01, np.zeros(2)
    for k in range(int(dev.end_time / dt) + 10):
        p += dt * 10.0 * np.array(dev.sample(k * dt + 1e-9))
    np.testing.assert_allclose(p, [1.0, 1.0], atol=1e-6)


def test_keyboard_device_feels_resistance_as_slower_motion():
    s = msgspec.structs.replace(LeaderFollower(), duration_s=3.0)
    free, pushed = ScriptedDevice(((0.0, 0.0, 0.01),)), KeyboardDevice(step=0.01)
    pushed.press("w")
    a = loop.run(s, free)
    b = loop.run(s, pushed)
    moved = lambda tr: np.linalg.norm(tr.positions[-1][4] - tr.positions[0][4])  # noqa: E731
    # sideways push on the pendant leader: M~ ~ 0, force ~ full, so the motorless device barely moves
    assert moved(b) < 0.5 * moved(a)
    assert pushed.command(0.0, (0.0, -0.01)) == (0.0, 0.0)


def test_settings_errors_name_the_field(tmp_path):
    bad = tmp_path / "s.toml"
    head = "[agents]\npositions = [[0.1, 0.1], [0.2, 0.1], [0.3, 0.1], [0.4, 0.1], [0.5, 0.1]]\n"
    bad.write_text(head + "[leader_follower]\nleaders = [4]\nmap = 'cubic'\n")
    with pytest.raises(ZenswarmError, match="leader_follower.map"):
        load_leader_follower(bad)
    bad.write_text(head + "[leader_follower]\nleaderz = [4]\n")
    with pytest.raises(ZenswarmError, match=r"s.toml:4: unknown key .leaderz."):
        load_leader_follower(bad)
    bad.write_text(head + "[leader_follower]\nedges = [[0, 1], [3, 4]]\n")
    with pytest.raises(ZenswarmError, match="connected"):
        load_leader_follower(bad)
    with pytest.raises(ZenswarmError, match="increase"):
        ScriptedDevice(((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)))
    bad.write_text(head + "[leader_follower]\nleaders = [7]\n")
    with pytest.raises(ZenswarmError, match="leader id 7"):
        load_leader_follower(bad)
    good = load_leader_follower(SCENARIO)
    assert good.positions == [[0.0, 0.0], [0.3, 0.0], [0.45, 0.26], [0.6, 0.0], [0.9, 0.0]]


def test_simulate_cli_json(tmp_path):
    from click.testing import CliRunner

    from zenswarm.cli.hsi import hsi

    png, rrd = tmp_path / "lf.png", tmp_path / "lf.rrd"
    out = CliRunner().invoke(hsi, ["simulate", str(SCENARIO), "--plot", str(png), "--rrd", str(rrd), "--json"])
    assert out.exit_code == 0, out.output
    data = json.loads(out.output)
    assert data["reached_all"] and set(data) >= {"time_to_mark", "mean_force", "M_min", "M_max"}
    assert png.stat().st_size > 10_000 and rrd.stat().st_size > 10_000


def test_game_controller_events_move_the_device(tmp_path):
    from zenswarm.hsi.devices import JS_AXIS, JS_EVENT, JS_INIT, JoystickDevice

    events = np.array([(0, 0, JS_AXIS | JS_INIT, 0), (0, 0, JS_AXIS | JS_INIT, 1),      # initial state
                       (5, 32767, JS_AXIS, 0), (6, -16384, JS_AXIS, 1),              # right, half up
                       (7, 1, 0x01, 3)], dtype=JS_EVENT)                             # a button: ignored
    path = tmp_path / "js0"
    path.write_bytes(events.tobytes())
    dev = JoystickDevice(str(path), limit=0.02, dead_zone=0.1)
    assert dev.sample(0.0) == pytest.approx((0.02, 0.01), abs=1e-6)
    assert dev.command(0.0, (-0.01, -0.005)) == pytest.approx((0.01, 0.005), abs=1e-6)   # resisted
    dev.close()
    with pytest.raises(ZenswarmError, match="cannot open game controller"):
        JoystickDevice(str(tmp_path / "missing"))


def test_launch_refuses_a_bad_leader_follower_table_before_starting_anything(tmp_path):
    bad = tmp_path / "lf.toml"
    bad.write_text("[agents]\npositions = [[0.1, 0.1], [0.2, 0.1], [0.3, 0.1], [0.4, 0.1], [0.5, 0.1]]\n"
                   "[leader_follower]\nleaderz = [4]\n")
    out = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "launch", str(bad), "--headless"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "lf.toml:4: unknown key 'leaderz' in [leader_follower]" in out.stderr and out.stderr.count("\n") == 1
