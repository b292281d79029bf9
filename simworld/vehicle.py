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


def step_many(position, air_velocity, ground_velocity_setpoint, motors, wind, dt: float,
              airspeed_max, climb_max, accel_max, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Advance N vehicles by ``dt`` (> 0) towards their world-frame ground-velocity setpoints (N, 3).

    ``position`` and ``air_velocity`` are (N, 3), ``wind`` (N, 2) the wind at each vehicle; the
    limits are per vehicle (N,) (VehicleParams' fields). ``motors`` (N,) False means "motors
    idle" (disarmed): the vehicle stays on the ground, or falls back to it at the climb limit if it
    was flying. Returns the new (position, air velocity, ground velocity).
    """
    p, va = np.asarray(position, dtype=float), np.asarray(air_velocity, dtype=float)
    on_ground = p[:, 2] <= 1e-6
    target = np.array(ground_velocity_setpoint, dtype=float)
    target[:, :2] -= wind
    # the airspeed limit clips the horizontal air velocity (direction kept), the climb limit the vertical
    speed = np.hypot(target[:, 0], target[:, 1])
    fast = speed > airspeed_max
    target[fast, :2] = target[fast, :2] * airspeed_max[fast, None] / speed[fast, None]
    target[:, 2] = np.minimum(np.maximum(target[:, 2], -climb_max), climb_max)
    idle = ~np.asarray(motors, dtype=bool)
    target[idle, :2], target[idle, 2] = 0.0, -climb_max[idle]
    # first-order lag, exact over dt, then the acceleration limit on the change
    d = (1.0 - np.exp(-dt / tau))[:, None] * (target - va)
    norm, dv_max = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2]), accel_max * dt
    hard = norm > dv_max
    d[hard] = d[hard] * dv_max[hard, None] / norm[hard, None]
    a = va + d
    g = a.copy()
    g[:, :2] += wind
    new_p = p + g * dt
    # touched down (or never left): stop on the ground, wind cannot move a landed aircraft
    down = (p[:, 2] + g[:, 2] * dt <= 0.0) & (g[:, 2] <= 0.0)
    new_p[down & on_ground, :2] = p[down & on_ground, :2]
    new_p[down, 2] = 0.0
    parked = idle & on_ground  # motors off on the ground: nothing moves
    new_p[parked] = p[parked]
    a[down | parked] = 0.0
    g[down | parked] = 0.0
    return new_p, a, g
