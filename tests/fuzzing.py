"""Fuzz targets shared by tests/test_fuzz.py (short, derandomised: CI) and benchmarks/fuzz.py (a
bounded campaign that reports inputs tried and failures per target).

A target is a hypothesis strategy and a ``check(case)`` that raises on a real failure: an
exception escaping the code under test, or a broken invariant (stated in each check). The code
under test is the real one: ``core/wire.py decode``, the density holder, the scenario loaders the
CLI calls, the simulated autopilot's and the bridge link's state machines, the operator console.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
import tempfile
import time
import tomllib
import types
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Union, get_args, get_origin

import msgspec
import numpy as np
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from zenswarm.core import wire
from zenswarm.core.errors import ZenswarmError

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Target:
    name: str
    strategy: st.SearchStrategy
    check: Callable[[Any], None]


# ---------------------------------------------------------------------------------------- values
INT64 = st.integers(-(2**63), 2**63 - 1)
FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.sampled_from([0.0, -0.0, 1e6, -1e6, 1e300, -1e300, 1.7e308, 5e-324, 3.5e38]))
INTS = st.one_of(st.integers(-2, 20), st.sampled_from([wire.MAX_ID, wire.MAX_ID + 1, -1, 2**31, 2**63 - 1]),
                 INT64)
SCALARS = st.one_of(FLOATS, INTS, st.text(max_size=12), st.booleans(), st.none())
WILD = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner,
                                                                                        max_size=3), max_leaves=8)


def value_for(t: Any) -> st.SearchStrategy:
    """Values of a wire field's declared type, from the edges of its range and beyond."""
    origin = get_origin(t)
    if origin is Annotated:
        return value_for(get_args(t)[0])
    if origin in (Union, types.UnionType):
        return st.one_of(*(value_for(a) for a in get_args(t)))
    if origin is list:
        return st.lists(value_for(get_args(t)[0]), max_size=6)
    if origin is dict or t is dict:
        return st.dictionaries(st.text(max_size=8), WILD, max_size=4)
    return {float: FLOATS, int: INTS, bool: st.booleans(), str: st.text(max_size=20),
            type(None): st.none()}.get(t, WILD)


# ------------------------------------------------------------------------------- wire messages
@st.composite
def wire_payloads(draw) -> tuple[type, bytes]:
    """(kind, payload): a message dict of ``kind`` with typed-but-extreme or wild field values,
    fields dropped or added, another tag or version; or a valid encoding mangled byte-wise."""
    kind = draw(st.sampled_from(wire.MESSAGES))
    fields = msgspec.structs.fields(kind)
    tag = kind.__struct_config__.tag
    raw: dict[str, Any] = {"type": tag if draw(st.integers(0, 9)) else draw(st.sampled_from(
        [m.__struct_config__.tag for m in wire.MESSAGES] + ["", "nope"]))}
    raw["v"] = wire.WIRE_VERSION if draw(st.integers(0, 9)) else draw(st.sampled_from([0, 2, -1, 1.0, "1"]))
    for f in fields:
        if f.name in ("v",):
            continue
        how = draw(st.integers(0, 19))
        if how == 0:
            continue  # dropped (required fields: refused; defaulted: fine)
        raw[f.name] = draw(WILD if how == 1 else value_for(f.type))
    if draw(st.integers(0, 9)) == 0:
        raw[draw(st.text(min_size=1, max_size=6))] = draw(WILD)
    payload = msgspec.msgpack.encode(raw)
    mangle = draw(st.integers(0, 9))
    if mangle == 1 and payload:
        cut = draw(st.integers(0, len(payload)))
        payload = payload[:cut]
    elif mangle == 2 and payload:
        i = draw(st.integers(0, len(payload) - 1))
        payload = payload[:i] + bytes([draw(st.integers(0, 255))]) + payload[i + 1:]
    elif mangle == 3:
        payload = draw(st.binary(max_size=64))
    return kind, payload


def _id_fields_in_range(msg) -> bool:
    for name in ("id", "pursuer"):
        value = getattr(msg, name, None)
        if value is not None and not 0 <= value <= wire.MAX_ID:
            return False
    return all(0 <= i <= wire.MAX_ID for i in getattr(msg, "ids", []) + getattr(msg, "neighbors", []))


