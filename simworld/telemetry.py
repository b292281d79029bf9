"""MAVLink encoding of a simulated vehicle's state: one place for units and frames on the wire.

Positions and velocities go out in NED (simworld/vehicle.py has the mapping). LOCAL_POSITION_NED
is relative to the vehicle's home (where it was switched on), as on a real autopilot; the
configured ``home_lat_deg`` / ``home_lon_deg`` / ``home_alt_m`` are the geodetic coordinates of the
*world origin*, so GLOBAL_POSITION_INT and HOME_POSITION place every vehicle in one common frame
(flat-earth projection, error ~ d^2 / R_earth over a scenario's few hundred metres). The bridge
recovers world positions as home (from HOME_POSITION) + local.

SYS_STATUS keeps the sensor bits consistent with what the simulation provides: gyro, accelerometer,
magnetometer, barometer, GPS, AHRS and motor outputs present, enabled and healthy, and the
pre-arm-check bit healthy, so that clients (QGroundControl, MAVSDK's health) see an armable vehicle
with a valid position estimate.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from zenswarm.simworld import modes
from zenswarm.simworld.vehicle import world_to_ned

EARTH_RADIUS_M = 6_378_137.0
SENSORS = (mav.MAV_SYS_STATUS_SENSOR_3D_GYRO | mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | mav.MAV_SYS_STATUS_SENSOR_GPS | mav.MAV_SYS_STATUS_AHRS
           | mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_PREARM_CHECK)
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED)


def global_to_local(lat_deg: float, lon_deg: float, lat0_deg: float, lon0_deg: float) -> tuple[float, float]:
    """Inverse of local_to_global: (north_m, east_m) of a point from the origin."""
    north = math.radians(lat_deg - lat0_deg) * EARTH_RADIUS_M
    east = math.radians(lon_deg - lon0_deg) * EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))
    return north, east


def local_to_global(north_m: float, east_m: float, lat0_deg: float, lon0_deg: float) -> tuple[float, float]:
    """Flat-earth (equirectangular) offset -> latitude, longitude in degrees.

    >>> lat, lon = local_to_global(111.319, 0.0, 0.0, 0.0)
    >>> round(lat, 4), lon
    (0.001, 0.0)
    """
    lat = lat0_deg + math.degrees(north_m / EARTH_RADIUS_M)
    lon = lon0_deg + math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(lat0_deg))))
    return lat, lon


class TelemetryEncoder:
    """Builds the outgoing messages of one vehicle (system id i+1, component 1)."""

    def __init__(self, config):
        self.config = config
        self.mav = mav.MAVLink(None, srcSystem=config.system_id, srcComponent=mav.MAV_COMP_ID_AUTOPILOT1)
        self.mav.robust_parsing = True
        self.autopilot_type = mav.MAV_AUTOPILOT_ARDUPILOTMEGA if config.flavour == "ardupilot" else mav.MAV_AUTOPILOT_PX4
        self.streamable = {
            mav.MAVLINK_MSG_ID_HEARTBEAT: self.heartbeat,
            mav.MAVLINK_MSG_ID_SYS_STATUS: self.sys_status,
            mav.MAVLINK_MSG_ID_ATTITUDE: self.attitude,
            mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: self.local_position,
            mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: self.global_position,
            mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: self.extended_sys_state,
            mav.MAVLINK_MSG_ID_HOME_POSITION: self.home_position,
        }

    def encode(self, msg_id: int, ap, now: float):
        return self.streamable[msg_id](ap, now)

    @staticmethod
    def _boot_ms(ap, now: float) -> int:
        return int(max(0.0, now - ap.boot) * 1000) & 0xFFFFFFFF

    def heartbeat(self, ap, now: float):
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if ap.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        if ap.mode in ("OFFBOARD", "GUIDED") or ap.mode.startswith("AUTO") or ap.mode in ("LOITER", "RTL", "LAND", "BRAKE"):
            base |= mav.MAV_MODE_FLAG_STABILIZE_ENABLED | mav.MAV_MODE_FLAG_GUIDED_ENABLED
        if ap.mode.startswith("AUTO") or ap.mode in ("RTL", "LAND"):
            base |= mav.MAV_MODE_FLAG_AUTO_ENABLED
        return self.mav.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, self.autopilot_type, base,
                                         modes.custom_mode_of(ap.flavour, ap.mode), ap.system_status(), 3)

    def sys_status(self, ap, now: float):
        return self.mav.sys_status_encode(SENSORS, SENSORS, SENSORS, 150, 16_000, 500, 100, 0, 0, 0, 0, 0, 0)

    # The streams at 5-50 Hz read the vehicle's row of its fleet's arrays as plain floats (world
    # x, y, z -> NED y, x, -z written out): at 200 vehicles they are most of the fleet's work.
    def attitude(self, ap, now: float):
        # tilt that a multicopter needs to produce its acceleration: small-angle, from air velocity lag
        vx, vy, _ = ap.state.air_velocity[ap.row].tolist()
        pitch = -math.atan2(vy * 0.1, 9.81)
        roll = math.atan2(vx * 0.1, 9.81)
        return self.mav.attitude_encode(self._boot_ms(ap, now), roll, pitch, ap.yaw_rad, 0.0, 0.0, 0.0)

    def local_position(self, ap, now: float):
        s, i = ap.state, ap.row
        (x, y, z), (hx, hy, _), (vx, vy, vz) = s.position[i].tolist(), s.home[i].tolist(), s.ground_velocity[i].tolist()
        return self.mav.local_position_ned_encode(self._boot_ms(ap, now), y - hy, x - hx, -z, vy, vx, -vz)

    def global_position(self, ap, now: float):
        c, s, i = self.config, ap.state, ap.row
        (x, y, z), (vx, vy, vz) = s.position[i].tolist(), s.ground_velocity[i].tolist()
        lat, lon = local_to_global(y, x, c.home_lat_deg, c.home_lon_deg)
        hdg = int(math.degrees(ap.yaw_rad) % 360 * 100)
        return self.mav.global_position_int_encode(
            self._boot_ms(ap, now), int(round(lat * 1e7)), int(round(lon * 1e7)),
            int(round((c.home_alt_m + z) * 1000)), int(round(z * 1000)),
            int(round(vy * 100)), int(round(vx * 100)), int(round(-vz * 100)), hdg)

    def extended_sys_state(self, ap, now: float):
        return self.mav.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, ap.landed_state())

    def home_position(self, ap, now: float):
        c = self.config
        n, e, _ = world_to_ned(ap.home_m)
        lat, lon = local_to_global(n, e, c.home_lat_deg, c.home_lon_deg)
        return self.mav.home_position_encode(
            int(round(lat * 1e7)), int(round(lon * 1e7)), int(round(c.home_alt_m * 1000)),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, int(max(0.0, now - ap.boot) * 1e6))

    def autopilot_version(self):
        c = self.config
        # flight_sw_version: major.minor.patch.type, type 0xFF = release (PX4's encoding)
        version = (1 << 24 | 15 << 16 | 0 << 8 | 0xFF) if c.flavour == "px4" else (4 << 24 | 5 << 16 | 0 << 8 | 0xFF)
        return self.mav.autopilot_version_encode(CAPABILITIES, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                                 0, 0, 0x5A53_0000 + c.system_id, [0] * 18)

    def command_ack(self, command: int, result: int, target_system: int, target_component: int):
        return self.mav.command_ack_encode(command, result, 0, 0, target_system, target_component)

    def timesync(self, now_ns: int, ts1: int):
        return self.mav.timesync_encode(now_ns, ts1)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_WARNING):
        return self.mav.statustext_encode(severity, text.encode()[:50])
