"""The UAV pursuit tables of the scenario schema: [wind], [uav], [pursuit], [evader].

Imported by core/scenario.py (one field per table on ``Scenario``). Pursuers are the scenario's
[agents] (their ``positions`` are the initial positions, the world frame x east, y north).

Times: ``pursuit.start_s`` is the simulation time (the simulated vehicles' boot clock) at which the
chase begins at the earliest; the vehicles take off before it, and the referee (the evader agent)
starts the chase at t0 once every vehicle and pursuer is up, and announces t0. The wind runs on the
chase clock, w(max(t - t0, 0)), in the simulated world and the agents alike, so the report's
w(t) = [-0.2 - 0.2 cos t, 0.3] has its t = 0 at the chase start however late the machine makes it.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import msgspec

from zenswarm.core.errors import ZenswarmError

_STRUCT = dict(forbid_unknown_fields=True, frozen=True)


class UavSpec(msgspec.Struct, **_STRUCT):
    """[uav] simulated airframes and their MAVLink links."""
    flavour: Literal["px4", "ardupilot"] = "px4"
    airspeed_max_m_s: float = 1.0
    accel_max_m_s2: float = 3.0
    tau_s: float = 0.3
    climb_max_m_s: float = 1.0
    takeoff_alt_m: float = 2.5
    failsafe: Literal["hold", "land"] = "hold"
    # vehicle i: sends to 14540 + offset + i, listens on 14580 + offset + i; its ground-station link
    # binds 18570 + offset + i and sends to gcs_port (PX4 SITL's layout)
    port_offset: int = 0
    gcs_port: int = 14550  # every vehicle also sends to this ground-station port (PX4 SITL), 0 = no ground-station link
    listen_base: int | None = None  # override (needed beyond 40 vehicles)
    origin_lat_deg: float = 47.397742
    origin_lon_deg: float = 8.545594
    origin_alt_m: float = 488.0
    stream_hz: float = 10.0  # bridge -> vehicle setpoint rate
    telemetry_hz: float = 20.0  # vehicle -> bridge LOCAL_POSITION_NED rate


class PursuitSpec(msgspec.Struct, **_STRUCT):
    """[pursuit] the Zermelo relay pursuit (report section 3.4)."""
    airspeed_m_s: float = 1.0  # u-bar of eq. 116, the pursuers' commanded airspeed
    capture_radius_m: float = 0.25
    start_s: float = 12.0
    max_duration_s: float = 30.0
    round_hz: float = 10.0  # claim exchange and law update rate
    claim_timeout_s: float = 0.5
    abs_margin_s: float = 0.05
    rel_margin: float = 0.02
    slow_claim_hz: float = 1.0  # claim rate far from contention (agents/relay.py rule 6; 0 = every round)
    contend_abs_s: float = 1.0  # contention band: within max(abs, rel * T_best) of the best published time
    contend_rel: float = 0.1
    single_pursuer: int | None = None  # baseline: only this pursuer chases
    inactive: Literal["hold"] = "hold"


class EvaderSpec(msgspec.Struct, **_STRUCT):
    """[evader] the target."""
    strategy: Literal["straight", "relay-suboptimal", "spdg", "circuit"] = "straight"  # agents/evader_laws.py
    start: list[float] = msgspec.field(default_factory=lambda: [4.0, 4.0])
    velocity: list[float] = msgspec.field(default_factory=lambda: [-0.4, -0.5])  # straight line
    speed_m_s: float = 0.64  # reacting strategies (|[-0.4, -0.5]|)
    turn_radius_m: float = 0.7  # spdg: the target's minimum turning radius R (report figure 10)
    rate_hz: float = 20.0  # command rate, and the rate simworld publishes the target's state
    sensor_noise_m: float = 0.0  # std dev of the simulated target sensor's position noise (per axis)
    sensor_seed: int = 0


def check_uav_tables(wind: dict[str, Any], uav: UavSpec, pursuit: PursuitSpec, evader: EvaderSpec) -> None:
    from zenswarm.core.wind import wind_from_dict

    try:
        wind_from_dict(wind)
    except ZenswarmError as exc:
        raise ZenswarmError(f"[wind] {exc}") from None
    for name in ("airspeed_max_m_s", "accel_max_m_s2", "tau_s", "climb_max_m_s", "takeoff_alt_m", "stream_hz",
                 "telemetry_hz"):
        if not getattr(uav, name) > 0:
            raise ZenswarmError(f"uav.{name} must be > 0, got {getattr(uav, name)}")
    if not 0 <= uav.gcs_port <= 65535:
        raise ZenswarmError(f"uav.gcs_port must be a UDP port (0 = no ground-station link), got {uav.gcs_port}")
    if uav.stream_hz < 10:
        raise ZenswarmError(f"uav.stream_hz must be >= 10 (offboard needs > 2 Hz with margin), got {uav.stream_hz}")
    for name in ("airspeed_m_s", "capture_radius_m", "max_duration_s", "round_hz", "claim_timeout_s"):
        if not getattr(pursuit, name) > 0:
            raise ZenswarmError(f"pursuit.{name} must be > 0, got {getattr(pursuit, name)}")
    for name in ("slow_claim_hz", "contend_abs_s", "contend_rel"):
        if not (math.isfinite(getattr(pursuit, name)) and getattr(pursuit, name) >= 0):
            raise ZenswarmError(f"pursuit.{name} must be >= 0, got {getattr(pursuit, name)}")
    if 0 < pursuit.slow_claim_hz and pursuit.slow_claim_hz > pursuit.round_hz:
        raise ZenswarmError(f"pursuit.slow_claim_hz = {pursuit.slow_claim_hz} exceeds pursuit.round_hz = "
                            f"{pursuit.round_hz}")
    if pursuit.airspeed_m_s > uav.airspeed_max_m_s:
        raise ZenswarmError(f"pursuit.airspeed_m_s = {pursuit.airspeed_m_s} exceeds uav.airspeed_max_m_s = "
                            f"{uav.airspeed_max_m_s}")
    if len(evader.start) != 2 or len(evader.velocity) != 2:
        raise ZenswarmError("evader.start and evader.velocity must be [x, y]")
    if not (math.isfinite(evader.sensor_noise_m) and evader.sensor_noise_m >= 0):
        raise ZenswarmError(f"evader.sensor_noise_m must be >= 0, got {evader.sensor_noise_m}")
    for name in ("speed_m_s", "turn_radius_m", "rate_hz"):
        value = getattr(evader, name)
        if not (math.isfinite(value) and value > 0):
            raise ZenswarmError(f"evader.{name} must be > 0, got {value}")