def check_wire(case) -> None:
    """decode never raises; every payload is either accepted (counted in ``received``) or refused
    with exactly one reason; an accepted message is of the asked type, all finite, its ids in
    range, and re-encodes to an equal message."""
    kind, payload = case
    stats = wire.WireStats(log_interval_s=math.inf)
    msg = wire.decode(payload, kind, stats)
    refused = sum(stats.by_reason.values())
    assert (stats.received, refused) == ((1, 0) if msg is not None else (0, 1)), (stats.received, dict(stats.by_reason))
    if msg is not None:
        assert type(msg) is kind
        assert wire._all_finite(msg), msg
        assert _id_fields_in_range(msg), msg
        assert wire.decode(wire.encode(msg), kind) == msg
        if kind is wire.Frame:
            assert len(msg.ids) == len(msg.x_m) == len(msg.y_m) == len(msg.theta_rad), msg


WIRE = Target("wire", wire_payloads(), check_wire)


# ------------------------------------------------------------------- density edits and states
@st.composite
def density_edits(draw) -> bytes:
    """Edits that decode (typed, finite) but carry any op, name, shape or magnitude."""
    floats = st.floats(allow_nan=False, allow_infinity=False) | st.sampled_from([0.0, -1.0, 1e6, 1e300])
    point = st.lists(floats, max_size=3)
    edit = wire.DensityEdit(
        op=draw(st.sampled_from(["add", "move", "remove", "set", "", "ADD", "nope"])),
        name=draw(st.sampled_from(["orbiting", "drifting", "g", ""]) | st.text(max_size=70)),
        mean=draw(point), sigma=draw(floats), weight=draw(floats), velocity=draw(point), to=draw(point),
        over_s=draw(floats),
        density=draw(st.dictionaries(st.sampled_from(["floor", "gaussian", "x"]), WILD, max_size=3)
                     | st.just({"floor": 0.1, "gaussian": [{"name": "a", "weight": 1.0, "sigma": 0.1,
                                                             "mean": [0.5, draw(floats)]}]})))
    return wire.encode(edit)


def check_density_edit(payloads: list[bytes]) -> None:
    """The density holder (simworld's) applies any decoded edit without raising; versions go up by
    exactly one per accepted edit, and every state it holds validates and is finite."""
    from zenswarm.core.density import Density
    from zenswarm.core.scenario import load_scenario
    from zenswarm.simworld.density_keeper import DensityKeeper

    keeper = DensityKeeper(load_scenario(ROOT / "scenarios/coverage.toml").density_field(), lead_s=0.1)
    t = 0.0
    for payload in payloads:
        edit = wire.decode(payload, wire.DensityEdit, wire.WireStats(log_interval_s=math.inf))
        if edit is None:
            continue
        before = keeper.states[-1].version
        ok, message, state = keeper.apply(edit, t)
        assert isinstance(message, str) and "\n" not in message
        assert keeper.states[-1].version == before + (1 if ok else 0)
        for s in keeper.states:
            assert wire.decode(wire.encode(s), wire.DensityState) is not None, s
            Density.from_dict(s.density)
        t += 0.5


DENSITY_EDITS = Target("density-edit", st.lists(density_edits(), min_size=1, max_size=6), check_density_edit)


def check_density_state(raw: dict) -> None:
    """What an agent does with a received DensityState's dict: ``Density.from_dict`` either builds
    a finite density or raises one of the errors the agent catches (ZenswarmError, ValueError,
    TypeError); anything else would kill the agent's callback."""
    from zenswarm.core.density import Density

    try:
        d = Density.from_dict(raw)
    except (ZenswarmError, ValueError, TypeError):
        return
    value = d.phi(np.array([[0.5, 0.5]]), 0.0)
    assert np.all(np.isfinite(value)), (raw, value)


@st.composite
def density_dicts(draw) -> dict:
    base = {"floor": 0.05, "gaussian": [{"name": "g", "weight": 1.0, "sigma": 0.12, "mean": [0.5, 0.5]}]}
    gauss = base["gaussian"][0]
    for _ in range(draw(st.integers(1, 3))):
        where = draw(st.sampled_from(["floor", "g.weight", "g.sigma", "g.mean", "g.cov", "g.velocity", "g.orbit",
                                      "g.name", "g.extra", "gaussian", "extra"]))
        value = draw(WILD)
        if where.startswith("g."):
            gauss[where[2:]] = value
        else:
            base[where] = value
    return base


