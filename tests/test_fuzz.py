"""Fuzzing, short and deterministic (``derandomize=True``: the same inputs on every CI run), and one
regression test per bug the fuzzing found. The targets and their invariants are in
tests/fuzzing/; ``python benchmarks/fuzz.py --budget SECONDS`` runs them for longer.
"""

import contextlib
import io
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fuzzing import (
    AUTOPILOT,
    BRIDGE,
    DENSITY_EDITS,
    DENSITY_STATES,
    DRIVE,
    NEIGHBOURS,
    ROOT,
    SCENARIO_FILES,
    SCENARIOS,
    WIRE,
    check_console,
    check_density_state,
    console_lines,
    live_console,
)
from hypothesis import HealthCheck, given, settings

from zenswarm.core.errors import ZenswarmError

CI = settings(derandomize=True, deadline=None, database=None, suppress_health_check=list(HealthCheck))


@pytest.mark.parametrize("target,examples", [(WIRE, 300), (DENSITY_EDITS, 60), (DENSITY_STATES, 300), (DRIVE, 200),
                                             (NEIGHBOURS, 60), (AUTOPILOT, 30), (BRIDGE, 40), (SCENARIOS, 200)],
                         ids=lambda t: getattr(t, "name", ""))
def test_fuzz_target_holds_its_invariants(target, examples):
    settings(CI, max_examples=examples)(given(target.strategy)(target.check))()


@pytest.mark.processes
def test_fuzz_console_lines_against_a_live_density_holder():
    with live_console() as harness:
        settings(CI, max_examples=80)(given(console_lines())(lambda line: check_console(harness, line)))()


def test_a_group_alone_prints_its_help_not_an_error():
    """'density' alone at the console printed 'error: Usage: ...' and the whole help (found by fuzzing)."""
    from zenswarm.cli.operator import repl_group
    from zenswarm.operator.console import Console

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        Console(repl_group, {}).onecmd("density")
    assert out.getvalue().startswith("Usage: density") and "error" not in out.getvalue()


# ---- regressions: each bug the fuzzing found, as the input that found it -------------------------

def test_an_absurd_command_cannot_make_a_robot_pose_nan():
    """omega = u / lookahead overflowed to inf for |u| ~ 1e308 and the wheel-limit scaling made it
    inf * 0 = NaN: the robot's pose went NaN and every receiver dropped its poses."""
    from zenswarm.simworld.drive import unicycle_from_velocity

    DRIVE.check(((1.7e308, 1.7e308), 0.3))
    v, w = unicycle_from_velocity(1e308, 1e308, 0.3, 0.02, 0.053, 0.4)
    assert (v, w) == pytest.approx(unicycle_from_velocity(1.0, 1.0, 0.3, 0.02, 0.053, 0.4))  # the same direction


@pytest.mark.parametrize("raw", [
    {"type": "frame", "v": 1, "tick": 1, "t_s": 0.0, "ids": [0, 1], "x_m": [0.5], "y_m": [0.5, 0.6], "theta_rad": [0, 0]},
    {"type": "pursuit_event", "v": 1, "kind": "capture", "t_s": 1.0, "pursuer": -5},
])
def test_decode_refuses_a_ragged_frame_and_a_pursuer_id_out_of_range(raw):
    """A Frame whose lists differ in length decoded fine and then raised IndexError in the launcher's
    monitor and the viewer (they index x_m by the position of an id); PursuitEvent.pursuer took any
    int. Both are now refused at the door, counted as 'schema'."""
    import msgspec

    from zenswarm.core import wire

    kind = wire.Frame if raw["type"] == "frame" else wire.PursuitEvent
    stats = wire.WireStats()
    assert wire.decode(msgspec.msgpack.encode(raw), kind, stats) is None and stats.by_reason["schema"] == 1
    WIRE.check((kind, msgspec.msgpack.encode(raw)))


def test_a_neighbour_state_outside_the_domain_is_refused_not_projected():
    """A well-formed state 1e6 m away was projected onto the boundary and used as a phantom
    neighbour (coverage), or chased at vmax (leader-follower); now the host of either role refuses
    such a round-0 entry, counted, and keeps the plausible one beside it."""
    import time
    from types import SimpleNamespace

    from runtime_helpers import host_for

    from zenswarm.core import keys, wire

    for path, role in ((ROOT / "scenarios/coverage.toml", "coverage"), (ROOT / "scenarios/leader_follower.toml",
                                                                          "leader-follower")):
        host = host_for(path, ids=(2,), role=role)
        batch = wire.ExchangeBatch(tick=1, round=0, lo=3, hi=4, stamp=time.time(),
                                   entries=wire.pack([3, 4], [1e6, 0.5], [0.5, 0.0], [0.0, 0.0]))
        host.exchange.file([SimpleNamespace(key_expr=keys.batch("default", (0, 0), 3, 4), payload=wire.encode(batch))])
        assert host.exchange.box.values(1, 0, {3, 4}) == {4: (0.5, 0.0, 0.0)}, role
        assert host.stats.by_reason["out-of-domain"] == 1, role


