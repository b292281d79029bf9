"""A standard SDK, unmodified, flies a simulated vehicle: MAVSDK (PyPI ``mavsdk`` >= 4, the native
binding of MAVSDK's C++ core) connects, sees a healthy vehicle, arms, takes off, starts offboard
and commands velocity. Skipped where mavsdk is not installed (it is not a zenswarm dependency)."""

import time

import pytest
from mavlink_helpers import free_port_offset, start_fleet, stop_fleet

mavsdk = pytest.importorskip("mavsdk")
pytestmark = pytest.mark.processes


def test_mavsdk_arm_takeoff_offboard_velocity():
    try:
        from mavsdk import ComponentType, Configuration, Mavsdk
        from mavsdk.plugins.action import Action
        from mavsdk.plugins.offboard import Offboard, VelocityNedYaw
        from mavsdk.plugins.telemetry import Telemetry
    except Exception as exc:  # mavsdk < 4 (the gRPC package) has another API
        pytest.skip(f"native mavsdk API not available: {exc}")
    offset = free_port_offset(1)
    proc = start_fleet(1, offset)
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        assert int(sdk.add_any_connection(f"udpin://127.0.0.1:{14540 + offset}")) == 0
        system = sdk.first_autopilot(10.0)
        assert system is not None and system.get_system_id() == 1
        telemetry, action, offboard = Telemetry(system), Action(system), Offboard(system)
        deadline = time.monotonic() + 10
        while not (health := telemetry.health()).is_armable and time.monotonic() < deadline:
            time.sleep(0.2)
        assert health.is_armable and health.is_global_position_ok and health.is_home_position_ok
        action.arm()
        action.set_takeoff_altitude(3.0)  # a PARAM_SET of MIS_TAKEOFF_ALT
        action.takeoff()
        deadline = time.monotonic() + 12
        while telemetry.position_velocity_ned().position.down_m > -2.8 and time.monotonic() < deadline:
            time.sleep(0.2)
        assert telemetry.position_velocity_ned().position.down_m < -2.8
        offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        offboard.start()
        start = telemetry.position_velocity_ned().position
        offboard.set_velocity_ned(VelocityNedYaw(0.6, 0.0, 0.0, 0.0))
        time.sleep(3.0)
        now = telemetry.position_velocity_ned()
        assert now.position.north_m - start.north_m > 1.0
        assert now.velocity.north_m_s == pytest.approx(0.6, abs=0.1)
        offboard.stop()
    finally:
        sdk.destroy()
        stats = stop_fleet(proc)["vehicles"][0]
    assert stats["setpoints"] > 20 and stats["failsafes"] == 0