DENSITY_STATES = Target("density-state", density_dicts(), check_density_state)


# ------------------------------------------------------------------- absurd but well-formed input
def check_drive(case) -> None:
    """simworld applying any finite command (up to 1.8e308 m/s): poses stay finite and in the
    domain, the commanded robot moves no faster than its wheels allow, the others do not move."""
    from zenswarm.simworld.world import World

    (ux, uy), heading = case
    w = World([[0, 0], [1, 0], [1, 1], [0, 1]], [[0.2, 0.2], [0.8, 0.8]], headings=[heading, 0.0],
              max_wheel_speed=0.4)
    before = w.poses()
    dt = 0.05
    w.step({0: (ux, uy)}, dt)
    after = w.poses()
    assert np.all(np.isfinite(after)), after
    assert np.all((after[:, :2] >= -1e-9) & (after[:, :2] <= 1 + 1e-9)), after
    assert math.dist(before[0, :2], after[0, :2]) <= 0.4 * dt * 1.01 + 1e-9
    assert np.allclose(before[1], after[1])


FINITE = st.floats(allow_nan=False, allow_infinity=False)
DRIVE = Target("sim-drive", st.tuples(st.tuples(FINITE, FINITE), st.floats(-4.0, 4.0)), check_drive)


@st.composite
def neighbour_messages(draw) -> list[tuple[str, int, bytes]]:
    """(kind, sender in the key, payload): states and law vectors of any finite magnitude, mostly
    from the sender their key names, some absurd (1e6 m away, 1e3 m/s)."""
    out = []
    coord = st.floats(-0.1, 1.1) | st.sampled_from([1e6, -1e6, 1e300, 1.0001, -0.0001]) | FINITE
    for _ in range(draw(st.integers(1, 12))):
        sender = draw(st.integers(1, 11))
        ident = sender if draw(st.integers(0, 5)) else draw(st.integers(0, wire.MAX_ID))
        tick = draw(st.integers(0, 3))
        if draw(st.booleans()):
            msg = wire.AgentState(tick=tick, id=ident, x_m=draw(coord), y_m=draw(coord),
                                  cell_radius_m=draw(st.floats(0.0, 1.0) | FINITE), stamp=time.time())
            out.append(("state", sender, wire.encode(msg)))
        else:
            msg = wire.LawMsg(tick=tick, id=ident, round=draw(st.integers(0, 16)), zx_m_s=draw(FINITE | st.just(1e3)),
                              zy_m_s=draw(FINITE), stamp=time.time())
            out.append(("law", sender, wire.encode(msg)))
    return out


def check_neighbours(messages) -> None:
    """A coverage agent's exchange callbacks (agents/process.py, no Zenoh needed for them): every
    position that reaches its mailbox is inside the domain (a state from outside is refused and
    counted, never projected onto the boundary as a phantom neighbour), from the sender its key
    names, and every message is either taken or counted."""
    import threading

    from zenswarm.agents.process import Agent, settings_from
    from zenswarm.core.geometry import inside_convex
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.session import SessionOptions

    scn = load_scenario(ROOT / "scenarios/coverage.toml")
    agent = Agent(scn, SessionOptions(), settings_from(scn, 0), threading.Event())
    domain = scn.domain_polygon()
    for kind, sender, payload in messages:
        (agent._on_state if kind == "state" else agent._on_law)(payload, sender)
    for tick in range(4):
        for j, (x, y) in agent.box.get(tick, 0).items():
            assert 1 <= j <= 11 and inside_convex(domain, np.array([x, y]), 1e-3), (j, x, y)
        for rnd in range(1, 17):
            assert all(1 <= j <= 11 for j in agent.box.get(tick, rnd))
    taken = sum(len(agent.box.get(t, r)) for t in range(4) for r in range(17))
    assert taken <= len(messages) and sum(agent.stats.by_reason.values()) + agent.stats.received >= len(messages)


