"""The simulated autopilot's rules as pure function calls (no sockets, no clock)."""

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from zenswarm.core.wind import UniformWind, wind_from_dict
from zenswarm.simworld import modes
from zenswarm.simworld.autopilot import Autopilot, AutopilotConfig
from zenswarm.simworld.telemetry import global_to_local

NAN = float("nan")
GCS = mav.MAVLink(None, srcSystem=255, srcComponent=190)
PARSER = mav.MAVLink(None)


def wire(msg):
    """Pack as a ground station would and parse back: the message then carries its header."""
    return PARSER.parse_buffer(msg.pack(GCS))[0]


def command(ap, cmd, *params, now=0.0):
    p = list(params) + [NAN] * (7 - len(params))
    replies = ap.handle(wire(GCS.command_long_encode(ap.config.system_id, 1, cmd, 0, *p)), now)
    ack = replies[0]
    assert ack.get_type() == "COMMAND_ACK" and ack.command == cmd
    assert (ack.target_system, ack.target_component) == (255, 190)
    return ack.result, replies[1:]


def velocity(ap, vn, ve, vd, now):
    mask = 0b0000_1101_1100_0111  # position, acceleration, yaw, yaw rate ignored: velocity only
    ap.handle(wire(GCS.set_position_target_local_ned_encode(
        int(now * 1000), ap.config.system_id, 1, mav.MAV_FRAME_LOCAL_NED, mask,
        0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0)), now)


def fly(ap, t0, t1, vn=None, ve=None, vd=0.0, rate=10.0):
    """Advance from t0 to t1, streaming a velocity setpoint at ``rate`` if given."""
    t = t0
    while t < t1 - 1e-9:
        t = round(t + 1.0 / rate, 9)
        if vn is not None:
            velocity(ap, vn, ve, vd, t)
        ap.tick(t)
    return t


def airborne(flavour="px4", wind=None, **kw):
    ap = Autopilot(AutopilotConfig(flavour=flavour, **kw), wind or UniformWind((0.0, 0.0)))
    ap.tick(0.0)
    if flavour == "ardupilot":
        assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, 4)[0] == mav.MAV_RESULT_ACCEPTED
    assert command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_ACCEPTED
    assert command(ap, mav.MAV_CMD_NAV_TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, NAN)[0] == mav.MAV_RESULT_ACCEPTED
    fly(ap, 0.0, 8.0)
    assert ap.vehicle.position_m[2] == pytest.approx(2.5, abs=0.15)
    return ap


def test_heartbeat_is_truthful_and_from_component_1():
    ap = Autopilot(AutopilotConfig(index=4), UniformWind())
    hb = [m for m in ap.tick(0.0) if m.get_type() == "HEARTBEAT"][0]
    packed = PARSER.parse_buffer(hb.pack(ap.encoder.mav))[0]
    assert (packed.get_srcSystem(), packed.get_srcComponent()) == (5, 1)
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.system_status == mav.MAV_STATE_STANDBY
    assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
    assert modes.px4_mode_name(hb.custom_mode) == "AUTO.LOITER"
    command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    hb = ap.encoder.heartbeat(ap, 0.1)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == mav.MAV_STATE_ACTIVE


