"""The suicidal pedestrian differential game (report section 3.1, eqs. 40-62).

Reduced space: P relative to E in E's velocity-aligned frame (y along E's velocity), c = v_e / R:

    x' = -c y u - v_p sin phi,    y' = c x u - v_e - v_p cos phi,    u in [-1, 1]   (45)-(46)

* usable part cos s > -v_p / v_e of the terminal circle (l sin s, l cos s); BUP s_bar (49)-(50);
* barrier (51)-(52): x = -R + R cos(c tau) + (l + v_p tau) sin(s_bar - c tau),
  y = R sin(c tau) + (l + v_p tau) cos(s_bar - c tau), cut at tau_max, the first root of x = 0
  (53), found by bracketing on a grid and brentq (no fixed initial guess);
* time-optimal capture (58)-(60): with E's u = -1 (P in the right half plane; mirror for the left)
  the induced current makes P's problem a Zermelo problem with phi' = c (57). The members through
  the terminal point with parameter s are the barrier formula with s in place of s_bar (l = 0 gives
  (58)-(59) with phi_f = s). So the time to capture from (x, y) is the first root tau of
      |D(tau)| = l + v_p tau,   D(tau) = (x + R - R cos c tau, y - R sin c tau),
  and P's current heading on that member is phi = atan2(D_x, D_y) (eq. 57 integrated);
* faster pursuer, alpha = v_p / v_e > 1: boundary (61)-(62) is the same curve with l = 0, s_bar = pi.

    >>> g = SpdgParameters(evader_speed=1.0, pursuer_speed=0.6, turn_radius=0.7, capture_radius=0.5)
    >>> round(bup(g), 6)
    2.214297
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.integrate import rk4_step


@dataclass(frozen=True)
class SpdgParameters:
    evader_speed: float = 1.0  # v_e
    pursuer_speed: float = 0.6  # v_p
    turn_radius: float = 0.7  # R, the evader's minimum turning radius
    capture_radius: float = 0.5  # l (0 = point capture)

    def __post_init__(self):
        for name in ("evader_speed", "pursuer_speed", "turn_radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ZenswarmError(f"spdg: {name} must be > 0, got {value}")
        if not (math.isfinite(self.capture_radius) and self.capture_radius >= 0):
            raise ZenswarmError(f"spdg: capture_radius must be >= 0, got {self.capture_radius}")

    @property
    def c(self) -> float:
        return self.evader_speed / self.turn_radius

    @property
    def alpha(self) -> float:
        return self.pursuer_speed / self.evader_speed


REPORT = SpdgParameters(1.0, 0.6, 0.7, 0.5)  # figure 10


def _require_slow_pursuer(g: SpdgParameters) -> None:
    if g.alpha > 1:
        raise ZenswarmError(
            f"spdg: the barrier exists only for v_p <= v_e (speed ratio {g.alpha:.4g} > 1); a faster pursuer "
            "captures from everywhere, see fast_boundary (eq. 61-62)")


def reduced_dynamics(state, phi, u, g: SpdgParameters) -> np.ndarray:
    """(45)-(46), vectorised over states (..., 2)."""
    state = np.asarray(state, dtype=float)
    x, y = state[..., 0], state[..., 1]
    return np.stack([-g.c * y * u - g.pursuer_speed * np.sin(phi),
                     g.c * x * u - g.evader_speed - g.pursuer_speed * np.cos(phi)], axis=-1)


def bup(g: SpdgParameters) -> float:
    """s_bar = arccos(-v_p / v_e) in (pi/2, pi] (eq. 50)."""
    _require_slow_pursuer(g)
    return math.acos(-g.alpha)


def is_usable(s, g: SpdgParameters) -> np.ndarray:
    """Points (l sin s, l cos s) of the terminal circle where P can force penetration (eq. 49)."""
    return np.cos(s) > -g.alpha


def family(s, tau, g: SpdgParameters) -> np.ndarray:
    """Time-optimal members ending at the terminal point of parameter s, at retrograde times tau.

    s = s_bar gives the barrier (51)-(52); l = 0 and s = phi_f gives (58)-(59). Shape tau.shape + (2,).
    """
    tau = np.asarray(tau, dtype=float)
    ct = g.c * tau
    rho = g.capture_radius + g.pursuer_speed * tau
    R = g.turn_radius
    return np.stack([-R + R * np.cos(ct) + rho * np.sin(s - ct), R * np.sin(ct) + rho * np.cos(s - ct)], axis=-1)


def _first_root(f, t_hi: float, n: int = 2000, t_lo: float = 0.0) -> float:
    """First sign change of f on (t_lo, t_hi] located on an n-point grid and refined by brentq."""
    from scipy.optimize import brentq

    grid = np.linspace(t_lo, t_hi, n + 1)[1:]
    values = f(grid)
    sign = np.sign(values)
    change = np.nonzero(sign[1:] * sign[:-1] <= 0)[0]
    if len(change) == 0:
        return math.nan
    k = int(change[0])
    if values[k] == 0.0:
        return float(grid[k])
    return float(brentq(lambda t: float(f(np.array([t]))[0]), grid[k], grid[k + 1], xtol=1e-14, rtol=1e-14))


def tau_max(g: SpdgParameters) -> float:
    """First tau > 0 where the barrier meets the y axis (eq. 53), by bracketing."""
    s_bar = bup(g)
    horizon = 2 * math.pi / g.c + 10 * (g.capture_radius + g.turn_radius) / g.pursuer_speed
    # x(0) = l sin s_bar >= 0 and x'(0) > 0 when s_bar = pi, so start just after 0
    t0 = 1e-9 * horizon
    root = _first_root(lambda t: family(s_bar, t, g)[..., 0], horizon, t_lo=t0)
    if not math.isfinite(root):
        raise ZenswarmError("spdg: the barrier does not reach the y axis (no root of eq. 53)")
    return root


def member_tau_max(s: float, g: SpdgParameters) -> float:
    """Where the member with terminal parameter s (phi_f for point capture) meets the y axis:
    the first tau > 0 of (l + v_p tau) sin(s - c tau) = R - R cos(c tau) (eq. 60; eq. 53 for s_bar);
    nan if it never does within two turns."""
    horizon = 4 * math.pi / g.c
    x0 = float(family(s, 0.0, g)[0])
    t_lo = 1e-9 * horizon if x0 == 0.0 else 0.0
    return _first_root(lambda t: family(s, t, g)[..., 0], horizon, n=4000, t_lo=t_lo)


def znp_family(parameters, g: SpdgParameters, n: int = 100) -> list[np.ndarray]:
    """Time-optimal trajectories (58)-(59) (or their proximity-capture form) for each terminal
    parameter, in retrograde time from capture to where each meets the y axis (eq. 60)."""
    out = []
    for s in np.atleast_1d(parameters):
        tm = member_tau_max(float(s), g)
        out.append(family(float(s), np.linspace(0.0, tm if math.isfinite(tm) else 2 * math.pi / g.c, n), g))
    return out


def barrier(g: SpdgParameters, n: int = 200, both: bool = True) -> np.ndarray:
    """Barrier points (n, 2) from the BUP to the y axis (right branch, u = -1); with ``both`` one
    curve from the left BUP over the y axis to the right BUP (2n - 1 points)."""
    right = family(bup(g), np.linspace(0.0, tau_max(g), n), g)
    if not both:
        return right
    left = right * np.array([-1.0, 1.0])  # left BUP -> y axis
    return np.vstack([left, right[::-1][1:]])


def capture_region_polygon(g: SpdgParameters, n: int = 400) -> np.ndarray:
    """Closed curve around the capture zone and the terminal disk: right barrier (BUP -> y axis),
    left barrier (y axis -> left BUP) and the nonusable arc behind E back to the right BUP."""
    s_bar = bup(g)
    right = family(s_bar, np.linspace(0.0, tau_max(g), n), g)
    left = right[::-1] * np.array([-1.0, 1.0])
    s = np.linspace(2 * math.pi - s_bar, s_bar, n)
    back = g.capture_radius * np.stack([np.sin(s), np.cos(s)], axis=1)
    return np.vstack([right, left[1:], back[1:-1]])


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    from matplotlib.path import Path

    return Path(polygon).contains_points(points.reshape(-1, 2)).reshape(points.shape[:-1])


def time_to_capture(points, g: SpdgParameters, n: int = 400) -> np.ndarray:
    """Time to capture under optimal play (the game's value) for P at ``points`` (..., 2); inf where
    P cannot force capture (outside the barrier), 0 inside the terminal circle. Vectorised."""
    P = np.asarray(points, dtype=float)
    flat = P.reshape(-1, 2).copy()
    flat[:, 0] = np.abs(flat[:, 0])  # the u = +1 family is the mirror image
    out = np.full(len(flat), math.inf)
    inside_circle = np.hypot(flat[:, 0], flat[:, 1]) <= g.capture_radius
    out[inside_circle] = 0.0
    captured = _inside(flat, capture_region_polygon(g)) & ~inside_circle
    if captured.any():
        out[captured] = _first_capture_time(flat[captured], g, n)
    return out.reshape(P.shape[:-1])


def _first_capture_time(pts: np.ndarray, g: SpdgParameters, n: int) -> np.ndarray:
    """First root of |D(tau)| - l - v_p tau (vectorised scan + bisection)."""
    T = tau_max(g) * 1.05 + 1e-9
    taus = np.linspace(0.0, T, n + 1)
    h = _h(pts[:, None, :], taus[None, :], g)
    first = np.argmax(h <= 0, axis=1)
    lo, hi = taus[np.maximum(first - 1, 0)], taus[first]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        neg = _h(pts, mid, g) <= 0
        hi = np.where(neg, mid, hi)
        lo = np.where(neg, lo, mid)
    return 0.5 * (lo + hi)


def _h(pts, tau, g: SpdgParameters):
    ct = g.c * tau
    R = g.turn_radius
    dx = pts[..., 0] + R - R * np.cos(ct)
    dy = pts[..., 1] - R * np.sin(ct)
    return np.hypot(dx, dy) - g.capture_radius - g.pursuer_speed * tau


def classify(point, g: SpdgParameters) -> tuple[str, float]:
    """("capture", time) or ("escape", inf) for P at ``point`` in the reduced space."""
    _require_slow_pursuer(g)
    T = float(time_to_capture(np.asarray(point, dtype=float), g))
    return ("capture", T) if math.isfinite(T) else ("escape", math.inf)


def pursuer_heading(point, g: SpdgParameters) -> float:
    """P's optimal heading phi (reduced frame) at ``point``: on the time-optimal member through it
    inside the capture zone; outside, the member of closest approach (the game of degree's choice)."""
    x, y = float(point[0]), float(point[1])
    sign = 1.0 if x >= 0 else -1.0
    q = np.array([abs(x), y])
    T = 2 * math.pi / g.c
    taus = np.linspace(0.0, T, 801)
    h = _h(q[None, :], taus, g)
    hit = np.nonzero(h <= 0)[0]
    tau = float(taus[hit[0]]) if len(hit) else float(taus[np.argmin(h)])
    ct = g.c * tau
    dx, dy = q[0] + g.turn_radius * (1 - math.cos(ct)), q[1] - g.turn_radius * math.sin(ct)
    return sign * math.atan2(dx, dy)


def evader_control(point, g: SpdgParameters) -> float:
    """E turns away (u = -sign x) until a straight dash is safe, then dashes (u = 0).

    A dash is safe when min over t >= 0 of |(x, y - v_e t)| - v_p t exceeds l (closed form)."""
    x, y = float(point[0]), float(point[1])
    return 0.0 if dash_is_safe(x, y, g) else (-1.0 if x >= 0 else 1.0)


def dash_is_safe(x: float, y: float, g: SpdgParameters) -> bool:
    ve, vp = g.evader_speed, g.pursuer_speed
    if vp > ve:
        return False
    if vp == ve:  # the miss decreases for ever towards -y
        return -y > g.capture_radius and math.hypot(x, y) > g.capture_radius
    z = vp * abs(x) / math.sqrt(ve * ve - vp * vp)
    t = (y + z) / ve
    miss = math.hypot(x, y) if t <= 0 else math.hypot(x, z) - vp * t
    return miss > g.capture_radius


@dataclass(frozen=True)
class SpdgRun:
    outcome: str  # "capture" or "escape"
    time: float
    states: np.ndarray  # (k, 2)
    min_distance: float


def simulate(point, g: SpdgParameters, dt: float = 2e-3, t_max: float = 20.0) -> SpdgRun:
    """Closed loop of both players' strategies (RK4 on (45)-(46), controls held over a step).

    Point capture (l = 0) is detected within two steps' worth of closing distance."""
    s = np.asarray(point, dtype=float).copy()
    states, t, dmin = [s.copy()], 0.0, float(np.hypot(*s))
    radius = max(g.capture_radius, 2 * dt * (g.evader_speed + g.pursuer_speed))
    while t < t_max:
        r = float(np.hypot(*s))
        dmin = min(dmin, r)
        if r <= radius:
            return SpdgRun("capture", t, np.array(states), dmin)
        if s[1] < -(g.capture_radius + 1e-9) and dash_is_safe(s[0], s[1], g) and s[1] < -2 * r / 3:
            return SpdgRun("escape", math.inf, np.array(states), dmin)
        u, phi = evader_control(s, g), pursuer_heading(s, g)
        s = rk4_step(lambda z: reduced_dynamics(z, phi, u, g), s, dt)
        t += dt
        states.append(s.copy())
    return SpdgRun("escape", math.inf, np.array(states), dmin)


def fast_boundary(alpha: float, theta_max: float | None = None, n: int = 200) -> tuple[np.ndarray, float]:
    """Boundary B of eq. 61-62 in units of R: right branch theta in [0, theta_max] and its mirror.

    theta_max defaults to the first theta > 0 where the branch meets the y axis (x = 0)."""
    if not (math.isfinite(alpha) and alpha >= 1):
        raise ZenswarmError(f"fast-boundary: needs a speed ratio alpha = v_p/v_e >= 1, got {alpha}")
    if theta_max is None:
        theta_max = _first_root(lambda th: np.cos(th) + alpha * th * np.sin(th) - 1, 4 * math.pi, t_lo=1e-9)
    elif not (math.isfinite(theta_max) and theta_max > 0):
        raise ZenswarmError(f"fast-boundary: theta must be > 0, got {theta_max}")
    th = np.linspace(0.0, theta_max, n)
    right = np.stack([np.cos(th) + alpha * th * np.sin(th) - 1, np.sin(th) - alpha * th * np.cos(th)], axis=1)
    left = right * np.array([-1.0, 1.0])
    return np.vstack([left, right[::-1][1:]]), float(theta_max)


# -- inertial-frame helpers for live agents ------------------------------------------------------------
def reduced_state(evader, evader_heading: float, pursuer) -> np.ndarray:
    """P relative to E in E's frame: y along E's velocity, x to her right (the frame of (45)-(46))."""
    d = np.asarray(pursuer, dtype=float) - np.asarray(evader, dtype=float)
    c, s = math.cos(evader_heading), math.sin(evader_heading)
    return np.array([s * d[0] - c * d[1], c * d[0] + s * d[1]])


def evader_turn_rate(evader, evader_heading: float, pursuer, g: SpdgParameters) -> float:
    """E's optimal turn rate phi_e' = -(v_e / R) u (eq. 44) for the current inertial positions."""
    return -g.c * evader_control(reduced_state(evader, evader_heading, pursuer), g)


def pursuer_inertial_heading(evader, evader_heading: float, pursuer, g: SpdgParameters) -> float:
    """P's optimal inertial heading phi_p = pi + phi_e - phi (phi = pi - phi_p + phi_e, section 3.1)."""
    phi = pursuer_heading(reduced_state(evader, evader_heading, pursuer), g)
    return math.atan2(math.sin(math.pi + evader_heading - phi), math.cos(math.pi + evader_heading - phi))
