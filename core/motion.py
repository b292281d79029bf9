"""Motions of a density component's mean, and weight ramps (used by ``core/density.py``).

Each motion gives ``position(t)`` and, through ``mean_velocity(motion, t)``, the exact dmu/dt that
d(phi)/dt needs. Fields are stored as float tuples (array inputs compare and hash like tuples).

    >>> Orbit((0.5, 0.5), 0.25, 1.0).position(0.0).tolist()
    [0.75, 0.5]
    >>> Keyframes((0.0, 2.0), ((0.0, 0.0), (1.0, 0.0))).velocity(1.0).tolist()
    [0.5, 0.0]
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from zenswarm.core.errors import ZenswarmError

__all__ = ["Static", "ConstantVelocity", "Orbit", "Keyframes", "WeightRamp", "Motion", "mean_velocity", "check_finite",
           "check_vec2", "check_table"]


def check_finite(value: Any, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ZenswarmError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise ZenswarmError(f"{name} must be finite, got {value!r}")
    return x


def check_vec2(value: Any, name: str) -> tuple[float, float]:
    # a list, tuple or array only: a table {0: x, 1: y} or {"a": x, "b": y} also has a length of 2
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 2:
        raise ZenswarmError(f"{name} must be two numbers [x, y], got {value!r}")
    return (check_finite(value[0], f"{name}[0]"), check_finite(value[1], f"{name}[1]"))


def check_table(value: Any, name: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> Mapping:
    if not isinstance(value, Mapping):
        raise ZenswarmError(f"{name} must be a table, got {value!r}")
    unknown = sorted(set(value) - set(allowed))
    if unknown:
        raise ZenswarmError(f"{name}: unknown key '{unknown[0]}' (expected: {', '.join(allowed)})")
    missing = [k for k in required if k not in value]
    if missing:
        raise ZenswarmError(f"{name}.{missing[0]} is required")
    return value


def _fix(obj, **fields):
    """Store validated float tuples on a frozen dataclass (array inputs compare and hash like tuples)."""
    for name, value in fields.items():
        object.__setattr__(obj, name, value)


@dataclass(frozen=True)
class Static:
    mean: tuple[float, float]

    def __post_init__(self):
        _fix(self, mean=check_vec2(self.mean, "static.mean"))

    def position(self, t: float) -> np.ndarray:
        return np.array(self.mean, dtype=float)

    def velocity(self, t: float) -> np.ndarray:
        return np.zeros(2)

    def to_dict(self) -> dict:
        return {"mean": list(self.mean)}


@dataclass(frozen=True)
class ConstantVelocity:
    mean: tuple[float, float]          # position at time t0
    velocity: tuple[float, float]
    t0: float = 0.0

    def __post_init__(self):
        _fix(self, mean=check_vec2(self.mean, "velocity motion mean"), velocity=check_vec2(self.velocity, "velocity"),
             t0=check_finite(self.t0, "t0"))

    def position(self, t: float) -> np.ndarray:
        return np.array(self.mean) + (float(t) - self.t0) * np.array(self.velocity)

    def to_dict(self) -> dict:
        out = {"mean": list(self.mean), "velocity": list(self.velocity)}
        if self.t0:
            out["t0"] = self.t0
        return out


@dataclass(frozen=True)
class Orbit:
    center: tuple[float, float]
    radius: float
    omega: float                       # rad/s, positive counter-clockwise
    phase: float = 0.0                 # angle at t = 0

    def __post_init__(self):
        _fix(self, center=check_vec2(self.center, "orbit.center"), radius=check_finite(self.radius, "orbit.radius"),
             omega=check_finite(self.omega, "orbit.omega"), phase=check_finite(self.phase, "orbit.phase"))
        if self.radius < 0:
            raise ZenswarmError(f"orbit.radius must be >= 0, got {self.radius}")

    def position(self, t: float) -> np.ndarray:
        a = self.omega * float(t) + self.phase
        return np.array(self.center) + self.radius * np.array([math.cos(a), math.sin(a)])

    def velocity(self, t: float) -> np.ndarray:
        a = self.omega * float(t) + self.phase
        return self.radius * self.omega * np.array([-math.sin(a), math.cos(a)])

    def to_dict(self) -> dict:
        return {"orbit": {"center": list(self.center), "radius": self.radius, "omega": self.omega,
                          "phase": self.phase}}


@dataclass(frozen=True)
class Keyframes:
    times: tuple[float, ...]           # strictly increasing
    points: tuple[tuple[float, float], ...]

    def __post_init__(self):
        times = tuple(check_finite(x, f"keyframes.times[{i}]") for i, x in enumerate(self.times))
        points = tuple(check_vec2(p, f"keyframes.points[{i}]") for i, p in enumerate(self.points))
        if not times or len(times) != len(points):
            raise ZenswarmError(f"keyframes: need as many times as points (at least one), "
                                f"got {len(times)} and {len(points)}")
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ZenswarmError(f"keyframes.times must be strictly increasing, got {list(times)}")
        _fix(self, times=times, points=points)

    def _segment(self, t: float) -> int:
        """Index k of the segment [times[k], times[k+1]) holding t, or -1 / len-1 outside."""
        return int(np.searchsorted(self.times, float(t), side="right")) - 1

    def position(self, t: float) -> np.ndarray:
        x = np.interp(float(t), self.times, [p[0] for p in self.points])
        y = np.interp(float(t), self.times, [p[1] for p in self.points])
        return np.array([x, y])

    def velocity(self, t: float) -> np.ndarray:
        k = self._segment(t)
        if k < 0 or k >= len(self.times) - 1:
            return np.zeros(2)
        dt = self.times[k + 1] - self.times[k]
        return (np.array(self.points[k + 1]) - np.array(self.points[k])) / dt

    def to_dict(self) -> dict:
        return {"keyframes": {"times": list(self.times), "points": [list(p) for p in self.points]}}


Motion = Static | ConstantVelocity | Orbit | Keyframes


def mean_velocity(motion: Motion, t: float) -> np.ndarray:
    """dmu/dt of any motion (ConstantVelocity keeps its declared field name ``velocity``)."""
    if isinstance(motion, ConstantVelocity):
        return np.array(motion.velocity, dtype=float)
    return motion.velocity(t)


@dataclass(frozen=True)
class WeightRamp:
    """Weight moves linearly from the component's ``weight`` at ``t0`` to ``to`` at ``t1``."""

    t0: float
    t1: float
    to: float

    def __post_init__(self):
        _fix(self, t0=check_finite(self.t0, "weight_ramp.t0"), t1=check_finite(self.t1, "weight_ramp.t1"),
             to=check_finite(self.to, "weight_ramp.to"))
        if self.t1 <= self.t0:
            raise ZenswarmError(f"weight_ramp.t1 must be > t0, got {self.t1} <= {self.t0}")
        if self.to < 0:
            raise ZenswarmError(f"weight_ramp.to must be >= 0, got {self.to}")

    def to_dict(self) -> dict:
        return {"t0": self.t0, "t1": self.t1, "to": self.to}