NEIGHBOURS = Target("agent-neighbours", neighbour_messages(), check_neighbours)


# ---------------------------------------------------------------------- MAVLink: the vehicle side
_SRC = mav.MAVLink(None, srcSystem=255, srcComponent=190)
F32 = st.one_of(st.floats(width=32, allow_nan=True, allow_infinity=True),
                st.sampled_from([0.0, 1.0, -1.0, 21196.0, 1e6, 3.4e38, float("nan")]))
U8, U16, U32 = st.integers(0, 255), st.integers(0, 65535), st.integers(0, 2**32 - 1)
I32, I64 = st.integers(-(2**31), 2**31 - 1), st.integers(-(2**63), 2**63 - 1)
COMMANDS = st.one_of(st.sampled_from([mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_CMD_DO_SET_MODE, mav.MAV_CMD_NAV_TAKEOFF,
                                      mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                                      mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAV_CMD_REQUEST_MESSAGE,
                                      mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES]), U16)
TARGET = st.sampled_from([0, 1, 1, 1, 2])
PARAM_IDS = st.sampled_from([b"MIS_TAKEOFF_ALT", b"COM_OF_LOSS_T", b"PILOT_TKOFF_ALT", b"NOPE", b""]) | st.binary(max_size=16)
PX4_MODES = st.sampled_from([393216, 50593792, 33816576, 100925440, 84148224, 0, 65536]) | U32


def vehicle_bound_messages() -> st.SearchStrategy:
    """Well-formed MAVLink messages a ground station (or a hostile one) sends a vehicle."""
    e = _SRC
    return st.one_of(
        st.builds(e.command_long_encode, TARGET, U8, COMMANDS, U8, F32, F32, F32, F32, F32, F32, F32),
        st.builds(e.command_int_encode, TARGET, U8, U8, COMMANDS, U8, U8, F32, F32, F32, F32, I32, I32, F32),
        st.builds(lambda t, tgt, frame, mask, *v: e.set_position_target_local_ned_encode(t, tgt, 1, frame, mask, *v),
                  U32, TARGET, st.sampled_from([1, 8, 7, 0]) | U8,
                  st.sampled_from([0b0000_1101_1100_0111, 0b0000_1101_1111_1000, 0]) | U16, *[F32] * 11),
        st.builds(e.set_mode_encode, TARGET, U8, PX4_MODES | st.sampled_from([4, 5, 6, 9])),
        st.builds(e.timesync_encode, I64, I64),
        st.builds(e.heartbeat_encode, U8, U8, U8, U32, U8, st.just(3)),
        st.builds(e.param_request_list_encode, TARGET, U8),
        st.builds(e.param_request_read_encode, TARGET, U8, PARAM_IDS, st.integers(-(2**15), 2**15 - 1)),
        st.builds(e.param_set_encode, TARGET, U8, PARAM_IDS, F32, U8),
        st.builds(e.attitude_encode, U32, F32, F32, F32, F32, F32, F32),  # not for a vehicle: counted
    )


def _frames(draw, messages: st.SearchStrategy, encoder) -> bytes:
    """One datagram: a packed message (itself, mangled, or truncated) or random bytes."""
    how = draw(st.integers(0, 5))
    if how == 5:
        return draw(st.binary(max_size=300))
    msg = draw(messages)
    data = msg.pack(encoder)
    if how == 3:
        i = draw(st.integers(0, len(data) - 1))
        data = data[:i] + bytes([data[i] ^ draw(st.integers(1, 255))]) + data[i + 1:]
    elif how == 4:
        data = data[: draw(st.integers(0, len(data) - 1))]
    return data


@st.composite
def vehicle_sessions(draw) -> tuple[str, list]:
    flavour = draw(st.sampled_from(["px4", "ardupilot"]))
    steps = []
    for _ in range(draw(st.integers(1, 40))):
        if draw(st.integers(0, 3)) == 0:
            steps.append(("tick", draw(st.floats(0.0, 1.5))))
        else:
            steps.append(("datagram", _frames(draw, vehicle_bound_messages(), _SRC)))
    return flavour, steps