def test_streams_default_rates_and_set_message_interval():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    counts = {}
    for k in range(0, 101):
        for m in ap.tick(k * 0.02):
            counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    assert counts["HEARTBEAT"] == 3 and counts["LOCAL_POSITION_NED"] in (20, 21)  # 2 s at 1 Hz / 10 Hz
    assert {"SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "EXTENDED_SYS_STATE", "HOME_POSITION"} <= set(counts)
    result, _ = command(ap, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, 20_000, now=2.0)
    assert result == mav.MAV_RESULT_ACCEPTED
    n = sum(m.get_type() == "LOCAL_POSITION_NED" for k in range(1, 51) for m in ap.tick(2.0 + k * 0.02))
    assert n in (49, 50, 51)  # 50 Hz for 1 s
    assert command(ap, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_ATTITUDE, -1)[0] == mav.MAV_RESULT_ACCEPTED
    assert not any(m.get_type() == "ATTITUDE" for k in range(1, 50) for m in ap.tick(3.0 + k * 0.02))
    assert command(ap, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000)[0] == mav.MAV_RESULT_UNSUPPORTED


def test_request_message_autopilot_version_and_home():
    ap = Autopilot(AutopilotConfig(home_lat_deg=10.0, home_lon_deg=20.0, home_alt_m=100.0), UniformWind())
    result, (version,) = command(ap, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == mav.MAV_RESULT_ACCEPTED and version.get_type() == "AUTOPILOT_VERSION"
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert version.capabilities & mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    result, (home,) = command(ap, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert (home.latitude, home.longitude, home.altitude) == (100_000_000, 200_000_000, 100_000)
    away = Autopilot(AutopilotConfig(start_m=(100.0, 50.0), home_lat_deg=10.0, home_lon_deg=20.0), UniformWind())
    home = command(away, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)[1][0]
    assert global_to_local(home.latitude * 1e-7, home.longitude * 1e-7, 10.0, 20.0) == pytest.approx((50.0, 100.0), abs=0.02)
    assert command(ap, mav.MAV_CMD_REQUEST_MESSAGE, 12345)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert command(ap, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1)[1][0].get_type() == "AUTOPILOT_VERSION"


def test_unsupported_command_and_nan_parameters():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    assert command(ap, mav.MAV_CMD_DO_SET_SERVO, 1, 1500)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM)[0] == mav.MAV_RESULT_DENIED  # all NaN
    assert command(ap, mav.MAV_CMD_DO_SET_MODE)[0] == mav.MAV_RESULT_DENIED
    assert command(ap, mav.MAV_CMD_SET_MESSAGE_INTERVAL)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert command(ap, mav.MAV_CMD_REQUEST_MESSAGE)[0] == mav.MAV_RESULT_UNSUPPORTED
    assert command(ap, mav.MAV_CMD_NAV_TAKEOFF)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed
    assert not ap.armed


def test_commands_for_another_system_are_ignored():
    ap = Autopilot(AutopilotConfig(index=0), UniformWind())
    assert ap.handle(wire(GCS.command_long_encode(7, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)), 0) == []
    assert not ap.armed


def test_command_int_takeoff_and_land_disarms_on_touchdown():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    ap.tick(0.0)
    command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    replies = ap.handle(wire(GCS.command_int_encode(1, 1, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_NAV_TAKEOFF, 0, 0,
                                                     NAN, NAN, NAN, NAN, 0, 0, 488.0 + 4.0)), 0.0)
    assert replies[0].result == mav.MAV_RESULT_ACCEPTED and ap.mode == "AUTO.TAKEOFF"
    assert ap.landed_state() == mav.MAV_LANDED_STATE_ON_GROUND
    fly(ap, 0.0, 10.0)
    assert ap.vehicle.position_m[2] == pytest.approx(4.0, abs=0.12) and ap.mode == "AUTO.LOITER"
    assert command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED  # in air
    assert command(ap, mav.MAV_CMD_NAV_LAND)[0] == mav.MAV_RESULT_ACCEPTED
    fly(ap, 10.0, 13.0)
    assert ap.landed_state() == mav.MAV_LANDED_STATE_LANDING
    fly(ap, 13.0, 22.0)
    assert ap.vehicle.on_ground and not ap.armed


def test_offboard_refused_without_stream_when_armed_and_accepted_with_one():
    ap = airborne()
    main, sub = modes.PX4_MAIN["OFFBOARD"], 0
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, main, sub, now=8.0)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    t = fly(ap, 8.0, 11.0, vn=0.0, ve=0.0, rate=1.0)  # a 1 Hz stream is too slow
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, main, sub, now=t + 0.4)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert ap.mode == "AUTO.LOITER"
    t = fly(ap, t, t + 1.0, vn=0.0, ve=0.0, rate=5.0)
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, main, sub, now=t + 0.6)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, main, sub, now=t + 0.1)[0] == mav.MAV_RESULT_ACCEPTED
    assert ap.mode == "OFFBOARD"


def test_offboard_accepted_while_disarmed_but_arming_then_needs_the_stream():
    ap = Autopilot(AutopilotConfig(), UniformWind())
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, modes.PX4_MAIN["OFFBOARD"])[0] == mav.MAV_RESULT_ACCEPTED
    assert command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    t = fly(ap, 0.0, 1.0, vn=0.0, ve=0.0, rate=10.0)
    assert command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, now=t)[0] == mav.MAV_RESULT_ACCEPTED


def _offboard(ap, t):
    t = fly(ap, t, t + 1.0, vn=0.0, ve=0.0)
    assert command(ap, mav.MAV_CMD_DO_SET_MODE, 1, modes.PX4_MAIN["OFFBOARD"], now=t)[0] == mav.MAV_RESULT_ACCEPTED
    return t


def test_velocity_setpoints_move_it_in_ned_and_stream_loss_fails_safe_to_hold():
    ap = airborne()
    t = _offboard(ap, 8.0)
    x0 = ap.vehicle.position_m.copy()
    t = fly(ap, t, t + 5.0, vn=0.5, ve=0.0)  # north = world +y
    moved = ap.vehicle.position_m - x0
    assert moved[1] == pytest.approx(2.5, abs=0.25) and abs(moved[0]) < 0.05
    fly(ap, t, t + 0.9)  # no setpoints, still within COM_OF_LOSS_T
    assert ap.mode == "OFFBOARD"
    fly(ap, t + 0.9, t + 1.2)
    assert ap.mode == "AUTO.LOITER" and ap.failsafe_active and ap.counters["failsafes"] == 1
    assert ap.system_status() == mav.MAV_STATE_CRITICAL
    fly(ap, t + 1.2, t + 6.0)
    assert np.linalg.norm(ap.vehicle.ground_velocity_m_s) < 0.05  # holding


def test_failsafe_land_option():
    ap = airborne(failsafe="land")
    t = _offboard(ap, 8.0)
    fly(ap, t, t + 1.5)
    assert ap.mode == "AUTO.LAND"


