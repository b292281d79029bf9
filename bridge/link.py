"""One vehicle's MAVLink link as the bridge sees it: a pure state machine, no socket, no clock.

``VehicleLink.on_message(msg, now)`` digests what the vehicle sent; ``VehicleLink.poll(now)``
returns the messages to send now (GCS heartbeat at 1 Hz, command retries, the setpoint stream).
simworld/endpoint.py's counterpart on the bridge side is bridge/runner.py.

Bring-up, one step at a time, each a COMMAND_LONG retried every ``retry_s`` until acknowledged:

    wait heartbeat -> message rates -> home -> [GUIDED] -> arm -> takeoff -> climb -> stream -> OFFBOARD -> ready

World positions: LOCAL_POSITION_NED is relative to each vehicle's own home, so the link asks for
HOME_POSITION and places the home in the world frame from its latitude/longitude about the
scenario's geodetic origin (``origin_lat_deg``/``origin_lon_deg``); world = home + local.

(ArduPilot flavour: GUIDED before arming, since it takes off only in GUIDED; PX4: OFFBOARD after
the climb, once setpoints already stream.) A TEMPORARILY_REJECTED answer is retried; DENIED,
UNSUPPORTED or FAILED stop the bring-up with a ``LinkError`` naming command, result and what to
check (pattern 7: a typed error carrying result and origin).

Setpoints: zero velocity (hold) until the agent's first setpoint; then each new one goes out at
the next poll (as MAVROS forwards a setpoint: waiting for the stream's next slot added up to
100 ms to the setpoint-to-motion latency), and the last one is re-sent at ``stream_hz`` (>= 10 Hz)
until it is older than ``setpoint_timeout_s``; then the bridge
stops streaming on purpose, so that a dead agent
makes the vehicle fail safe (PX4 Hold after COM_OF_LOSS_T) instead of flying its last command on.

Link loss: no HEARTBEAT for ``link_timeout_s`` (3 s) makes ``alive`` False; a heartbeat brings it
back and the bring-up runs again from the message rates: every step is idempotent (already armed,
already at altitude, already in offboard are skipped), so a vehicle that merely lost its link
resumes at once and one that rebooted is brought up again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mav

from zenswarm.bridge.frames import velocity_setpoint
from zenswarm.core.errors import ZenswarmError
from zenswarm.simworld.telemetry import global_to_local

VELOCITY_MASK = 0b0000_1101_1100_0111  # use vx, vy, vz only (MAVSDK's velocity-NED mask without yaw)
PX4_OFFBOARD = 6
ARDUPILOT_GUIDED = 4
RESULT_NAMES = {v.name: k for k, v in mav.enums["MAV_RESULT"].items()}
#: what a vehicle sends that the link reads nothing from (counted as received, nothing else)
IGNORED = ("SYS_STATUS", "ATTITUDE", "GLOBAL_POSITION_INT", "PARAM_VALUE", "AUTOPILOT_VERSION", "STATUSTEXT",
           "TIMESYNC")
IGNORED_IDS = frozenset(getattr(mav, f"MAVLINK_MSG_ID_{name}") for name in IGNORED)


class LinkError(ZenswarmError):
    """A bring-up command the vehicle refused for good; carries ``result`` and ``origin``."""

    def __init__(self, system_id: int, origin: str, result: int, hint: str):
        name = mav.enums["MAV_RESULT"][result].name if result in mav.enums["MAV_RESULT"] else str(result)
        super().__init__(f"vehicle {system_id}: {origin} refused with {name}; {hint}")
        self.result, self.origin = result, origin


@dataclass(frozen=True)
class LinkSettings:
    takeoff_alt_m: float = 2.5
    stream_hz: float = 10.0
    setpoint_timeout_s: float = 0.5
    max_setpoint_m_s: float = 50.0  # faster is a faulty agent (and past 3.4e38 no float32 can carry it)
    link_timeout_s: float = 3.0
    retry_s: float = 1.0
    max_retries: int = 10
    telemetry_hz: float = 20.0  # LOCAL_POSITION_NED rate asked for
    origin_lat_deg: float = 47.397742  # geodetic world origin (simworld's default)
    origin_lon_deg: float = 8.545594


@dataclass
class VehicleTelemetry:
    """What the bridge knows of one vehicle, in the world frame (x east, y north, z up)."""

    position_m: np.ndarray = field(default_factory=lambda: np.full(3, np.nan))
    velocity_m_s: np.ndarray = field(default_factory=lambda: np.zeros(3))
    armed: bool = False
    custom_mode: int = 0
    system_status: int = 0
    landed_state: int = 0
    vehicle_time_s: float = 0.0  # time_boot of the last LOCAL_POSITION_NED
    received_at: float = -math.inf


def vector3(values) -> tuple[float, float, float]:
    """1-3 numbers as plain floats (x, y, z), the missing ones 0.

    >>> vector3([0.5, -1]), vector3(np.array([1.0, 2.0, 3.0])), vector3([])
    ((0.5, -1.0, 0.0), (1.0, 2.0, 3.0), (0.0, 0.0, 0.0))
    """
    v = tuple(float(x) for x in (values.ravel().tolist() if isinstance(values, np.ndarray) else values))
    if len(v) > 3:
        raise ValueError(f"a velocity has at most 3 components, got {len(v)}")
    return v + (0.0,) * (3 - len(v))


class VelocitySetpoint:
    """A SET_POSITION_TARGET_LOCAL_NED (velocity only, NED) that ``poll`` puts out: it reads like
    pymavlink's message (``get_type``, ``vx``, ``vy``, ``vz``) and packs to the same bytes
    (bridge/frames.py), without pymavlink's encode + pack (25 us, 2,000 a second at 200 vehicles)."""

    __slots__ = ("time_boot_ms", "target_system", "vx", "vy", "vz")

    def __init__(self, time_boot_ms: int, target_system: int, vx: float, vy: float, vz: float):
        self.time_boot_ms, self.target_system, self.vx, self.vy, self.vz = time_boot_ms, target_system, vx, vy, vz

    @staticmethod
    def get_type() -> str:
        return "SET_POSITION_TARGET_LOCAL_NED"

    def pack(self, link_mav) -> bytes:
        return velocity_setpoint(link_mav, self.time_boot_ms, self.target_system, 1, mav.MAV_FRAME_LOCAL_NED,
                                 VELOCITY_MASK, self.vx, self.vy, self.vz)


