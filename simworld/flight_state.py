"""Every simulated vehicle's flight state as arrays, one row per vehicle, and the step of them all.

``AutopilotArrays.advance(now)`` steps the whole fleet at once: the offboard-loss rule, each mode's
guidance, the flight dynamics (simworld/vehicle.py) and the end of take-offs and landings;
``due(now)`` says which telemetry has fallen due, vehicle by vehicle. (A fleet of 200 vehicles
stepped one Python object at a time never idled: 62-79 % of its samples were in the per-vehicle
tick.) Each vehicle's message side, which reads and writes its row, is ``Autopilot``
(simworld/autopilot.py); the rules both follow are described there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mav

from zenswarm.core.errors import ZenswarmError
from zenswarm.simworld import modes
from zenswarm.simworld.vehicle import VehicleParams, VehicleState, step_many

if TYPE_CHECKING:
    from zenswarm.simworld.autopilot import Autopilot

#: Default telemetry rates in Hz (roughly PX4's "onboard" link profile, reduced for 50 vehicles).
DEFAULT_RATES_HZ = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.2,
}
MSG_IDS = tuple(DEFAULT_RATES_HZ)  # the columns of the telemetry schedule
HOLD_GAIN = 1.0  # 1/s, position-hold and position-setpoint P gain
LAND_SPEED_M_S = 0.7
AUTO_DISARM_S = 2.0  # COM_DISARM_LAND
GUIDED_TIMEOUT_S = 3.0
SUBSTEP_S = 0.02  # a slow caller's interval is cut into steps this long: the lag stays stable

@dataclass(frozen=True)
class AutopilotConfig:
    index: int = 0  # vehicle i: system id i + 1
    flavour: str = "px4"  # "px4" | "ardupilot"
    start_m: tuple[float, ...] = (0.0, 0.0)  # world frame x east, y north (, z up)
    home_lat_deg: float = 47.397742  # geodetic world origin (PX4 SITL's default home, Zurich)
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    takeoff_alt_m: float = 2.5  # MIS_TAKEOFF_ALT
    offboard_loss_s: float = 1.0  # COM_OF_LOSS_T
    failsafe: str = "hold"  # "hold" | "land"
    params: VehicleParams = field(default_factory=VehicleParams)

    def __post_init__(self):
        if self.flavour not in ("px4", "ardupilot"):
            raise ZenswarmError(f"uav.flavour must be 'px4' or 'ardupilot', got {self.flavour!r}")
        if self.failsafe not in ("hold", "land"):
            raise ZenswarmError(f"uav.failsafe must be 'hold' or 'land', got {self.failsafe!r}")
        if not 0 <= self.index < 254:
            raise ZenswarmError(f"vehicle index must be in [0, 253], got {self.index}")

    @property
    def system_id(self) -> int:
        return self.index + 1


def _finite(value, default=None):
    return value if value is not None and math.isfinite(value) else default


@dataclass
class Setpoint:
    """The last accepted SET_POSITION_TARGET_LOCAL_NED, in the world frame."""

    received_at: float
    velocity_m_s: np.ndarray | None  # (3,) or None if the velocity fields were masked
    position_m: np.ndarray | None
    yaw_rad: float | None


#: Every mode a simulated vehicle can be in; the arrays hold its index (string comparisons over an
#: object array cost more than the whole step).
MODES = tuple(dict.fromkeys(("STABILIZE", *modes.PX4_SUPPORTED, *modes.ARDUPILOT_SUPPORTED)))
CODE = {name: i for i, name in enumerate(MODES)}
OFFBOARD, GUIDED, TAKEOFF = CODE["OFFBOARD"], CODE["GUIDED"], CODE["AUTO.TAKEOFF"]


def _is(mode: np.ndarray, *names: str) -> np.ndarray:
    out = mode == CODE[names[0]]
    for name in names[1:]:
        out |= mode == CODE[name]
    return out


class AutopilotArrays:
    """Every vehicle's flight state, one row per vehicle, world frame: what ``advance`` steps.

    Rows of ``position``, ``air_velocity``, ``ground_velocity``, ``home``, ``hold`` (N, 3); per
    vehicle ``armed``, ``mode`` (an index into MODES), ``yaw``, ``failsafe_active``,
    ``landed_at`` (NaN: not landed); the last setpoint as ``sp_on``, ``sp_time``,
    ``sp_velocity``/``sp_has_velocity``, ``sp_position``/``sp_has_position``, ``sp_yaw`` (NaN:
    none); the telemetry schedule ``interval``/``next_due`` (N, len(MSG_IDS)), NaN: stream off.
    The rare transitions (a failsafe, a take-off's end, a landing's disarm) are found here on
    arrays and applied by the vehicle's ``Autopilot``, which also keeps its events and counters.
    """

    def __init__(self, configs: list[AutopilotConfig], wind, now: float = 0.0):
        n = len(configs)
        self.wind, self.time = wind, now
        self.position = np.zeros((n, 3))
        for i, c in enumerate(configs):
            self.position[i] = VehicleState.at_rest(c.start_m).position_m
        self.air_velocity, self.ground_velocity = np.zeros((n, 3)), np.zeros((n, 3))
        self.home, self.hold = self.position.copy(), self.position.copy()
        self.armed = np.zeros(n, bool)
        self.mode = np.array([CODE["AUTO.LOITER" if c.flavour == "px4" else "STABILIZE"] for c in configs], dtype=np.int8)
        self.yaw = np.zeros(n)
        self.failsafe_active = np.zeros(n, bool)
        self.landed_at = np.full(n, np.nan)
        self.sp_on, self.sp_time = np.zeros(n, bool), np.zeros(n)
        self.sp_velocity, self.sp_has_velocity = np.zeros((n, 3)), np.zeros(n, bool)
        self.sp_position, self.sp_has_position = np.zeros((n, 3)), np.zeros(n, bool)
        self.sp_yaw = np.full(n, np.nan)
        self.px4 = np.array([c.flavour == "px4" for c in configs])
        self.offboard_loss_s = np.array([c.offboard_loss_s for c in configs], dtype=float)  # COM_OF_LOSS_T
        self.limits = tuple(np.array([getattr(c.params, name) for c in configs], dtype=float)
                            for name in ("airspeed_max_m_s", "climb_max_m_s", "accel_max_m_s2", "tau_s"))
        self.interval = np.tile([1.0 / DEFAULT_RATES_HZ[mid] for mid in MSG_IDS], (n, 1))
        self.next_due = np.full((n, len(MSG_IDS)), float(now))
        self.members: list[Autopilot | None] = [None] * n

    def __len__(self) -> int:
        return len(self.mode)

    @property
    def on_ground(self) -> np.ndarray:
        return self.position[:, 2] <= 1e-6

    # ----------------------------------------------------------------- time
    def advance(self, now: float) -> None:
        """Advance every vehicle's rules and dynamics to ``now``."""
        dt = now - self.time
        if dt <= 0:
            return
        self._offboard_loss(now)
        n = max(1, int(math.ceil(dt / SUBSTEP_S)))
        for k in range(n):
            t = self.time + k * dt / n
            setpoint, motors = self._guidance(t)
            w = np.asarray(self.wind.velocity(self.position[:, :2], t), dtype=float).reshape(-1, 2)
            self.position, self.air_velocity, self.ground_velocity = step_many(
                self.position, self.air_velocity, setpoint, motors, w, dt / n, *self.limits)
        self.time = now
        self._after_motion(now)

    def due(self, now: float, rows=None) -> list[tuple[int, list[int]]]:
        """The telemetry due at ``now`` as (row, message ids), for ``rows`` (default: all); each
        stream keeps its phase but never queues a burst after a stall."""
        view = slice(None) if rows is None else np.asarray(rows)
        base = np.arange(len(self))[view]
        hit = now >= self.next_due[view]  # NaN (stream off) is never due
        r, c = np.nonzero(hit)
        if not len(r):
            return []
        r = base[r]
        interval = self.interval[r, c]
        self.next_due[r, c] = np.maximum(self.next_due[r, c] + interval, now + 0.5 * interval)
        out: list[tuple[int, list[int]]] = []
        for row, col in zip(r.tolist(), c.tolist()):
            if not out or out[-1][0] != row:
                out.append((row, []))
            out[-1][1].append(MSG_IDS[col])
        return out

    def _offboard_loss(self, now: float) -> None:
        lost = (self.px4 & self.armed & (self.mode == OFFBOARD)
                & (~self.sp_on | (now - self.sp_time > self.offboard_loss_s)))
        for i in np.flatnonzero(lost):
            self.members[i]._failsafe(now)

    def _guidance(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Every vehicle's world-frame ground-velocity setpoint (N, 3) for its mode, and whether
        its motors run (disarmed: off). The rarer branches are skipped when no vehicle takes them."""
        p, mode, armed = self.position, self.mode, self.armed
        on_ground = self.on_ground
        offboard = mode == OFFBOARD
        following = armed & (offboard | (mode == GUIDED)) & self.sp_on
        fresh = following & (offboard | (t - self.sp_time <= GUIDED_TIMEOUT_S) | ~self.sp_has_velocity)
        turn = fresh & ~np.isnan(self.sp_yaw)
        if turn.any():
            self.yaw[turn] = self.sp_yaw[turn]
        v = np.where(self.sp_has_velocity[:, None], self.sp_velocity, 0.0)
        v = v + np.where(self.sp_has_position[:, None], HOLD_GAIN * (self.sp_position - p), 0.0)
        v[fresh & ~self.sp_has_position & on_ground & (v[:, 2] <= 0)] = 0.0  # a velocity alone never digs in
        rest = armed & ~fresh
        if not rest.any():
            return v, armed.copy()
        expired = following & ~fresh  # ArduPilot: velocity timeout -> stop and hold here
        if expired.any():
            self.hold[expired] = p[expired]
            self.sp_on[expired] = False
        land, rtl = rest & _is(mode, "AUTO.LAND", "LAND"), rest & _is(mode, "AUTO.RTL", "RTL")
        hover = rest & ~land & ~rtl
        still = hover & on_ground & (mode != TAKEOFF)
        hover &= ~still
        if land.any():
            v[land, :2] = HOLD_GAIN * (self.hold[land, :2] - p[land, :2])
            v[land, 2] = -LAND_SPEED_M_S
        if rtl.any():
            d = self.home[:, :2] - p[:, :2]
            v[rtl, :2] = HOLD_GAIN * d[rtl] * 3.0
            v[rtl, 2] = 0.0
            home = rtl & (np.hypot(d[:, 0], d[:, 1]) < 0.3)  # back over home: land there
            self.hold[home, :2], self.hold[home, 2] = self.home[home, :2], 0.0
            mode[home & (mode == CODE["AUTO.RTL"])] = CODE["AUTO.LAND"]
            mode[home & (mode == CODE["RTL"])] = CODE["LAND"]
        v[still] = 0.0
        v[hover] = HOLD_GAIN * (self.hold[hover] - p[hover]) * np.array([1.0, 1.0, 1.5])
        return v, armed.copy()

    def _after_motion(self, now: float) -> None:
        took_off = (self.mode == TAKEOFF) & (np.abs(self.position[:, 2] - self.hold[:, 2]) < 0.1)
        for i in np.flatnonzero(took_off):
            self.members[i]._takeoff_done(now)
        landing = self.armed & self.on_ground & _is(self.mode, "AUTO.LAND", "LAND")
        if not landing.any():
            return
        touched = landing & np.isnan(self.landed_at)
        self.landed_at[touched] = now
        for i in np.flatnonzero(landing & ~touched & (now - self.landed_at >= AUTO_DISARM_S)):
            self.members[i]._disarm(now)
