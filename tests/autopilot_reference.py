"""The per-vehicle autopilot step as simworld ran it before the fleet's array step: the reference
``simworld/autopilot.py``'s ``AutopilotArrays.advance`` is tested against, vehicle by vehicle.

``ScalarAutopilot`` is an ``Autopilot`` (fleet of one: the same messages in, the same rules for
commands) whose ``tick`` is the old body: its rules, its guidance and ``step`` (the old
``simworld/vehicle.step``, plain floats) for one vehicle at a time, and the old telemetry loop.
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.simworld.autopilot import Autopilot
from zenswarm.simworld.flight_state import AUTO_DISARM_S, GUIDED_TIMEOUT_S, HOLD_GAIN, LAND_SPEED_M_S, MSG_IDS
from zenswarm.simworld.vehicle import VehicleParams, VehicleState


def _saturated(vx: float, vy: float, vz: float, params: VehicleParams) -> tuple[float, float, float]:
    speed = math.hypot(vx, vy)
    if speed > params.airspeed_max_m_s:
        vx, vy = vx * params.airspeed_max_m_s / speed, vy * params.airspeed_max_m_s / speed
    return vx, vy, min(max(vz, -params.climb_max_m_s), params.climb_max_m_s)


def step(state: VehicleState, ground_velocity_setpoint, wind, t: float, dt: float,
         params: VehicleParams) -> VehicleState:
    if dt <= 0:
        return state
    w = wind.velocity(state.position_m[:2], t)
    wx, wy = float(np.ravel(w)[0]), float(np.ravel(w)[1])
    if ground_velocity_setpoint is None:
        if state.on_ground:
            return VehicleState(state.position_m.copy(), np.zeros(3), np.zeros(3))
        tx, ty, tz = 0.0, 0.0, -params.climb_max_m_s
    else:
        sx, sy, sz = (float(c) for c in ground_velocity_setpoint)
        tx, ty, tz = _saturated(sx - wx, sy - wy, sz, params)
    alpha = 1.0 - math.exp(-dt / params.tau_s)
    ox, oy, oz = (float(c) for c in state.air_velocity_m_s)
    dx, dy, dz = alpha * (tx - ox), alpha * (ty - oy), alpha * (tz - oz)
    norm, dv_max = math.sqrt(dx * dx + dy * dy + dz * dz), params.accel_max_m_s2 * dt
    if norm > dv_max:
        dx, dy, dz = dx * dv_max / norm, dy * dv_max / norm, dz * dv_max / norm
    ax, ay, az = ox + dx, oy + dy, oz + dz
    gx, gy, gz = ax + wx, ay + wy, az
    px, py, pz = (float(c) for c in state.position_m)
    if pz + gz * dt <= 0.0 and gz <= 0.0:
        if not state.on_ground:
            px, py = px + gx * dt, py + gy * dt
        return VehicleState(np.array([px, py, 0.0]), np.zeros(3), np.zeros(3))
    return VehicleState(np.array([px + gx * dt, py + gy * dt, pz + gz * dt]), np.array([ax, ay, az]),
                        np.array([gx, gy, gz]))


class ScalarAutopilot(Autopilot):
    def tick(self, now: float) -> list:
        dt = now - self.time
        if dt > 0:
            self._rules(now)
            n = max(1, int(math.ceil(dt / 0.02)))
            for k in range(n):
                t = self.time + k * dt / n
                self.vehicle = step(self.vehicle, self._guidance(t), self.wind, t, dt / n, self.config.params)
            self.time = now
            self._after_motion(now)
        out = []
        s, i = self.state, self.row
        for col, mid in enumerate(MSG_IDS):
            interval = s.interval[i, col]
            if not math.isnan(interval) and now >= s.next_due[i, col]:
                out.append(self.encoder.encode(mid, self, now))
                s.next_due[i, col] = max(s.next_due[i, col] + interval, now + 0.5 * interval)
        return out

    def _rules(self, now: float) -> None:
        if (self.flavour == "px4" and self.armed and self.mode == "OFFBOARD"
                and (self.setpoint is None or now - self.setpoint.received_at > self.params.get("COM_OF_LOSS_T"))):
            self._failsafe(now)

    def _guidance(self, t: float):
        if not self.armed:
            return None
        p = self.vehicle.position_m
        if self.mode in ("OFFBOARD", "GUIDED") and self.setpoint is not None:
            sp = self.setpoint
            fresh = self.mode == "OFFBOARD" or t - sp.received_at <= GUIDED_TIMEOUT_S or sp.velocity_m_s is None
            if fresh:
                if sp.yaw_rad is not None:
                    self.yaw_rad = sp.yaw_rad
                v = np.zeros(3) if sp.velocity_m_s is None else sp.velocity_m_s.copy()
                if sp.position_m is not None:
                    v = v + HOLD_GAIN * (sp.position_m - p)
                if sp.position_m is None and self.vehicle.on_ground and v[2] <= 0:
                    return np.zeros(3)
                return v
            if self.mode == "GUIDED":
                self.hold_m = p.copy()
                self.setpoint = None
        if self.mode in ("AUTO.LAND", "LAND"):
            return np.array([*(HOLD_GAIN * (self.hold_m[:2] - p[:2])), -LAND_SPEED_M_S])
        if self.mode in ("AUTO.RTL", "RTL"):
            d = self.home_m[:2] - p[:2]
            if np.hypot(*d) < 0.3:
                self.hold_m = np.array([*self.home_m[:2], 0.0])
                self.mode = "AUTO.LAND" if self.flavour == "px4" else "LAND"
            return np.array([*(HOLD_GAIN * d * 3.0), 0.0])
        if self.vehicle.on_ground and self.mode != "AUTO.TAKEOFF":
            return np.zeros(3)
        return HOLD_GAIN * (self.hold_m - p) * np.array([1.0, 1.0, 1.5])

    def _after_motion(self, now: float) -> None:
        p = self.vehicle.position_m
        if self.mode == "AUTO.TAKEOFF" and abs(p[2] - self.hold_m[2]) < 0.1:
            self._takeoff_done(now)
        if self.armed and self.vehicle.on_ground and self.mode in ("AUTO.LAND", "LAND"):
            if self.landed_at is None:
                self.landed_at = now
            elif now - self.landed_at >= AUTO_DISARM_S:
                self._disarm(now)