class VehicleLink:
    STEPS = ("heartbeat", "rates", "home", "guided", "arm", "takeoff", "climb", "stream", "offboard", "ready")

    def __init__(self, system_id: int, flavour: str = "px4", settings: LinkSettings = LinkSettings(),
                 source_system: int = 255, source_component: int = 190):
        self.system_id = system_id
        self.flavour = flavour
        self.settings = settings
        self.mav = mav.MAVLink(None, srcSystem=source_system, srcComponent=source_component)
        self.telemetry = VehicleTelemetry()
        self.step = "heartbeat"
        self.last_heartbeat = -math.inf
        self.alive = False
        self.error: LinkError | None = None
        self._pending: tuple[int, tuple, float, int] | None = None  # command, params, sent_at, tries
        self._next_gcs_heartbeat = -math.inf
        self._next_setpoint = -math.inf
        self._new_setpoint = False  # a changed agent setpoint waits for no stream slot
        self._stream_started = math.inf
        self._rates_left: list[tuple[int, float]] = []
        self.home_world: np.ndarray | None = None
        self._offboard_accepted_at = -math.inf
        self.setpoint_world: tuple[float, float, float] | None = None
        self.setpoint_stamp = -math.inf
        self.counters = {"received": 0, "setpoints_sent": 0, "heartbeats": 0, "acks": 0, "unexpected": 0,
                         "link_losses": 0, "retries": 0, "refused_setpoints": 0}
        self.loss_vehicle_times_s: list[float] = []

    # ------------------------------------------------------------------ input from the agent
    def set_velocity(self, velocity_world_m_s, now: float) -> None:
        """Take the agent's setpoint (1-3 components, the rest 0); a non-finite or absurd one
        (beyond ``max_setpoint_m_s``) is refused and counted, and the vehicle keeps the last good
        one until it goes stale. Plain floats: at 200 vehicles numpy's per-call cost on 3-vectors
        made this a quarter of the bridge's CPU."""
        v = vector3(velocity_world_m_s)
        if all(abs(x) <= self.settings.max_setpoint_m_s for x in v):   # NaN compares False
            self._new_setpoint |= v != self.setpoint_world
            self.setpoint_world, self.setpoint_stamp = v, now
        else:
            self.counters["refused_setpoints"] += 1

    # ------------------------------------------------------------------ input from the vehicle
    def on_message(self, msg, now: float) -> None:
        if msg.get_srcSystem() != self.system_id:
            return
        self.counters["received"] += 1
        kind = msg.get_type()
        t = self.telemetry
        if kind == "HEARTBEAT":
            if msg.get_srcComponent() != mav.MAV_COMP_ID_AUTOPILOT1:
                return
            self.counters["heartbeats"] += 1
            self.last_heartbeat = now
            if not self.alive and self.step not in ("heartbeat", "failed"):
                self._pending = None
                self._begin_rates()  # back after a loss (maybe rebooted): redo the idempotent bring-up
            self.alive = True
            t.armed = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            t.custom_mode, t.system_status = msg.custom_mode, msg.system_status
            if self.step == "heartbeat":
                self._begin_rates()
        elif kind == "LOCAL_POSITION_NED":
            self._local_position(msg.time_boot_ms, msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, now)
        elif kind == "EXTENDED_SYS_STATE":
            t.landed_state = msg.landed_state
        elif kind == "COMMAND_ACK":
            self.counters["acks"] += 1
            self._on_ack(msg.command, msg.result, now)
        elif kind == "HOME_POSITION":
            north, east = global_to_local(msg.latitude * 1e-7, msg.longitude * 1e-7,
                                          self.settings.origin_lat_deg, self.settings.origin_lon_deg)
            self.home_world = np.array([east, north, 0.0])
            if self.step == "home":
                self._advance(now)
        elif kind in IGNORED:
            pass
        else:
            self.counters["unexpected"] += 1

    def on_local_position(self, system: int, component: int, time_boot_ms: int, x: float, y: float, z: float,
                          vx: float, vy: float, vz: float, now: float) -> None:
        """``on_message`` for a LOCAL_POSITION_NED read without pymavlink (bridge/frames.py)."""
        if system != self.system_id:
            return
        self.counters["received"] += 1
        self._local_position(time_boot_ms, x, y, z, vx, vy, vz, now)

    def on_ignored(self, system: int) -> None:
        """``on_message`` for one of the ``IGNORED`` kinds, known only by its id (bridge/frames.py)."""
        if system == self.system_id:
            self.counters["received"] += 1

    def _local_position(self, time_boot_ms, x, y, z, vx, vy, vz, now: float) -> None:
        t, home = self.telemetry, self.home_world
        hx, hy, hz = (0.0, 0.0, 0.0) if home is None else home
        t.position_m = np.array([hx + y, hy + x, hz - z])
        t.velocity_m_s = np.array([vy, vx, -vz])
        t.vehicle_time_s = time_boot_ms / 1000.0
        t.received_at = now

    @property
    def in_offboard(self) -> bool:
        mode = self.telemetry.custom_mode
        return ((mode >> 16) & 0xFF) == PX4_OFFBOARD if self.flavour == "px4" else mode == ARDUPILOT_GUIDED

    @property
    def ready(self) -> bool:
        return self.step == "ready" and self.alive

    # ------------------------------------------------------------------ bring-up
    def _begin_rates(self) -> None:
        hz = self.settings.telemetry_hz
        self._rates_left = [(mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED, hz), (mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0)]
        self.step = "rates"

    def _command(self, command: int, *params: float, now: float) -> None:
        p = tuple(params) + (math.nan,) * (7 - len(params))
        self._pending = (command, p, -math.inf, 0)

    def _on_ack(self, command: int, result: int, now: float) -> None:
        if self._pending is None or command != self._pending[0]:
            return
        if result in (mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_IN_PROGRESS):
            if result == mav.MAV_RESULT_ACCEPTED:
                self._pending = None
                if command == mav.MAV_CMD_REQUEST_MESSAGE:
                    return  # the step advances when HOME_POSITION itself arrives
                if command == mav.MAV_CMD_DO_SET_MODE and self.step == "offboard":
                    self._offboard_accepted_at = now
                self._advance(now)
            return
        if result == mav.MAV_RESULT_TEMPORARILY_REJECTED:
            return  # retried by poll() after retry_s
        origin = mav.enums["MAV_CMD"][command].name if command in mav.enums["MAV_CMD"] else str(command)
        self.error = LinkError(self.system_id, origin, result, "check the vehicle's mode, flavour and pre-arm state")
        self._pending = None
        self.step = "failed"

    def _advance(self, now: float) -> None:
        order = self.STEPS
        if self.step == "rates" and self._rates_left:
            self._rates_left.pop(0)
            if self._rates_left:
                return
        self.step = order[order.index(self.step) + 1]
        if self.step == "guided" and self.flavour != "ardupilot":
            self.step = "arm"
        if self.step == "stream":
            self._stream_started = now

    def _bring_up(self, now: float) -> None:
        s = self.step
        if self._pending is not None:
            return
        if s == "rates":
            mid, hz = self._rates_left[0]
            self._command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1e6 / hz, now=now)
        elif s == "home":
            if self.home_world is not None:
                self._advance(now)
            else:
                self._command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION, now=now)
        elif s == "guided":
            self._command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPILOT_GUIDED, now=now)
        elif s == "arm":
            if self.telemetry.armed and not math.isnan(self.telemetry.position_m[2]):
                self._advance(now)
            else:
                self._command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1, now=now)
        elif s == "takeoff":
            if self.telemetry.position_m[2] > 0.9 * self.settings.takeoff_alt_m:
                self.step = "climb"
            elif self.flavour == "px4":
                self._command(mav.MAV_CMD_NAV_TAKEOFF, now=now)  # altitude from MIS_TAKEOFF_ALT
            else:
                self._command(mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                              self.settings.takeoff_alt_m, now=now)
        elif s == "climb":
            if self.telemetry.position_m[2] > 0.9 * self.settings.takeoff_alt_m:
                self.step = "stream"
                self._stream_started = now
        elif s == "stream":
            if now - self._stream_started >= 0.5:
                self.step = "offboard"
        elif s == "offboard":
            if self.flavour == "ardupilot" or (self.in_offboard and self.last_heartbeat > self._stream_started):
                self.step = "ready"
            else:
                self._command(mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_OFFBOARD, now=now)
        elif (s == "ready" and self.flavour == "px4" and not self.in_offboard and self.telemetry.armed
              and self.last_heartbeat > self._offboard_accepted_at + 0.05):
            # a heartbeat newer than our mode switch says the vehicle left offboard (failsafe after
            # a stream gap): re-enter once the agent streams again
            if self._fresh_setpoint(now):
                self.step = "offboard"

    def _fresh_setpoint(self, now: float) -> bool:
        return self.setpoint_world is not None and now - self.setpoint_stamp <= self.settings.setpoint_timeout_s

    # ------------------------------------------------------------------ output
    def poll(self, now: float) -> list:
        """Messages due now (to be packed with ``self.mav`` and sent to the vehicle)."""
        out = []
        if now >= self._next_gcs_heartbeat:
            out.append(self.mav.heartbeat_encode(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, mav.MAV_STATE_ACTIVE, 3))
            self._next_gcs_heartbeat = now + 1.0
        if self.alive and now - self.last_heartbeat > self.settings.link_timeout_s:
            self.alive = False
            self.counters["link_losses"] += 1
            self.loss_vehicle_times_s.append(round(self.telemetry.vehicle_time_s, 2))  # when, on the vehicle's clock
            self._pending = None
        if not self.alive or self.step == "failed":
            return out
        self._bring_up(now)
        if self._pending is not None:
            command, params, sent_at, tries = self._pending
            if now - sent_at >= self.settings.retry_s:
                if tries >= self.settings.max_retries:
                    self.error = LinkError(self.system_id, mav.enums["MAV_CMD"][command].name, mav.MAV_RESULT_FAILED,
                                           f"no acceptance after {tries} tries")
                    self.step, self._pending = "failed", None
                    return out
                if tries:
                    self.counters["retries"] += 1
                out.append(self.mav.command_long_encode(self.system_id, 1, command, min(tries, 255), *params))
                self._pending = (command, params, now, tries + 1)
        streaming = self.step in ("stream", "offboard", "ready")
        if streaming and (now >= self._next_setpoint or self._new_setpoint):
            v = self.setpoint_world if self._fresh_setpoint(now) else None
            if v is None and (self.step in ("stream", "offboard") or self.setpoint_world is None):
                v = (0.0, 0.0, 0.0)  # hold while entering offboard and until the agent's first setpoint
            if v is not None:
                out.append(VelocitySetpoint(int(now * 1000) & 0xFFFFFFFF, self.system_id, v[1], v[0], -v[2]))
                self.counters["setpoints_sent"] += 1
            period = 1.0 / self.settings.stream_hz
            # the stream keeps its phase, or starts a new one from a forwarded new setpoint
            self._next_setpoint = now + period if self._new_setpoint else max(self._next_setpoint, now - period) + period
            self._new_setpoint = False
        return out

    def next_poll_at(self, now: float) -> float:
        """When ``poll`` next has anything to do, if no message and no setpoint arrive before (either
        makes it due at once, except a LOCAL_POSITION_NED while ready: nothing the steady stream
        decides reads it). ``now`` during bring-up, with a command pending or a new setpoint to
        forward; streaming, the next of the ground-station heartbeat, the link timeout and the
        stream's slot; without a link, its heartbeat. The runner polls only the links that are due:
        at 200 vehicles, 2,200 polls a second instead of 20,000 (bridge/runner.py)."""
        if not self.alive or self.step == "failed":
            return self._next_gcs_heartbeat
        if self.step != "ready" or self._pending is not None or self._new_setpoint:
            return now
        return min(self._next_gcs_heartbeat, self.last_heartbeat + self.settings.link_timeout_s, self._next_setpoint)
