"""Simulated autopilots as pure state machines: MAVLink messages in, MAVLink messages out.

Two halves, one state:

- ``Autopilot`` (here) is one vehicle's message side. ``Autopilot.handle(msg, now)`` answers one
  received message (commands, modes, arming, setpoints, parameters) and ``encoder`` writes its
  telemetry.
- ``AutopilotArrays`` (simworld/flight_state.py) holds every vehicle's flight state as arrays, one
  row per vehicle, and ``advance(now)`` steps them all at once.

Each ``Autopilot`` reads and writes its own row (``state``, ``row``); one made on its own is a
fleet of one, and its ``tick(now)`` advances it and returns its telemetry due. There is no
socket and no clock here (simworld/endpoint.py adds those), so every rule below is tested with
plain function calls in tests/test_mavlink_autopilot.py, and the array step against the
per-vehicle one (tests/autopilot_reference.py) in tests/test_autopilot_arrays.py.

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

import numpy as np
from pymavlink.dialects.v20 import common as mav

from zenswarm.simworld import modes
from zenswarm.simworld.flight_state import (
    CODE,
    DEFAULT_RATES_HZ,
    MODES,
    MSG_IDS,
    AutopilotArrays,
    AutopilotConfig,
    Setpoint,
    _finite,
)
from zenswarm.simworld.params import ParamTable
from zenswarm.simworld.telemetry import TelemetryEncoder
from zenswarm.simworld.vehicle import VehicleState, ned_to_world

R = mav  # short alias for result codes below


class _Row:
    """An ``Autopilot`` attribute that is its row of one of the fleet's arrays, read through ``read``."""

    def __init__(self, array: str, read):
        self.array, self.read = array, read

    def __get__(self, ap, owner=None):
        return self if ap is None else self.read(getattr(ap.state, self.array)[ap.row])

    def __set__(self, ap, value) -> None:
        getattr(ap.state, self.array)[ap.row] = value


def fleet_autopilots(configs: list[AutopilotConfig], wind, now: float = 0.0) -> list["Autopilot"]:
    """One ``Autopilot`` per config over one shared ``AutopilotArrays`` (row i: configs[i])."""
    state = AutopilotArrays(configs, wind, now)
    return [Autopilot(c, wind, now, state=state, row=i) for i, c in enumerate(configs)]