def test_a_target_command_faster_than_the_target_is_clamped():
    """The world integrated any TargetCommand: a 1e3 m/s one teleported the target. Now it is clamped
    to the scenario's top target speed (direction kept) and counted."""
    from mavlink_helpers import free_port_offset

    from zenswarm.core.config import convert_toml_text
    from zenswarm.core.scenario import Scenario
    from zenswarm.simworld.uav_fleet import world_from_scenario

    text = (ROOT / "scenarios/pursuit_wind.toml").read_text()
    scn = convert_toml_text(text.replace("port_offset = 0", f"port_offset = {free_port_offset(12)}"), Scenario)
    fleet, link = world_from_scenario(scn)
    fleet.close()
    target = link.target
    target.command(-1e3, -1.25e3, now=0.0, moving=True)
    target.step(0.5)  # at 0.64 m/s along (-0.4, -0.5)
    assert target.position.tolist() == pytest.approx([4.0 - 0.2, 4.0 - 0.25]) and target.clamped == 1
    target.command(1.7e308, 1.7e308, now=1.0, moving=True)
    target.step(1.5)
    assert np.all(np.isfinite(target.position)) and target.clamped == 2


def test_a_setpoint_past_float32_no_longer_kills_the_bridge():
    """A finite VehicleSetpoint of 1e300 m/s reached the MAVLink encoder, whose float32 pack raised
    OverflowError in the bridge's loop; now setpoints beyond max_setpoint_m_s are refused, counted."""
    from zenswarm.bridge.link import VehicleLink

    link = VehicleLink(1)
    link.step, link.alive, link.last_heartbeat = "ready", True, 0.0
    link.set_velocity([0.5, 0.0, 0.0], 0.0)
    link.set_velocity([1e300, 0.0, 0.0], 0.01)
    link.set_velocity([1e3, 0.0, 0.0], 0.02)
    sent = [m for m in link.poll(0.05) if m.get_type() == "SET_POSITION_TARGET_LOCAL_NED"]
    for m in sent:
        m.pack(link.mav)
    assert link.counters["refused_setpoints"] == 2
    assert [(m.vx, m.vy) for m in sent] == [(0.0, 0.5)]  # the last good one (NED: north, east)


@pytest.mark.parametrize("density", [
    {"floor": 0.05, "gaussian": [{"name": "g", "weight": 1.0, "sigma": 0.1, "mean": {"": 0.0, "0": 0.0}}]},
    {"floor": 0.05, "gaussian": [{"name": "g", "weight": 1.0, "sigma": 0.1, "keyframes": {"times": 3, "points": 1}}]},
])
def test_a_density_of_the_wrong_shape_is_a_clear_error(density):
    """A mean given as a table of length 2 raised KeyError (and keyframes as numbers TypeError)
    out of Density.from_dict: a traceback from a scenario file, a dead callback in an agent."""
    from zenswarm.core.density import Density

    with pytest.raises(ZenswarmError, match=r"density\.gaussian\[0\]\.(mean|keyframes)"):
        Density.from_dict(density)
    check_density_state(density)


@pytest.mark.parametrize("wind,key", [({"kind": []}, "kind"), ({"kind": "uniform", "velocity": [{}, 1]}, "velocity"),
                                      ({"kind": "affine", "A": "x"}, "A"), ({"kind": "vortex", "vortices": [1]}, "vortices")])
def test_a_wind_of_the_wrong_type_is_a_clear_error(wind, key):
    """wind kind = [] raised TypeError (unhashable), other shapes TypeError or ValueError from numpy."""
    from zenswarm.core.wind import wind_from_dict

    with pytest.raises(ZenswarmError, match=key):
        wind_from_dict(wind)


