"""Point-mass multicopter in wind: the flight dynamics behind every simulated autopilot.

Frames (the one mapping used everywhere in zenswarm):

    world (planar, ENU-like)    x east, y north, z up, metres; the frame of scenarios, Zenoh, games
    NED (MAVLink on the wire)   north = y, east = x, down = -z

    >>> world_to_ned([1.0, 2.0, 3.0]).tolist()
    [2.0, 1.0, -3.0]
    >>> ned_to_world(world_to_ned([1.0, 2.0, 3.0])).tolist()
    [1.0, 2.0, 3.0]

Dynamics (report section 3.4, eq. 115 with actuator lag): the vehicle flies an *air* velocity
v_a and drifts with the wind, ground velocity = v_a + w(x, t). A velocity setpoint is a *ground*
velocity (as PX4 and ArduPilot interpret SET_POSITION_TARGET_LOCAL_NED); the autopilot asks for
the air velocity v_a* = v_g* - w, saturates its horizontal part at the airspeed limit (a vehicle
cannot outfly a wind stronger than itself, so it is pushed off its setpoint, as in reality) and its
vertical part at the climb limit, then tracks it to first order

    d v_a / dt = clip_a((v_a* - v_a) / tau)        |d v_a / dt| <= accel_max

integrated exactly for the lag and semi-implicitly for position. On the ground (z <= 0 and not
climbing) the vehicle sits still: wind does not move a landed aircraft.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError

_SWAP = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def world_to_ned(v) -> np.ndarray:
    """World (x east, y north, z up) vector(s) (..., 3) to NED; the map is its own inverse."""
    return np.asarray(v, dtype=float) @ _SWAP.T


def ned_to_world(v) -> np.ndarray:
    """NED vector(s) (..., 3) to world (x east, y north, z up)."""
    return np.asarray(v, dtype=float) @ _SWAP.T


@dataclass(frozen=True)
class VehicleParams:
    """Limits of one airframe (SI units in the names)."""

    airspeed_max_m_s: float = 1.0
    climb_max_m_s: float = 1.0
    accel_max_m_s2: float = 3.0
    tau_s: float = 0.3  # first-order velocity-tracking time constant

    def __post_init__(self):
        for name in ("airspeed_max_m_s", "climb_max_m_s", "accel_max_m_s2", "tau_s"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0:
                raise ZenswarmError(f"uav.{name.removesuffix('_m_s').removesuffix('_m_s2').removesuffix('_s')}"
                                    f" must be a positive number, got {value!r}")


@dataclass(frozen=True)
class VehicleState:
    """World-frame state: position_m (3,), air_velocity_m_s (3,), ground_velocity_m_s (3,)."""

    position_m: np.ndarray
    air_velocity_m_s: np.ndarray
    ground_velocity_m_s: np.ndarray

    @staticmethod
    def at_rest(position) -> "VehicleState":
        p = np.zeros(3)
        given = np.asarray(position, dtype=float).reshape(-1)
        p[: len(given)] = given
        return VehicleState(p, np.zeros(3), np.zeros(3))

    @property
    def on_ground(self) -> bool:
        return bool(self.position_m[2] <= 1e-6)


def saturate_air_velocity(v_air, params: VehicleParams) -> np.ndarray:
    """Horizontal part clipped to the airspeed limit (direction kept), vertical to the climb limit."""
    vx, vy, vz = (float(c) for c in v_air)
    return np.array(_saturated(vx, vy, vz, params))


def _saturated(vx: float, vy: float, vz: float, params: VehicleParams) -> tuple[float, float, float]:
    speed = math.hypot(vx, vy)
    if speed > params.airspeed_max_m_s:
        vx, vy = vx * params.airspeed_max_m_s / speed, vy * params.airspeed_max_m_s / speed
    return vx, vy, min(max(vz, -params.climb_max_m_s), params.climb_max_m_s)


def step(state: VehicleState, ground_velocity_setpoint, wind, t: float, dt: float,
         params: VehicleParams) -> VehicleState:
    """Advance by ``dt`` towards a world-frame ground-velocity setpoint (3,) in ``wind`` at time t.

    ``ground_velocity_setpoint`` None means "motors idle" (disarmed): the vehicle stays on the
    ground, or falls back to it at the climb limit if it was flying. (Plain floats inside: a fleet
    steps every vehicle 50 times a second, and numpy's per-call cost on 3-vectors was most of it.)
    """
    if dt <= 0:
        return state
    w = wind.velocity(state.position_m[:2], t)
    wx, wy = float(w[0]), float(w[1])
    if ground_velocity_setpoint is None:
        if state.on_ground:
            return VehicleState(state.position_m.copy(), np.zeros(3), np.zeros(3))
        tx, ty, tz = 0.0, 0.0, -params.climb_max_m_s
    else:
        sx, sy, sz = (float(c) for c in ground_velocity_setpoint)
        tx, ty, tz = _saturated(sx - wx, sy - wy, sz, params)
    # first-order lag, exact over dt, then the acceleration limit on the change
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
        # touched down (or never left): stop on the ground, wind cannot move a landed aircraft
        if not state.on_ground:
            px, py = px + gx * dt, py + gy * dt
        return VehicleState(np.array([px, py, 0.0]), np.zeros(3), np.zeros(3))
    return VehicleState(np.array([px + gx * dt, py + gy * dt, pz + gz * dt]), np.array([ax, ay, az]),
                        np.array([gx, gy, gz]))