class Autopilot:
    """One vehicle's autopilot: its messages, over its row of an ``AutopilotArrays``. Not
    thread-safe; the endpoint calls it from one loop."""

    def __init__(self, config: AutopilotConfig, wind, now: float = 0.0, encoder=None,
                 state: AutopilotArrays | None = None, row: int = 0):
        self.config = config
        self.wind = wind
        self.flavour = config.flavour
        self.boot = now
        self.state = state if state is not None else AutopilotArrays([config], wind, now)
        self.row = row
        self.state.members[row] = self
        self.setpoint_times: deque[float] = deque(maxlen=64)
        self.first_setpoint_s: float | None = None
        self.last_setpoint_s: float | None = None
        self.counters = {"received": 0, "setpoints": 0, "ignored_setpoints": 0, "unexpected": 0,
                         "commands": 0, "failsafes": 0}
        self.encoder = encoder or TelemetryEncoder(config)
        self.events: list[tuple[float, str]] = []  # (time, description): mode changes, failsafes
        self.params = ParamTable.for_flavour(self.flavour, config.takeoff_alt_m, config.offboard_loss_s)

    # ----------------------------------------------------------------- its row
    armed = _Row("armed", bool)
    hold_m = _Row("hold", np.copy)
    yaw_rad = _Row("yaw", float)
    failsafe_active = _Row("failsafe_active", bool)

    @property
    def time(self) -> float:
        return self.state.time

    @time.setter
    def time(self, value: float) -> None:
        self.state.time = value

    @property
    def vehicle(self) -> VehicleState:
        s, i = self.state, self.row
        return VehicleState(s.position[i].copy(), s.air_velocity[i].copy(), s.ground_velocity[i].copy())

    @vehicle.setter
    def vehicle(self, value: VehicleState) -> None:
        s, i = self.state, self.row
        s.position[i], s.air_velocity[i], s.ground_velocity[i] = (value.position_m, value.air_velocity_m_s,
                                                                  value.ground_velocity_m_s)

    @property
    def mode(self) -> str:
        return MODES[self.state.mode[self.row]]

    @mode.setter
    def mode(self, value: str) -> None:
        self.state.mode[self.row] = CODE[value]

    @property
    def home_m(self) -> np.ndarray:
        return self.state.home[self.row].copy()

    @property
    def landed_at(self) -> float | None:
        t = float(self.state.landed_at[self.row])
        return None if math.isnan(t) else t

    @landed_at.setter
    def landed_at(self, value: float | None) -> None:
        self.state.landed_at[self.row] = np.nan if value is None else value

    @property
    def setpoint(self) -> Setpoint | None:
        s, i = self.state, self.row
        if not s.sp_on[i]:
            return None
        yaw = float(s.sp_yaw[i])
        return Setpoint(float(s.sp_time[i]), s.sp_velocity[i].copy() if s.sp_has_velocity[i] else None,
                        s.sp_position[i].copy() if s.sp_has_position[i] else None, None if math.isnan(yaw) else yaw)

    @setpoint.setter
    def setpoint(self, sp: Setpoint | None) -> None:
        s, i = self.state, self.row
        s.sp_on[i] = sp is not None
        if sp is None:
            return
        s.sp_time[i] = sp.received_at
        s.sp_has_velocity[i], s.sp_velocity[i] = sp.velocity_m_s is not None, \
            (0.0 if sp.velocity_m_s is None else sp.velocity_m_s)
        s.sp_has_position[i], s.sp_position[i] = sp.position_m is not None, \
            (0.0 if sp.position_m is None else sp.position_m)
        s.sp_yaw[i] = np.nan if sp.yaw_rad is None else sp.yaw_rad

    @property
    def intervals_s(self) -> dict[int, float]:
        """The telemetry streams on, message id -> interval in s."""
        row = self.state.interval[self.row]
        return {mid: float(x) for mid, x in zip(MSG_IDS, row) if not math.isnan(x)}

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
                replies = self.params.handle(msg, self.encoder)
                if self.flavour == "px4":
                    self.state.offboard_loss_s[self.row] = self.params.get("COM_OF_LOSS_T")
                return replies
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
        col, s = MSG_IDS.index(mid), self.state
        if interval_us is None or interval_us == 0:
            s.interval[self.row, col] = 1.0 / DEFAULT_RATES_HZ[mid]
        elif interval_us < 0:
            s.interval[self.row, col] = np.nan  # -1: stop the stream
        else:
            s.interval[self.row, col] = max(interval_us * 1e-6, 0.005)  # at most 200 Hz
        s.next_due[self.row, col] = np.nan if math.isnan(s.interval[self.row, col]) else now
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
        # finiteness on the plain floats: numpy's per-call cost on 3-vectors, 2,000 setpoints a second at 200
        if use_vel:
            v = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
            if frame == mav.MAV_FRAME_BODY_NED:
                c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
                v[:2] = [c * v[0] - s * v[1], s * v[0] + c * v[1]]
            velocity = ned_to_world(v) if all(map(math.isfinite, v.tolist())) else None
        if use_pos:
            p = (msg.x, msg.y, msg.z)
            position = (ned_to_world(np.array(p, dtype=float)) + np.array([*self.home_m[:2], 0.0])
                        if all(map(math.isfinite, p)) else None)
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
        """Advance the fleet this autopilot flies in (alone: itself) to ``now``; return its telemetry due."""
        self.state.advance(now)
        due = self.state.due(now, [self.row])
        return self.telemetry(due[0][1], now) if due else []

    def telemetry(self, msg_ids, now: float) -> list:
        return [self.encoder.encode(mid, self, now) for mid in msg_ids]

    # the rare transitions AutopilotArrays finds on arrays, applied one vehicle at a time
    def _failsafe(self, now: float) -> None:
        target = "AUTO.LAND" if self.config.failsafe == "land" else "AUTO.LOITER"
        self._enter(target, now)
        self.failsafe_active = True
        self.counters["failsafes"] += 1
        self._event(now, f"failsafe: offboard signal lost -> {target}")

    def _takeoff_done(self, now: float) -> None:
        target = self.hold_m
        self._enter("AUTO.LOITER", now)  # PX4 switches to Hold when the takeoff is done
        self.hold_m = target

    def _event(self, now: float, text: str) -> None:
        self.events.append((now, text))