@pytest.mark.parametrize("name,edit,key", [
    ("scenarios/leader_follower.toml", ("[0.3, 0.0], [0.45", "[], [0.45"), r"agents\.positions"),  # was numpy's text
    ("scenarios/leader_follower_path.toml", (None, "points = []\n"), "points"),  # was "needs at least one point"
])
def test_a_shape_error_in_a_file_names_the_key(tmp_path, name, edit, key):
    text = (ROOT / name).read_text()
    text = text.replace(*edit) if edit[0] else edit[1]
    path = tmp_path / Path(name).name
    path.write_text(text)
    (tmp_path / "leader_follower_path.toml").write_text((ROOT / "scenarios/leader_follower_path.toml").read_text()) \
        if name != "scenarios/leader_follower_path.toml" else None
    with pytest.raises(ZenswarmError, match=key):
        SCENARIO_FILES[name](path)


@pytest.mark.parametrize("name,edit,key", [
    ("scenarios/reach_vortex.toml", ("grid = ", "grid = 40000 #"), "domain.grid must be 21..2001"),
    ("docs/control_lq_game.toml", ("N = 50", "N = 1000000000"), "N must be in 1..100000"),
    ("scenarios/coverage.toml", ("count = 12", "count = 1000000000"), r"agents.count must be in 1..10000"),
])
def test_a_size_that_would_exhaust_memory_is_refused(tmp_path, name, edit, key):
    """The long campaign's reach file with grid = 40000 took 23 GB before the OOM killer ended it;
    an LQ horizon N or an agent count of 1e9 would do the same. Sizes have upper bounds now."""
    text = (ROOT / name).read_text()
    assert edit[0] in text
    path = tmp_path / Path(name).name
    path.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ZenswarmError, match=key):
        SCENARIO_FILES[name](path)


def test_an_unknown_key_with_a_newline_stays_one_line():
    """A quoted TOML key "\\n" came back raw inside "unknown key '...'": a two-line error (campaign)."""
    from zenswarm.core.config import convert_toml_text
    from zenswarm.core.scenario import Scenario

    with pytest.raises(ZenswarmError) as err:
        convert_toml_text('[domain]\n"\\n" = 0.0\n', Scenario)
    assert "\n" not in str(err.value) and "unknown key '\\n' in [domain]" in str(err.value)


# ---- the CLI itself: a few real subprocesses ----------------------------------------------------------

@pytest.mark.processes
@pytest.mark.parametrize("name,args,edit,key", [
    ("scenarios/coverage.toml", ["coverage", "cells", "{path}"], ("kappa = 1.0", "kappa = nan"), "kappa"),
    ("scenarios/pursuit_wind.toml", ["launch", "{path}", "--headless"], ('kind = "uniform"', "kind = []"), "kind"),
    ("scenarios/leader_follower.toml", ["launch", "{path}", "--headless"],
     ("[0.3, 0.0], [0.45", "[], [0.45"), "agents.positions"),
    ("scenarios/reach_vortex.toml", ["reach", "ttc", "--scenario", "{path}"], ("[evader]", "[evader]\nspeeed = 1"),
     "speeed"),
    ("games/data/zvd_report.toml", ["games", "zvd", "--scenario", "{path}"], ("dt = 0.01", "dt = 0.01\nx = 1"), "'x'"),
    ("docs/control_lq_game.toml", ["control", "gtddp", "--problem", "{path}"], ("N = 50", 'N = "fifty"'), "N"),
])
def test_the_cli_refuses_a_mutated_file_with_one_line(tmp_path, name, args, edit, key):
    text = (ROOT / name).read_text()
    assert edit[0] in text
    path = tmp_path / "mutated.toml"
    path.write_text(text.replace(edit[0], edit[1], 1))
    proc = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *(a.format(path=path) for a in args)],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and key in lines[0], proc.stderr


def test_the_drive_prescaling_changes_no_feasible_command():
    """The bound below which commands are untouched is above every command the wheels can follow."""
    from zenswarm.simworld.drive import unicycle_from_velocity

    rng = np.random.default_rng(0)
    for _ in range(200):
        u = rng.normal(size=2) * 10 ** rng.uniform(-3, 3)
        theta = rng.uniform(-math.pi, math.pi)
        v, w = unicycle_from_velocity(*u, theta, 0.02, 0.053, 0.4)
        c, s = math.cos(theta), math.sin(theta)
        v0, w0 = c * u[0] + s * u[1], (-s * u[0] + c * u[1]) / 0.02
        k = min(1.0, 0.4 / (abs(v0) + abs(w0) * 0.053 / 2))
        assert (v, w) == pytest.approx((v0 * k, w0 * k), rel=1e-12, abs=1e-15)