def test_ground_velocity_is_air_velocity_plus_wind_and_saturates():
    wind = UniformWind((0.6, 0.0))  # 0.6 m/s eastward, airspeed limit 1 m/s
    ap = airborne(wind=wind)
    t = _offboard(ap, 8.0)
    t = fly(ap, t, t + 3.0, vn=0.0, ve=1.2)  # needs 0.6 m/s air: feasible
    assert ap.vehicle.ground_velocity_m_s[:2] == pytest.approx([1.2, 0.0], abs=0.02)
    assert ap.vehicle.air_velocity_m_s[:2] == pytest.approx([0.6, 0.0], abs=0.02)
    t = fly(ap, t, t + 3.0, vn=0.0, ve=-1.0)  # into the wind: needs 1.6 m/s of air, has 1
    assert ap.vehicle.ground_velocity_m_s[:2] == pytest.approx([-0.4, 0.0], abs=0.02)
    t = fly(ap, t, t + 3.0, vn=1.0, ve=0.0)  # crosswind: air velocity (-0.6, 1) saturated to unit speed
    air = np.array([-0.6, 1.0]) / math.hypot(0.6, 1.0)
    assert ap.vehicle.ground_velocity_m_s[:2] == pytest.approx(air + [0.6, 0.0], abs=0.02)


def test_vortex_wind_acts_at_the_vehicle_position():
    wind = wind_from_dict({"kind": "vortex", "vortices": [{"center": [0, 0], "radius": 5, "A": [[0, -0.2], [0.2, 0]]}]})
    ap = airborne(wind=wind, start_m=(2.0, 0.0))
    t = _offboard(ap, 8.0)
    fly(ap, t, t + 0.5, vn=0.0, ve=0.0)
    expected = wind.velocity(ap.vehicle.position_m[:2], 0.0)
    assert ap.vehicle.ground_velocity_m_s[:2] - ap.vehicle.air_velocity_m_s[:2] == pytest.approx(expected)


def test_invalid_setpoints_are_ignored_and_counted():
    ap = airborne()
    ap.handle(wire(GCS.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b1101_1100_0111,
                                                             0, 0, 0, NAN, 0, 0, 0, 0, 0, 0, 0)), 8.0)
    ap.handle(wire(GCS.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_GLOBAL, 0b1101_1100_0111,
                                                             0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0)), 8.0)
    ap.handle(wire(GCS.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b1100_0011_1111,
                                                             0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0)), 8.0)  # accel only
    assert ap.counters["ignored_setpoints"] == 3 and ap.counters["setpoints"] == 0


def test_position_setpoint_mask():
    ap = airborne()
    t = fly(ap, 8.0, 9.0, vn=0.0, ve=0.0)
    command(ap, mav.MAV_CMD_DO_SET_MODE, 1, modes.PX4_MAIN["OFFBOARD"], now=t)
    for _ in range(200):
        t = round(t + 0.05, 6)
        ap.handle(wire(GCS.set_position_target_local_ned_encode(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b1101_1111_1000,
                                                                 1.0, -2.0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)), t)
        ap.tick(t)
    assert ap.vehicle.position_m == pytest.approx([-2.0, 1.0, 3.0], abs=0.05)  # N 1, E -2, D -3 in world


def test_ardupilot_guided_velocity_times_out_after_3_s():
    ap = airborne(flavour="ardupilot")
    hb = ap.encoder.heartbeat(ap, 8.0)
    assert hb.autopilot == mav.MAV_AUTOPILOT_ARDUPILOTMEGA and hb.custom_mode == 4
    velocity(ap, 0.5, 0.0, 0.0, 8.0)  # one command, no stream
    fly(ap, 8.0, 10.5)
    assert ap.vehicle.ground_velocity_m_s[1] == pytest.approx(0.5, abs=0.02) and ap.mode == "GUIDED"
    fly(ap, 10.5, 13.0)
    assert np.linalg.norm(ap.vehicle.ground_velocity_m_s) < 0.05 and ap.mode == "GUIDED"


def test_ardupilot_takeoff_needs_guided():
    ap = Autopilot(AutopilotConfig(flavour="ardupilot"), UniformWind())
    command(ap, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert command(ap, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 3.0)[0] == mav.MAV_RESULT_TEMPORARILY_REJECTED
    command(ap, mav.MAV_CMD_DO_SET_MODE, 1, modes.ARDUPILOT_MODES["GUIDED"])
    assert command(ap, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 3.0)[0] == mav.MAV_RESULT_ACCEPTED
    fly(ap, 0.0, 10.0)
    assert ap.vehicle.position_m[2] == pytest.approx(3.0, abs=0.1)


def test_global_position_matches_local_offset():
    ap = airborne(home_lat_deg=0.0, home_lon_deg=0.0)
    t = _offboard(ap, 8.0)
    fly(ap, t, t + 10.0, vn=0.0, ve=1.0)
    east = ap.vehicle.position_m[0]
    g = ap.encoder.global_position(ap, t + 10)
    assert g.lon * 1e-7 == pytest.approx(math.degrees(east / 6_378_137.0), rel=1e-4)
    assert g.relative_alt == pytest.approx(2500, abs=200)
