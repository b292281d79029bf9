"""A simulated autopilot as a pure state machine: MAVLink messages in, MAVLink messages out.

``Autopilot.handle(msg, now)`` answers one received message; ``Autopilot.tick(now)`` advances the
flight dynamics (simworld/vehicle.py) to ``now`` and returns the telemetry that has fallen due.
There is no socket and no clock here (simworld/endpoint.py adds those), so every rule below is
tested with plain function calls in tests/test_mavlink_autopilot.py.

Behaviour follows PX4 (default) or ArduPilot Copter (``flavour="ardupilot"``), as documented by
each project:
- HEARTBEAT from component 1, autopilot MAV_AUTOPILOT_PX4 / ARDUPILOTMEGA, truthful base mode
  (armed, custom-mode flags), custom mode and system status (STANDBY / ACTIVE / CRITICAL).
- Offboard (PX4): entering OFFBOARD while armed is refused unless setpoints arrive at > 2 Hz; any
  mode change is accepted while disarmed; arming in OFFBOARD needs the stream too. With the stream
  lost for ``offboard_loss_s`` (COM_OF_LOSS_T, 1 s) the vehicle fails safe to Hold (or Land).
- GUIDED (ArduPilot): a velocity setpoint is obeyed for 3 s (GUIDED_POSVEL_TIMEOUT_MS), then the
  vehicle stops and holds; no stream is needed to enter GUIDED.
- Result codes follow MAV_RESULT's definitions: TEMPORARILY_REJECTED when the state forbids it now
  (retrying later can work), DENIED for invalid parameters, UNSUPPORTED for unknown commands.
- Unused command parameters arrive as NaN: every parameter is read through ``_finite``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mav

from zenswarm.core.errors import ZenswarmError
from zenswarm.simworld import modes
from zenswarm.simworld.params import ParamTable
from zenswarm.simworld.telemetry import TelemetryEncoder
from zenswarm.simworld.vehicle import VehicleParams, VehicleState, ned_to_world, step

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
R = mav  # short alias for result codes below
HOLD_GAIN = 1.0  # 1/s, position-hold and position-setpoint P gain
LAND_SPEED_M_S = 0.7
AUTO_DISARM_S = 2.0  # COM_DISARM_LAND
GUIDED_TIMEOUT_S = 3.0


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


class Autopilot:
    """One vehicle's autopilot. Not thread-safe; the endpoint calls it from one loop."""

    def __init__(self, config: AutopilotConfig, wind, now: float = 0.0, encoder=None):
        self.config = config
        self.wind = wind
        self.flavour = config.flavour
        self.boot = now
        self.time = now
        self.vehicle = VehicleState.at_rest(config.start_m)
        self.home_m = self.vehicle.position_m.copy()
        self.armed = False
        self.mode = "AUTO.LOITER" if self.flavour == "px4" else "STABILIZE"
        self.hold_m = self.home_m.copy()
        self.yaw_rad = 0.0
        self.setpoint: Setpoint | None = None
        self.setpoint_times: deque[float] = deque(maxlen=64)
        self.first_setpoint_s: float | None = None
        self.last_setpoint_s: float | None = None
        self.failsafe_active = False
        self.landed_at: float | None = None
        self.counters = {"received": 0, "setpoints": 0, "ignored_setpoints": 0, "unexpected": 0,
                         "commands": 0, "failsafes": 0}
        self.intervals_s = {mid: 1.0 / hz for mid, hz in DEFAULT_RATES_HZ.items()}
        self.next_due = {mid: now for mid in self.intervals_s}
        self.encoder = encoder or TelemetryEncoder(config)
        self.events: list[tuple[float, str]] = []  # (time, description): mode changes, failsafes
        self.params = ParamTable.for_flavour(self.flavour, config.takeoff_alt_m, config.offboard_loss_s)

    # ----------------------------------------------------------------- queries
    @property
    def in_air(self) -> bool:
        return not self.vehicle.on_ground

    def stream_ok(self, now: float) -> bool:
        """PX4's offboard proof of life at > 2 Hz: the last setpoint younger than 0.5 s, and the
        setpoints of the last 2 s (if more than one) spaced by less than 0.5 s on average.

        A single fresh setpoint passes, as in PX4 (its offboard check tests freshness), so that a
        client may send one setpoint and switch at once (MAVSDK's ``offboard.start()`` does).
        """
        recent = [t for t in self.setpoint_times if now - t <= 2.0]
        if not recent or now - recent[-1] >= 0.5:
            return False
        return len(recent) == 1 or (recent[-1] - recent[0]) / (len(recent) - 1) < 0.5

    def landed_state(self) -> int:
        if self.vehicle.on_ground:
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.mode in ("AUTO.TAKEOFF",):
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode in ("AUTO.LAND", "LAND"):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def system_status(self) -> int:
        if self.failsafe_active:
            return mav.MAV_STATE_CRITICAL
        return mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY

    # ----------------------------------------------------------------- input
    def handle(self, msg, now: float) -> list:
        """Answer one received message; returns the replies (possibly none)."""
        self.counters["received"] += 1
        kind = msg.get_type()
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            if msg.target_system not in (0, self.config.system_id):
                return []
            return self._command(msg, now)
        if kind == "SET_POSITION_TARGET_LOCAL_NED":
            if msg.target_system in (0, self.config.system_id):
                self._setpoint(msg, now)
            return []
        if kind == "SET_MODE":
            if msg.target_system == self.config.system_id:
                self._set_mode(modes.mode_from_custom(self.flavour, msg.custom_mode), now)
            return []
        if kind == "TIMESYNC":
            if msg.tc1 == 0:
                return [self.encoder.timesync(int((now - self.boot) * 1e9), msg.ts1)]
            return []
        if kind == "HEARTBEAT":
            return []
        if kind in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            if msg.target_system in (0, self.config.system_id):
                return self.params.handle(msg, self.encoder)
            return []
        self.counters["unexpected"] += 1
        return []

    def _command(self, msg, now: float) -> list:
        self.counters["commands"] += 1
        cmd = msg.command
        if msg.get_type() == "COMMAND_INT":
            p = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        else:
            p = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
        extra: list = []
        if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            result = self._arm_disarm(_finite(p[0], -1.0), _finite(p[1], 0.0), now)
        elif cmd == mav.MAV_CMD_DO_SET_MODE:
            name = modes.mode_from_command(self.flavour, _finite(p[0], 0.0), _finite(p[1], -1.0), p[2])
            result = self._set_mode(name, now)
        elif cmd == mav.MAV_CMD_NAV_TAKEOFF:
            result = self._takeoff(p[6], now)
        elif cmd == mav.MAV_CMD_NAV_LAND:
            result = self._set_mode("AUTO.LAND" if self.flavour == "px4" else "LAND", now) \
                if self.armed else R.MAV_RESULT_TEMPORARILY_REJECTED
        elif cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            result = self._set_mode("AUTO.RTL" if self.flavour == "px4" else "RTL", now) \
                if self.armed else R.MAV_RESULT_TEMPORARILY_REJECTED
        elif cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            result = self._set_interval(_finite(p[0], -1.0), _finite(p[1], None), now)
        elif cmd in (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            wanted = mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION if cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES \
                else _finite(p[0], -1.0)
            reply = self._one_shot(int(wanted), now)
            result = R.MAV_RESULT_ACCEPTED if reply is not None else R.MAV_RESULT_UNSUPPORTED
            if reply is not None:
                extra.append(reply)
        else:
            result = R.MAV_RESULT_UNSUPPORTED
        ack = self.encoder.command_ack(cmd, result, msg.get_srcSystem(), msg.get_srcComponent())
        return [ack, *extra]  # the ack first: clients wait for it before the requested message

    def _arm_disarm(self, arm: float, force: float, now: float) -> int:
        if arm == 1.0:
            if self.armed:
                return R.MAV_RESULT_ACCEPTED
            if self.flavour == "px4" and self.mode == "OFFBOARD" and not self.stream_ok(now):
                return R.MAV_RESULT_TEMPORARILY_REJECTED  # "arming denied: no offboard signal"
            self.armed = True
            self.landed_at = None
            self.hold_m = self.vehicle.position_m.copy()
            self._event(now, "armed")
            return R.MAV_RESULT_ACCEPTED
        if arm == 0.0:
            if not self.armed:
                return R.MAV_RESULT_ACCEPTED
            if self.in_air and force != 21196.0:  # the MAVLink "force" magic number
                return R.MAV_RESULT_TEMPORARILY_REJECTED
            self._disarm(now)
            return R.MAV_RESULT_ACCEPTED
        return R.MAV_RESULT_DENIED

    def _disarm(self, now: float) -> None:
        self.armed = False
        self.failsafe_active = False
        self._event(now, "disarmed")

    def _set_mode(self, name: str | None, now: float) -> int:
        supported = modes.PX4_SUPPORTED if self.flavour == "px4" else modes.ARDUPILOT_SUPPORTED
        if name is None:
            return R.MAV_RESULT_DENIED
        if name not in supported:
            return R.MAV_RESULT_TEMPORARILY_REJECTED  # a real mode this vehicle cannot fly now (no RC)
        if name == "AUTO.TAKEOFF":
            return self._takeoff(float("nan"), now)
        if name == "OFFBOARD" and self.armed and not self.stream_ok(now):
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        if name in ("AUTO.LAND", "LAND", "AUTO.RTL", "RTL") and not self.armed:
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        self._enter(name, now)
        return R.MAV_RESULT_ACCEPTED

    def _enter(self, name: str, now: float) -> None:
        if name != self.mode:
            self._event(now, f"mode {self.mode} -> {name}")
        self.mode = name
        self.failsafe_active = False
        self.hold_m = self.vehicle.position_m.copy()
        if name == "GUIDED":
            self.setpoint = None  # ArduPilot: entering GUIDED holds until a new target arrives

    def _takeoff(self, altitude, now: float) -> int:
        if not self.armed:
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        if self.flavour == "ardupilot" and self.mode != "GUIDED":
            return R.MAV_RESULT_TEMPORARILY_REJECTED  # ArduPilot takes off only in GUIDED
        alt = _finite(altitude, None)
        if alt is None:
            target = self.params.get("MIS_TAKEOFF_ALT") if self.flavour == "px4" else \
                self.params.get("PILOT_TKOFF_ALT") / 100.0
        elif self.flavour == "px4":
            target = alt - self.config.home_alt_m  # PX4: param7 is AMSL
        else:
            target = alt  # ArduPilot: relative to home
        if not target > 0:
            return R.MAV_RESULT_DENIED
        self.hold_m = np.array([*self.vehicle.position_m[:2], target])
        if self.flavour == "px4":
            self._event(now, f"mode {self.mode} -> AUTO.TAKEOFF")
            self.mode = "AUTO.TAKEOFF"
        else:
            self.setpoint = Setpoint(now, None, self.hold_m.copy(), None)
        return R.MAV_RESULT_ACCEPTED

    def _set_interval(self, msg_id: float, interval_us, now: float) -> int:
        mid = int(msg_id)
        if mid not in self.encoder.streamable:
            return R.MAV_RESULT_UNSUPPORTED
        if interval_us is None or interval_us == 0:
            self.intervals_s[mid] = 1.0 / DEFAULT_RATES_HZ[mid] if mid in DEFAULT_RATES_HZ else None
        elif interval_us < 0:
            self.intervals_s[mid] = None  # -1: stop the stream
        else:
            self.intervals_s[mid] = max(interval_us * 1e-6, 0.005)  # at most 200 Hz
        if self.intervals_s.get(mid) is None:
            self.intervals_s.pop(mid, None)
        else:
            self.next_due[mid] = now
        return R.MAV_RESULT_ACCEPTED

    def _one_shot(self, msg_id: int, now: float):
        if msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            return self.encoder.autopilot_version()
        if msg_id in self.encoder.streamable:
            return self.encoder.encode(msg_id, self, now)
        return None

    def _setpoint(self, msg, now: float) -> None:
        mask = msg.type_mask
        frame = msg.coordinate_frame
        if frame not in (mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_NED):
            self.counters["ignored_setpoints"] += 1
            return
        use_pos = not mask & 0b111
        use_vel = not mask & 0b111000
        use_yaw = not mask & (1 << 10)
        velocity = position = None
        if use_vel:
            v = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
            if frame == mav.MAV_FRAME_BODY_NED:
                c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
                v[:2] = [c * v[0] - s * v[1], s * v[0] + c * v[1]]
            velocity = ned_to_world(v) if np.all(np.isfinite(v)) else None
        if use_pos:
            p = np.array([msg.x, msg.y, msg.z], dtype=float)
            position = ned_to_world(p) + np.array([*self.home_m[:2], 0.0]) if np.all(np.isfinite(p)) else None
        if velocity is None and position is None:
            self.counters["ignored_setpoints"] += 1  # acceleration-only, or NaN in used fields
            return
        yaw = msg.yaw if use_yaw and math.isfinite(msg.yaw) else None
        self.counters["setpoints"] += 1
        if self.first_setpoint_s is None:
            self.first_setpoint_s = now
        self.last_setpoint_s = now
        self.setpoint = Setpoint(now, velocity, position, yaw)
        self.setpoint_times.append(now)

    # ----------------------------------------------------------------- time
    def tick(self, now: float) -> list:
        """Advance dynamics and rules to ``now``; return the telemetry due."""
        dt = now - self.time
        if dt > 0:
            self._rules(now)
            # sub-step so a slow caller does not make the first-order lag unstable
            n = max(1, int(math.ceil(dt / 0.02)))
            for k in range(n):
                t = self.time + k * dt / n
                self.vehicle = step(self.vehicle, self._guidance(t), self.wind, t, dt / n, self.config.params)
            self.time = now
            self._after_motion(now)
        out = []
        for mid, interval in self.intervals_s.items():
            if now >= self.next_due.get(mid, now):
                out.append(self.encoder.encode(mid, self, now))
                # keep the phase, but never queue a burst after a stall
                self.next_due[mid] = max(self.next_due.get(mid, now) + interval, now + 0.5 * interval)
        return out

    def _rules(self, now: float) -> None:
        if (self.flavour == "px4" and self.armed and self.mode == "OFFBOARD"
                and (self.setpoint is None or now - self.setpoint.received_at > self.params.get("COM_OF_LOSS_T"))):
            target = "AUTO.LAND" if self.config.failsafe == "land" else "AUTO.LOITER"
            self._enter(target, now)
            self.failsafe_active = True
            self.counters["failsafes"] += 1
            self._event(now, f"failsafe: offboard signal lost -> {target}")

    def _guidance(self, t: float):
        """World-frame ground-velocity setpoint for the current mode (None: motors off)."""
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
                self.hold_m = p.copy()  # ArduPilot: velocity timeout -> stop and hold here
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
            target = self.hold_m.copy()
            self._enter("AUTO.LOITER", now)  # PX4 switches to Hold when the takeoff is done
            self.hold_m = target
        if self.armed and self.vehicle.on_ground and self.mode in ("AUTO.LAND", "LAND"):
            if self.landed_at is None:
                self.landed_at = now
            elif now - self.landed_at >= AUTO_DISARM_S:
                self._disarm(now)

    def _event(self, now: float, text: str) -> None:
        self.events.append((now, text))
