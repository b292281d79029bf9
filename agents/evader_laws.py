"""The evader's strategies, per tick (pure): what ground velocity the target is commanded.

The simulated world integrates the target from this command (simworld/target.py); the evader
agent only chooses it. Strategies (``evader.strategy``):

- ``straight``: v_T from the chase start (the report's section-3.4 case, v_T = [-0.4, -0.5]);
- ``relay-suboptimal``: the report's suboptimal relay evasion (section 3.2,
  games.relay_evasion.suboptimal_heading) against the active pursuer, the others as guards;
- ``spdg``: the suicidal pedestrian's optimal turn (section 3.1, eq. 44, games.spdg) against the
  active pursuer (the nearest one while nobody holds the role): a car of speed v_e and minimum
  turning radius R that turns at -(v_e / R) u with u = -sign x (P on her right: turn left, away)
  until a straight dash is safe, then dashes. v_p is the pursuers' airspeed (the wind is not
  part of the SPDG: the law treats the pursuer as a simple-motion player), l the capture radius.
- ``circuit``: laps, counter-clockwise at ``evader.speed_m_s``, the circle about the origin
  through ``evader.start``, whoever chases: a target faster than the pursuers lapping a ring of
  them hands the role from pursuer to pursuer all the way round (benchmarks/mavlink_pursuit.py
  uses it for the many timed hand-overs its latency figures rest on).
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.core.errors import ZenswarmError


def straight_line(start, velocity, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """Target position and velocity at chase time tau (held at ``start`` before tau = 0)."""
    v = np.asarray(velocity, dtype=float)
    return np.asarray(start, dtype=float) + v * max(tau, 0.0), (v if tau >= 0 else np.zeros(2))


def relay_suboptimal_velocity(evader_xy, active_xy, guards_xy, pursuer_speed: float, evader_speed: float):
    """The report's suboptimal relay evasion (section 3.2, games.relay_evasion): run along the line
    of sight away from the active pursuer, sliding along the guards' Voronoi boundaries."""
    from zenswarm.games.relay_evasion import suboptimal_heading

    heading = suboptimal_heading(evader_xy, active_xy, guards_xy, pursuer_speed, evader_speed)
    return evader_speed * np.asarray(heading, dtype=float)


def circuit_velocity(xy, radius: float, speed: float) -> np.ndarray:
    """Ground velocity of the ``circuit`` target: along the circle of ``radius`` about the origin
    (counter-clockwise), steered back onto it at 1 rad per metre off, at ``speed``.

        >>> circuit_velocity([2.0, 0.0], 2.0, 3.0).round(6).tolist()
        [0.0, 3.0]
        >>> v = circuit_velocity([3.0, 0.0], 2.0, 1.0); bool(v[0] < 0 < v[1])   # outside: turns in
        True
    """
    xy = np.asarray(xy, dtype=float)
    r = float(np.hypot(*xy))
    if r == 0.0:
        return np.array([speed, 0.0])
    out = xy / r
    d = np.array([-out[1], out[0]]) + math.atan(radius - r) * out
    return speed * d / float(np.hypot(*d))


class SpdgTurn:
    """The suicidal pedestrian's optimal play (eq. 44) as a per-tick law with its heading as state.

    ``velocity(xy, pursuer_xy, dt)`` returns the ground velocity to hold over the next ``dt``: the
    turn rate of games.spdg.evader_turn_rate at the current state, applied at the midpoint of the
    step (exact for a constant turn over the step), then the heading advanced by rate * dt.

        >>> from zenswarm.games.spdg import SpdgParameters
        >>> law = SpdgTurn(SpdgParameters(1.0, 0.6, 0.7, 0.5), heading=math.pi / 2)  # running north
        >>> v = law.velocity([0.0, 0.0], [0.4, 0.3], dt=0.1)   # P ahead on her right: turn left
        >>> bool(v[0] < 0) and round(float(np.hypot(*v)), 6)
        1.0
    """

    def __init__(self, g, heading: float):
        self.g = g
        self.heading = float(heading)

    def velocity(self, xy, pursuer_xy, dt: float) -> np.ndarray:
        from zenswarm.games.spdg import evader_turn_rate

        rate = evader_turn_rate(np.asarray(xy, dtype=float), self.heading, np.asarray(pursuer_xy, dtype=float), self.g)
        mid = self.heading + 0.5 * rate * dt
        self.heading = math.remainder(self.heading + rate * dt, 2 * math.pi)
        return self.g.evader_speed * np.array([math.cos(mid), math.sin(mid)])


def spdg_parameters(evader_spec, pursuit_spec):
    """games.spdg parameters of a scenario: v_e = evader.speed_m_s, v_p = pursuit.airspeed_m_s,
    R = evader.turn_radius_m, l = pursuit.capture_radius_m."""
    from zenswarm.games.spdg import SpdgParameters

    return SpdgParameters(evader_spec.speed_m_s, pursuit_spec.airspeed_m_s, evader_spec.turn_radius_m,
                          pursuit_spec.capture_radius_m)


def initial_heading(evader_spec) -> float:
    """The reacting target's heading at the start: along ``evader.velocity`` (east if it is zero)."""
    vx, vy = evader_spec.velocity
    return math.atan2(vy, vx) if (vx or vy) else 0.0


def strategy_function(evader_spec, pursuit_spec=None):
    """None for the closed-form straight line; else a per-tick law
    ``law(evader_xy, active_xy, guards_xy (k, 2), dt) -> velocity (2,)``."""
    s = evader_spec.strategy
    if s == "straight":
        return None
    if pursuit_spec is None:
        raise ZenswarmError(f"evader.strategy = {s!r} needs the [pursuit] table (pursuer speed)")
    vp, ve = pursuit_spec.airspeed_m_s, evader_spec.speed_m_s
    if s == "relay-suboptimal":
        return lambda xy, active, guards, dt: relay_suboptimal_velocity(xy, active, guards, vp, ve)
    if s == "spdg":
        turn = SpdgTurn(spdg_parameters(evader_spec, pursuit_spec), initial_heading(evader_spec))
        return lambda xy, active, guards, dt: turn.velocity(xy, active, dt)
    if s == "circuit":
        radius = math.hypot(*evader_spec.start)
        return lambda xy, active, guards, dt: circuit_velocity(xy, radius, ve)
    raise ZenswarmError(f"evader.strategy = {s!r} is unknown (use 'straight', 'relay-suboptimal', 'spdg' or 'circuit')")


def opponent(active: dict, positions: dict, target_xy) -> int | None:
    """Whom a reacting target plays against: the active pursuer (the lowest id if the claims
    briefly show two), else the nearest pursuer heard; None before any is heard."""
    holders = [i for i, a in active.items() if a and i in positions]
    if holders:
        return min(holders)
    if not positions:
        return None
    xy = np.asarray(target_xy, dtype=float)
    return min(positions, key=lambda i: (float(np.hypot(*(np.asarray(positions[i]) - xy))), i))