def check_autopilot(case) -> None:
    """Datagrams into a simulated vehicle through the endpoint's parser (core/mavlink_udp.py) and
    ``Autopilot.handle`` / ``tick``. Invariants after every step: no exception; every reply and
    telemetry message packs; every parsed message is counted once (``received``), a bad frame in
    ``bad``; the mode is one the flavour implements; position and velocity are finite, altitude >= 0;
    air speed within the airframe's limits; a failsafe only while armed; disarmed on the ground
    means motors idle (no motion)."""
    from zenswarm.core.mavlink_udp import parse_datagram
    from zenswarm.core.wind import UniformWind
    from zenswarm.simworld import modes
    from zenswarm.simworld.autopilot import Autopilot, AutopilotConfig

    flavour, steps = case
    ap = Autopilot(AutopilotConfig(flavour=flavour), UniformWind((0.3, -0.2)))
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    out = ap.encoder.mav
    supported = modes.PX4_SUPPORTED if flavour == "px4" else modes.ARDUPILOT_SUPPORTED
    p = ap.config.params
    now, handled, bad = 0.0, 0, 0
    for kind, value in steps:
        if kind == "tick":
            now += value
            replies = ap.tick(now)
        else:
            messages, n_bad = parse_datagram(parser, value)
            bad += n_bad
            replies = []
            for msg in messages:
                replies += ap.handle(msg, now)
                handled += 1
        for r in replies:
            r.pack(out)
        v = ap.vehicle
        assert ap.counters["received"] == handled
        assert ap.mode in supported, ap.mode
        assert np.all(np.isfinite(v.position_m)) and np.all(np.isfinite(v.air_velocity_m_s)), v
        assert v.position_m[2] >= 0.0
        assert math.hypot(*v.air_velocity_m_s[:2]) <= p.airspeed_max_m_s * (1 + 1e-9)
        assert abs(v.air_velocity_m_s[2]) <= p.climb_max_m_s * (1 + 1e-9)
        assert not ap.failsafe_active or ap.armed
        if not ap.armed and v.on_ground:
            assert not np.any(v.ground_velocity_m_s), v


AUTOPILOT = Target("autopilot", vehicle_sessions(), check_autopilot)


# ------------------------------------------------------------------------ MAVLink: the bridge side
def bridge_bound_messages(src: mav.MAVLink) -> st.SearchStrategy:
    """Well-formed MAVLink a vehicle (or an impostor on its port) sends the bridge."""
    return st.one_of(
        st.builds(src.heartbeat_encode, st.just(2), st.sampled_from([12, 3]) | U8, U8, PX4_MODES, U8, st.just(3)),
        st.builds(src.local_position_ned_encode, U32, F32, F32, F32, F32, F32, F32),
        st.builds(src.extended_sys_state_encode, U8, U8),
        st.builds(src.command_ack_encode, COMMANDS, st.sampled_from([0, 1, 2, 3, 4, 5]) | U8, U8, I32, U8, U8),
        st.builds(src.home_position_encode, I32, I32, I32, F32, F32, F32, st.just([1.0, 0, 0, 0]), F32, F32, F32),
        st.builds(src.statustext_encode, U8, st.binary(max_size=50)),
        st.builds(src.gps_raw_int_encode, U32, U8, I32, I32, I32, U16, U16, U16, U16, U8),
    )


@st.composite
def bridge_sessions(draw) -> tuple[str, list]:
    flavour = draw(st.sampled_from(["px4", "ardupilot"]))
    src = mav.MAVLink(None, srcSystem=draw(st.sampled_from([1, 1, 1, 2])), srcComponent=draw(st.sampled_from([1, 1, 0])))
    steps = []
    for _ in range(draw(st.integers(1, 40))):
        what = draw(st.integers(0, 5))
        if what == 0:
            steps.append(("poll", draw(st.floats(0.0, 4.0))))
        elif what == 1:
            steps.append(("setpoint", draw(st.lists(FLOATS, min_size=0, max_size=3))))
        else:
            steps.append(("datagram", _frames(draw, bridge_bound_messages(src), src)))
    return flavour, steps


