"""Relay (sequential) pursuit of a moving target in a uniform wind w(t) (report section 3.4).

At every step the active pursuer is the one whose Zermelo-Voronoi cell holds the target's current
position ("Dynamic Assignment of Active Pursuer", steps a-c); it flies the Zermelo law towards
that position (eq. 118-120: a stroboscopic view, the target's velocity is unknown to the
pursuers); the others are idle: ``idle="drift"`` (zero air velocity, carried by the wind, the
default) or ``idle="hold"`` (they cancel the wind and keep their ground position). The diagram is
updated by Algorithm 1 (``zvd.update_zvd``) or rebuilt, and capture is the first time the
distance to the active pursuer falls to ``capture_radius`` (checked inside each step, along the
straight relative motion of the step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.zermelo import displacement, pursuit_command
from zenswarm.games.zvd import active_pursuer, build_zvd, update_zvd

IDLE_MODES = ("drift", "hold")


@dataclass(frozen=True)
class RelaySettings:
    dt: float = 0.01
    t_max: float = 30.0
    capture_radius: float = 0.01
    idle: str = "drift"
    incremental: bool = True  # Algorithm 1 (True) or a from-scratch diagram every step

    def __post_init__(self):
        if self.idle not in IDLE_MODES:
            raise ZenswarmError(f"relay: unknown idle mode {self.idle!r} (expected one of: {', '.join(IDLE_MODES)})")
        if not (self.dt > 0 and self.t_max > 0):
            raise ZenswarmError(f"relay: dt and t_max must be positive, got dt={self.dt}, t_max={self.t_max}")
        if not self.capture_radius > 0:
            raise ZenswarmError(f"relay: capture_radius must be > 0, got {self.capture_radius}")


@dataclass(frozen=True)
class RelayResult:
    times: np.ndarray  # (k,)
    target: np.ndarray  # (k, 2)
    pursuers: np.ndarray  # (k, n, 2)
    active: np.ndarray  # (k,) active pursuer at each time
    active_sequence: list[int]
    switch_times: list[float]
    capture_time: float  # math.inf when not captured by t_max
    capturer: int | None
    removed_points: int = 0  # how often Algorithm 1 had to delete and re-insert a generator
    flips: int = 0
    extra: dict = field(default_factory=dict)


def simulate_relay(pursuers, target, target_velocity, wind, airspeed: float,
                   settings: RelaySettings = RelaySettings(), t0: float = 0.0,
                   single: int | None = None) -> RelayResult:
    """Simulate the relay; ``single=i`` lets pursuer i chase alone (the report's comparison)."""
    P = np.array(pursuers, dtype=float)
    X = np.array(target, dtype=float)
    vt = np.asarray(target_velocity, dtype=float)
    n, v, dt = len(P), float(airspeed), settings.dt
    if single is not None and not 0 <= single < n:
        raise ZenswarmError(f"relay: single pursuer index {single} out of range 0..{n - 1}")
    zvd = build_zvd(P, wind, t0, v) if single is None else None
    times, targets, positions, actives = [t0], [X.copy()], [P.copy()], []
    a = single if single is not None else zvd.locate(X)
    sequence, switches = [a], []
    removed = flips = 0
    t, capture, capturer = t0, math.inf, None
    steps = int(math.ceil(settings.t_max / dt))
    for step in range(steps):
        if single is None:
            b = zvd.locate(X, hint=a)
            if b != a:
                a = b
                sequence.append(a)
                switches.append(t)
        actives.append(a)
        u = pursuit_command(P[a], X, wind, t, v)
        W = displacement(wind, t, dt)
        rel0 = X - P[a]
        rel_rate = vt * dt - u * dt - W  # change of X - P_a over the step
        s = 0.0 if not rel_rate.any() else float(np.clip(-(rel0 @ rel_rate) / (rel_rate @ rel_rate), 0.0, 1.0))
        if np.linalg.norm(rel0 + s * rel_rate) <= settings.capture_radius:
            # first s with |rel0 + s rate| = radius (the distance decreases up to s)
            A, B, C = rel_rate @ rel_rate, 2 * rel0 @ rel_rate, rel0 @ rel0 - settings.capture_radius**2
            disc = max(B * B - 4 * A * C, 0.0)
            s_hit = 0.0 if C <= 0 else float((-B - math.sqrt(disc)) / (2 * A))
            capture, capturer = t + s_hit * dt, a
            break
        if settings.idle == "drift":
            P = P + W
        P[a] = P[a] + u * dt + (W if settings.idle == "hold" else 0.0)
        X = X + vt * dt
        t = t0 + (step + 1) * dt  # no accumulated rounding in reported times
        if single is None:
            if settings.incremental:
                zvd, stats = update_zvd(zvd, P, t, order=[a])
                removed += len(stats["removed"])
                flips += stats["flips"]
            else:
                zvd = build_zvd(P, wind, t, v)
        times.append(t)
        targets.append(X.copy())
        positions.append(P.copy())
    actives.append(a)
    return RelayResult(np.array(times), np.array(targets), np.array(positions), np.array(actives[:len(times)]),
                       sequence, switches, capture, capturer, removed, flips)


def check_assignment(result: RelayResult, wind, airspeed: float) -> bool:
    """Every recorded active pursuer equals the direct argmin of the Zermelo times (a self-check)."""
    return all(active_pursuer(P, X, wind, t, airspeed) == a
               for t, X, P, a in zip(result.times, result.target, result.pursuers, result.active))
