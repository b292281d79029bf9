"""Wire language of the UAV pursuit: key expressions and typed messages (mavlink area).

Written to move into ``core/wire.py`` (the runtime area's module) once it exists: the same shape
(key functions, msgspec structs with a schema version ``v`` and a sender wall-clock ``stamp_s``,
decode-with-validation that returns None and counts). Units are in the field names; vectors are
in the world frame (x east, y north, z up).

    >>> keys.vehicle_state("demo", 3)
    'zenswarm/demo/uav/3/state'
    >>> keys.vehicle_setpoint("demo", "*")
    'zenswarm/demo/uav/*/setpoint'
    >>> msg = VehicleSetpoint(id=3, velocity_m_s=(0.5, 0.0, 0.0), stamp_s=1.0)
    >>> decode(VehicleSetpoint, encode(msg)) == msg
    True
    >>> decode(VehicleSetpoint, b"not json") is None, DECODE_ERRORS["VehicleSetpoint"]
    (True, 1)
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from typing import TypeVar

import msgspec

log = logging.getLogger(__name__)

SCHEMA_VERSION = 1
DECODE_ERRORS: Counter = Counter()
T = TypeVar("T")


class keys:
    """Key expressions (one function each; ``id`` may be ``"*"`` for a subscription)."""

    @staticmethod
    def vehicle_state(swarm: str, id) -> str:
        return f"zenswarm/{swarm}/uav/{id}/state"

    @staticmethod
    def vehicle_setpoint(swarm: str, id) -> str:
        return f"zenswarm/{swarm}/uav/{id}/setpoint"

    @staticmethod
    def vehicle_alive(swarm: str, id) -> str:
        return f"zenswarm/{swarm}/alive/uav/{id}"

    @staticmethod
    def pursuer_claim(swarm: str, id) -> str:
        return f"zenswarm/{swarm}/pursuit/claim/{id}"

    @staticmethod
    def pursuer_alive(swarm: str, id) -> str:
        return f"zenswarm/{swarm}/alive/pursuer/{id}"

    @staticmethod
    def target_state(swarm: str) -> str:
        return f"zenswarm/{swarm}/target/state"

    @staticmethod
    def pursuit_event(swarm: str) -> str:
        return f"zenswarm/{swarm}/pursuit/event"


class _Msg(msgspec.Struct, frozen=True, kw_only=True):
    v: int = SCHEMA_VERSION
    stamp_s: float = 0.0  # sender's wall clock (time.time()), for ages and latencies


class VehicleState(_Msg, frozen=True, kw_only=True):
    """Published by the bridge from each vehicle's telemetry."""
    id: int
    sim_time_s: float  # the vehicle's clock (simulated vehicles: the simulation clock)
    position_m: tuple[float, float, float]
    velocity_m_s: tuple[float, float, float]
    armed: bool
    mode: int  # MAVLink custom_mode as the autopilot reports it
    ready: bool  # airborne and accepting velocity setpoints (offboard / guided)
    link_ok: bool = True


class VehicleSetpoint(_Msg, frozen=True, kw_only=True):
    """Published by an agent for its vehicle: a ground-velocity setpoint."""
    id: int
    velocity_m_s: tuple[float, float, float]


class PursuerClaim(_Msg, frozen=True, kw_only=True):
    """One pursuer's round of the relay assignment (agents/relay.py)."""
    id: int
    sim_time_s: float
    time_to_target_s: float | None  # Zermelo time (eq. 118); None if the target is unreachable
    active: bool


class TargetState(_Msg, frozen=True, kw_only=True):
    """The target (evader) truth, published like a motion-capture fix."""
    sim_time_s: float
    position_m: tuple[float, float]
    velocity_m_s: tuple[float, float]
    moving: bool
    captured: bool = False


class PursuitEvent(_Msg, frozen=True, kw_only=True):
    kind: str  # "start" | "capture" | "timeout"
    sim_time_s: float
    pursuer: int | None = None


_ENCODER = msgspec.json.Encoder()


def encode(msg) -> bytes:
    return _ENCODER.encode(msg)


def decode(kind: type[T], payload: bytes) -> T | None:
    """Typed message or None (counted in DECODE_ERRORS, logged at debug) for anything malformed."""
    try:
        msg = msgspec.json.decode(payload, type=kind)
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        DECODE_ERRORS[kind.__name__] += 1
        log.debug("dropped malformed %s: %s", kind.__name__, exc)
        return None
    if msg.v != SCHEMA_VERSION:
        DECODE_ERRORS[kind.__name__] += 1
        return None
    for name in ("position_m", "velocity_m_s"):
        value = getattr(msg, name, None)
        if value is not None and not all(math.isfinite(x) for x in value):
            DECODE_ERRORS[kind.__name__] += 1
            return None
    return msg