def check_bridge(case) -> None:
    """Datagrams, agent setpoints and polls into the bridge's ``VehicleLink``. Invariants: no
    exception; everything ``poll`` returns packs (a MAVLink float32 cannot carry > 3.4e38); the
    step is a bring-up step or 'failed', and 'failed' carries a LinkError; ready implies alive; every
    setpoint streamed is finite and within ``max_setpoint_m_s``; every parsed frame is counted."""
    from zenswarm.bridge.link import VehicleLink
    from zenswarm.core.mavlink_udp import parse_datagram

    flavour, steps = case
    link = VehicleLink(1, flavour)
    parser = mav.MAVLink(None)
    parser.robust_parsing = True
    now, seen_from_vehicle = 0.0, 0
    for kind, value in steps:
        if kind == "poll":
            now += value
            for msg in link.poll(now):
                msg.pack(link.mav)
                if msg.get_type() == "SET_POSITION_TARGET_LOCAL_NED":
                    v = np.array([msg.vx, msg.vy, msg.vz])
                    assert np.all(np.isfinite(v)) and np.max(np.abs(v)) <= link.settings.max_setpoint_m_s
        elif kind == "setpoint":
            link.set_velocity(value, now)
        else:
            messages, _ = parse_datagram(parser, value)
            for msg in messages:
                link.on_message(msg, now)
                seen_from_vehicle += msg.get_srcSystem() == 1
        assert link.step in (*VehicleLink.STEPS, "failed"), link.step
        assert (link.step == "failed") == (link.error is not None)
        assert not link.ready or link.alive
        assert link.counters["received"] == seen_from_vehicle


BRIDGE = Target("bridge-link", bridge_sessions(), check_bridge)


# --------------------------------------------------------------------------------- scenario files
#: shipped file -> what the CLI does with it before any process or solver starts
def _scenario(path):
    from zenswarm.core.scenario import load_scenario

    load_scenario(path)


def _leader_follower(path):
    from zenswarm.core.scenario import load_scenario
    from zenswarm.hsi.settings import load_leader_follower

    load_scenario(path)
    load_leader_follower(path)


def _device_path(path):
    from zenswarm.hsi.devices import load_path

    load_path(path)


def _reach(path):
    from zenswarm.reach.scenario import load_problem

    load_problem(path)


def _zvd(path):
    from zenswarm.games.problems import load_zvd_problem

    load_zvd_problem(path).wind_model()


def _relay(path):
    from zenswarm.games.problems import load_relay_evasion_problem

    load_relay_evasion_problem(path)


def _lq(path):
    from zenswarm.control.ddp.systems.lq import load_lq, lq_discrete, lq_problem

    spec = load_lq(path)
    lq_problem(spec, name="fuzz")
    lq_discrete(spec)


SCENARIO_FILES: dict[str, Callable] = {
    "scenarios/coverage.toml": _scenario,
    "scenarios/pursuit_wind.toml": _scenario,
    "scenarios/leader_follower.toml": _leader_follower,
    "scenarios/leader_follower_path.toml": _device_path,
    "scenarios/reach_uniform.toml": _reach,
    "scenarios/reach_vortex.toml": _reach,
    "games/data/zvd_report.toml": _zvd,
    "games/data/relay_fig20.toml": _relay,
    "docs/control_lq_game.toml": _lq,
}

