"""A pymavlink ground station against one simulated vehicle over real UDP sockets."""

import socket

import pytest
from mavlink_helpers import GroundStation, free_port_offset, start_fleet, stop_fleet
from pymavlink import mavutil

M = mavutil.mavlink
pytestmark = pytest.mark.processes
vehicle_proc = []


@pytest.fixture
def vehicle():
    offset = free_port_offset(1)  # a fresh port per test, free now: never a previous or another run's socket
    proc = start_fleet(1, offset)
    vehicle_proc[:] = [proc, offset]
    gcs = GroundStation(offset)
    yield gcs
    gcs.close()
    if proc.poll() is None:
        stop_fleet(proc)


def test_pymavlink_ground_station_session(vehicle):
    gcs = vehicle
    hb = gcs.heartbeat()
    assert hb.autopilot == M.MAV_AUTOPILOT_PX4 and hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
    status = gcs.latest("SYS_STATUS")
    gps = M.MAV_SYS_STATUS_SENSOR_GPS | M.MAV_SYS_STATUS_PREARM_CHECK
    assert status.onboard_control_sensors_health & gps == gps
    assert gcs.command(M.MAV_CMD_DO_SET_SERVO, 1, 1500) == M.MAV_RESULT_UNSUPPORTED
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED
    assert gcs.wait(lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED, "HEARTBEAT", 3.0)
    assert gcs.command(M.MAV_CMD_NAV_TAKEOFF) == M.MAV_RESULT_ACCEPTED
    assert gcs.wait(lambda m: m.z < -2.3, "LOCAL_POSITION_NED", 10.0), "did not climb"
    # offboard is refused without a setpoint stream, accepted with one
    offboard = (M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6)  # PX4 main mode 6 = OFFBOARD
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_TEMPORARILY_REJECTED
    gcs.stream(1.0, 0.0, 0.0)
    gcs.velocity(0.0, 0.0)
    assert gcs.command(M.MAV_CMD_DO_SET_MODE, *offboard) == M.MAV_RESULT_ACCEPTED
    start = gcs.latest("LOCAL_POSITION_NED")
    beats = gcs.stream(3.0, 0.0, 0.8)  # east
    moved = gcs.latest("LOCAL_POSITION_NED")
    assert moved.y - start.y > 1.5 and abs(moved.x - start.x) < 0.3
    assert beats and all((hb.custom_mode >> 16) & 0xFF == 6 for hb in beats[1:])  # OFFBOARD
    # stream loss: failsafe to Hold (AUTO.LOITER: main 4, sub 3) within ~1 s
    hb = gcs.wait(lambda m: m.custom_mode == (4 << 16 | 3 << 24), "HEARTBEAT", 4.0)
    assert hb is not None and hb.system_status == M.MAV_STATE_CRITICAL
    assert gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == M.MAV_RESULT_ACCEPTED
    version = gcs.wait(lambda m: True, "AUTOPILOT_VERSION", 2.0)
    assert version is not None and version.capabilities & M.MAV_PROTOCOL_CAPABILITY_MAVLINK2


def test_garbage_datagrams_are_counted_not_fatal(vehicle):
    gcs = vehicle
    gcs.heartbeat()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as raw:
        for _ in range(5):
            raw.sendto(b"\xfd\x09garbage-not-mavlink" * 3, ("127.0.0.1", 14580 + vehicle_proc[1]))
    assert gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1) == M.MAV_RESULT_ACCEPTED  # still alive
    gcs.close()
    stats = stop_fleet(vehicle_proc[0])["vehicles"][0]
    assert stats["bad_datagrams"] >= 5 and stats["commands"] == 1
