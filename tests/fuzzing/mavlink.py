"""Fuzz targets for MAVLink: the simulated autopilot (the vehicle side) and the bridge's link
state machine (the bridge side)."""


import math

import numpy as np
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mav

from .base import FLOATS, Target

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