def toml_text(value: Any, top: bool = True) -> str:
    """A TOML document (``top``) or inline value for the parsed data of a file; enough of TOML for
    the mutated files: tables inline, strings as JSON strings (a subset of TOML basic strings)."""
    if top:
        return "".join(f"{toml_text(k, False)} = {toml_text(v, False)}\n" for k, v in value.items())
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        # TOML refuses JSON's surrogate-pair escapes and a raw DEL
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, list):
        return "[" + ", ".join(toml_text(v, False) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_text(k, False)} = {toml_text(v, False)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


TOML_SCALARS = st.one_of(st.floats(allow_nan=True, allow_infinity=True), INT64, st.booleans(), st.text(max_size=10),
                         st.sampled_from([0, -1, 0.0, -1.0, 1e300, 10**9, 10**18, "", "nan"]))
TOML_VALUES = st.recursive(TOML_SCALARS, lambda inner: st.lists(inner, max_size=4)
                           | st.dictionaries(st.text(min_size=1, max_size=6), inner, max_size=3), max_leaves=8)


def _paths(data, prefix=()) -> list[tuple]:
    out = []
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else []
    for k, v in items:
        out.append((*prefix, k))
        out += _paths(v, (*prefix, k))
    return out


@st.composite
def scenario_mutations(draw) -> tuple[str, str, str | None]:
    """(file, mutated text, how): a value replaced by any TOML value, a key deleted, an unknown key
    added, an element added to a list, or ('text') characters inserted or cut anywhere."""
    name = draw(st.sampled_from(sorted(SCENARIO_FILES)))
    text = (ROOT / name).read_text()
    if draw(st.integers(0, 5)) == 0:
        i = draw(st.integers(0, len(text)))
        junk = draw(st.text(max_size=4, alphabet=st.characters(codec="utf-8", exclude_categories=["Cs"])))
        return name, text[:i] + junk + text[i + draw(st.integers(0, 3)):], "text"
    data = tomllib.loads(text)
    path = draw(st.sampled_from(_paths(data)))
    parent = data
    for k in path[:-1]:
        parent = parent[k]
    key = path[-1]
    how = draw(st.sampled_from(["replace", "replace", "replace", "delete", "add"]))
    if how == "replace":
        parent[key] = draw(TOML_VALUES)
    elif how == "delete":
        del parent[key]
    elif isinstance(parent, dict):
        key = "unknown_" + draw(st.text(alphabet="abcxyz", min_size=1, max_size=4))
        parent[key] = draw(TOML_SCALARS)
        how = f"unknown {key}"
    else:
        parent.append(draw(TOML_VALUES))
    return name, toml_text(data), how


def check_scenario(case) -> None:
    """The loaders the CLI uses accept the mutated file or raise a ZenswarmError (the CLI prints it
    as one 'error:' line and exits 2). The line names a key of the file (the one at fault may be
    another than the one mutated: a shorter list of positions makes an edge name a missing robot),
    and an unknown key by its name. Any other exception is a traceback (exit 1) and fails."""
    name, text, how = case
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        path = folder / Path(name).name
        path.write_text(text)
        if name != "scenarios/leader_follower_path.toml":  # the script leader_follower.toml names
            (folder / "leader_follower_path.toml").write_text((ROOT / "scenarios/leader_follower_path.toml").read_text())
        try:
            SCENARIO_FILES[name](path)
        except ZenswarmError as exc:
            message = str(exc)
            assert "\n" not in message, message
            if how.startswith("unknown "):
                assert how.split()[1] in message, message
            elif how != "text":
                keys = {k for p in _paths(tomllib.loads((ROOT / name).read_text())) for k in p if isinstance(k, str)}
                assert any(k in message for k in keys), f"error names no key of the file: {message}"


SCENARIOS = Target("scenario-files", scenario_mutations(), check_scenario)


# ---------------------------------------------------------------------------------- the console
WORDS = ["density", "add", "move", "remove", "list", "status", "--mean", "--sigma", "--weight", "--velocity",
         "--to", "--over", "--json", "--listen", "-h", "--help", "orbiting", "drifting", "g1", "haptic", "play", "'",
         '"', "\\", "nan", "inf", "-1", "0", "1e308", "0.5,0.5", "1,2,3", ",", "0.2,nan", "quit", "help"]


@st.composite
def console_lines(draw) -> str:
    if draw(st.integers(0, 4)) == 0:
        return draw(st.text(max_size=40))
    words = draw(st.lists(st.sampled_from(WORDS) | st.text(max_size=6), min_size=1, max_size=8))
    if "status" in words or "haptic" in words:  # they listen --listen s (1.5 by default): keep it fast
        words += ["--listen", "0.05"]
    return " ".join(words)


@contextlib.contextmanager
def live_console():
    """A ConsoleHarness against a real density holder: ``zenswarm sim`` as the hub (real time, no
    agents) on a free port, stopped on exit."""
    import subprocess
    import sys

    from zenswarm.core.session import free_port, port_in_use

    endpoint = f"tcp/127.0.0.1:{free_port()}"
    sim = subprocess.Popen([sys.executable, "-m", "zenswarm.cli.main", "sim", str(ROOT / "scenarios/coverage.toml"),
                            "--realtime", "--no-wait", "--endpoint", endpoint, "--swarm", "fuzz", "--insecure"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
    harness = None
    try:
        deadline = time.monotonic() + 120
        while not port_in_use(endpoint):
            assert sim.poll() is None and time.monotonic() < deadline, "zenswarm sim did not start"
            time.sleep(0.1)
        harness = ConsoleHarness(endpoint, "fuzz")
        while not harness.run("density list --json").startswith("{"):  # the hub listens before the holder answers
            assert sim.poll() is None and time.monotonic() < deadline, "the density holder never answered"
            time.sleep(0.2)
        yield harness
    finally:
        if harness is not None:
            harness.close()
        sim.terminate()
        try:
            sim.wait(timeout=30)
        except subprocess.TimeoutExpired:
            sim.kill()
            sim.wait()


class ConsoleHarness:
    """A real ``Console`` with a real OperatorClient connected to a running density holder."""

    def __init__(self, endpoint: str, swarm: str):
        from zenswarm.cli.operator import repl_group
        from zenswarm.core.session import SessionOptions
        from zenswarm.operator.client import OperatorClient
        from zenswarm.operator.console import Console

        self.client = OperatorClient(SessionOptions(swarm=swarm, endpoint=endpoint, insecure=True))
        self.console = Console(repl_group, {"client": self.client})

    def run(self, line: str) -> str:
        out = io.StringIO()
        self.console.stdout = out  # cmd.Cmd writes help there, bound at construction
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
            self.console.onecmd(line)
        return out.getvalue()

    def close(self) -> None:
        self.client.close()


def check_console(harness: ConsoleHarness, line: str) -> None:
    """Any line gives at most one 'error: ...' line or a result, never a traceback (an exception
    out of ``onecmd`` would end the console); afterwards the console still lists the density."""
    text = harness.run(line)
    # lines are what a terminal shows: "\n" only (splitlines would also break at \x1e, \x85, ...
    # which a line typed at the console may carry into an echoed error)
    errors = [ln for ln in text.rstrip("\n").split("\n") if ln.startswith("error:")]
    assert len(errors) <= 1 and "Traceback" not in text, text
    if errors:
        assert text.strip() == errors[0], text
    state = harness.run("density list --json")
    assert json.loads(state)["version"] >= 0, state


# ------------------------------------------------------------------------------------ campaigns
@dataclass
class Outcome:
    name: str
    tried: int = 0
    failures: int = 0
    first_failure: str | None = None
    seconds: float = 0.0
    distinct: dict[str, str] = field(default_factory=dict)  # exception type and message head -> input


def campaign(target_name: str, strategy: st.SearchStrategy, check: Callable[[Any], None], budget_s: float,
             seed: int = 0, batch: int = 200) -> Outcome:
    """Run ``check`` on inputs from ``strategy`` for about ``budget_s`` seconds in batches of
    hypothesis runs (seeds seed, seed + 1, ...); a failing batch counts one failure and records its
    shrunk input (the last input that failed)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as with_seed

    outcome = Outcome(target_name)
    failing: list[tuple[Any, BaseException]] = []
    start = time.monotonic()

    def run_one(x):
        outcome.tried += 1
        try:
            check(x)
        except Exception as exc:
            failing.append((x, exc))
            raise

    k = seed
    while time.monotonic() - start < budget_s:
        test = settings(max_examples=batch, deadline=None, database=None, phases=[Phase.generate, Phase.shrink],
                        suppress_health_check=list(HealthCheck))(given(strategy)(run_one))
        try:
            with_seed(k)(test)()
        except Exception:  # noqa: BLE001 - the failure is what we count
            outcome.failures += 1
            if failing:
                x, exc = failing[-1]
                text = f"{type(exc).__name__}: {str(exc)[:300]} <- {x!r}"[:1500]
                outcome.first_failure = outcome.first_failure or text
                head = re.sub(r"/tmp/\S+/", "", str(exc))[:60]  # one entry per kind, whatever the temporary folder
                outcome.distinct.setdefault(f"{type(exc).__name__}: {head}", text)
        failing.clear()
        k += 1
    outcome.seconds = time.monotonic() - start
    return outcome


TARGETS = (WIRE, DENSITY_EDITS, DENSITY_STATES, DRIVE, NEIGHBOURS, AUTOPILOT, BRIDGE, SCENARIOS)
