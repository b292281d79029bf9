"""Zermelo navigation in a general wind w(x, t) (affine, vortex): eq. 54-56 and shooting.

Zermelo's navigation formula (eq. 56), with (U, Q) = w,

    phi' = sin^2 phi Q_x + sin phi cos phi (U_x - Q_y) - cos^2 phi U_y,

is the heading of -lambda for the costate lambda' = -J^T lambda. ``zermelo_shoot`` finds the
initial heading whose extremal passes through the goal and keeps the earliest one.

    >>> from zenswarm.core.wind import UniformWind
    >>> round(zermelo_shoot([0, 0], [3, 0], UniformWind((0.5, 0.0)), 0.0, 1.0).time, 6)
    2.0
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.zermelo import _check_airspeed, _vec


def heading_rate(phi, J) -> np.ndarray:
    """Zermelo's navigation formula (eq. 56), vectorised: J = d(U, Q)/d(x, y) with J[..., 0, 1] = U_y.

    It is the heading of -lambda for the costate lambda' = -J^T lambda (checked in the tests).
    """
    phi = np.asarray(phi, dtype=float)
    J = np.asarray(J, dtype=float)
    s, c = np.sin(phi), np.cos(phi)
    return s * s * J[..., 1, 0] + s * c * (J[..., 0, 0] - J[..., 1, 1]) - c * c * J[..., 0, 1]


@dataclass(frozen=True)
class ShootingSettings:
    """Shooting on the initial heading: a scan of ``headings`` RK4 paths of ``steps`` steps over
    ``horizon`` seconds (default 4 |goal - start| / airspeed + 1), three vectorised 17-heading passes
    on each sign change of the signed miss distance, and a Newton polish of (heading, T) with DOP853."""

    headings: int = 48
    steps: int = 400
    horizon: float | None = None
    tol: float = 1e-9


@dataclass(frozen=True)
class ZermeloPath:
    time: float  # arrival time T (seconds after t0)
    heading0: float  # initial heading (rad)
    times: np.ndarray  # (k,) absolute times
    states: np.ndarray  # (k, 2) positions
    headings: np.ndarray  # (k,) headings


def _rhs(wind, v):
    def rhs(t, X, phi):
        vel = v * np.stack([np.cos(phi), np.sin(phi)], axis=-1) + wind.velocity(X, t)
        return vel, heading_rate(phi, wind.jacobian(X, t))
    return rhs


def _rk4(rhs, t0, X, phi, dt, steps):
    Xs, Ps = [X], [phi]
    t = t0
    for _ in range(steps):
        k1x, k1p = rhs(t, X, phi)
        k2x, k2p = rhs(t + dt / 2, X + dt / 2 * k1x, phi + dt / 2 * k1p)
        k3x, k3p = rhs(t + dt / 2, X + dt / 2 * k2x, phi + dt / 2 * k2p)
        k4x, k4p = rhs(t + dt, X + dt * k3x, phi + dt * k3p)
        X = X + dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        phi = phi + dt / 6 * (k1p + 2 * k2p + 2 * k3p + k4p)
        t += dt
        Xs.append(X)
        Ps.append(phi)
    return np.stack(Xs), np.stack(Ps)


def _signed_miss(path: np.ndarray, goal: np.ndarray, dt: float) -> tuple[float, float]:
    """Signed distance from goal to the polyline (left of travel > 0) and the time of closest approach."""
    a, b = path[:-1], path[1:]
    seg = b - a
    L2 = np.maximum(np.einsum("ki,ki->k", seg, seg), 1e-300)
    s = np.clip(np.einsum("ki,ki->k", goal - a, seg) / L2, 0.0, 1.0)
    closest = a + s[:, None] * seg
    dist = np.linalg.norm(goal - closest, axis=1)
    k = int(np.argmin(dist))
    e = goal - a[k]
    side = 1.0 if seg[k, 0] * e[1] - seg[k, 1] * e[0] >= 0 else -1.0
    return side * float(dist[k]), (k + float(s[k])) * dt


def zermelo_shoot(start, goal, wind, t0: float, airspeed: float,
                  settings: ShootingSettings = ShootingSettings()) -> ZermeloPath:
    """Time-optimal path from ``start`` to ``goal`` in a general wind w(x, t) (eq. 54-56)."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    start, goal = _vec(start, "start"), _vec(goal, "goal")
    v = _check_airspeed(airspeed)
    dist0 = float(np.hypot(*(goal - start)))
    if dist0 == 0.0:
        return ZermeloPath(0.0, 0.0, np.array([t0]), start[None, :], np.array([0.0]))
    horizon = settings.horizon or 4.0 * dist0 / v + 1.0
    rhs = _rhs(wind, v)
    dt = horizon / settings.steps
    phis = np.linspace(-math.pi, math.pi, settings.headings, endpoint=False)
    paths, _ = _rk4(rhs, t0, np.repeat(start[None, :], len(phis), 0), phis, dt, settings.steps)
    misses = np.array([_signed_miss(paths[:, j], goal, dt)[0] for j in range(len(phis))])

    def miss(phi0):
        X, _ = _rk4(rhs, t0, start[None, :], np.array([phi0]), dt, settings.steps)
        return _signed_miss(X[:, 0], goal, dt)

    def refine(a, b, passes=3, k=17):
        """Narrow a sign change of the miss by vectorised passes of k headings (no serial root finding)."""
        for _ in range(passes):
            ph = np.linspace(a, b, k)
            X, _ = _rk4(rhs, t0, np.repeat(start[None, :], k, 0), ph, dt, settings.steps)
            ms = np.array([_signed_miss(X[:, j], goal, dt)[0] for j in range(k)])
            hit = np.nonzero(ms[:-1] * ms[1:] <= 0)[0]
            if not len(hit):
                return None
            a, b = ph[hit[0]], ph[hit[0] + 1]
        return 0.5 * (a + b)

    candidates = []
    for j in range(len(phis)):
        a, b = phis[j], phis[(j + 1) % len(phis)] + (2 * math.pi if j + 1 == len(phis) else 0.0)
        if misses[j] == 0.0 or misses[j] * misses[(j + 1) % len(phis)] < 0:
            phi0 = a if misses[j] == 0.0 else refine(a, b)
            if phi0 is None:
                continue
            m, T = miss(phi0)
            if abs(m) < 1e-3 * max(1.0, dist0):
                candidates.append((T, phi0))
    if not candidates:
        raise ZenswarmError(
            f"zermelo_shoot: no heading reaches the goal within {horizon:.3g} s "
            "(is the wind weaker than the airspeed along the way?)")

    def ode(t, y):
        vel, rate = rhs(t, y[None, :2], np.array([y[2]]))
        return np.concatenate([vel[0], rate])

    def endpoint(z):
        phi0, T = z
        sol = solve_ivp(ode, (t0, t0 + max(T, 1e-9)), [*start, phi0], method="DOP853", rtol=1e-11, atol=1e-12)
        return sol.y[:2, -1] - goal

    best = None
    for T, phi0 in candidates:
        z, _, ok, _ = fsolve(endpoint, [phi0, T], full_output=True, xtol=settings.tol)
        if ok == 1 and z[1] > 0 and np.linalg.norm(endpoint(z)) < 1e-6 * max(1.0, dist0):
            if best is None or z[1] < best[1]:
                best = z
    if best is None:  # polish failed: keep the scan estimate
        best = np.array(min(candidates)[::-1])
    phi0, T = float(best[0]), float(best[1])
    ts = np.linspace(t0, t0 + T, 201)
    sol = solve_ivp(ode, (t0, t0 + T), [*start, phi0], method="DOP853", rtol=1e-11, atol=1e-12, t_eval=ts)
    return ZermeloPath(T, math.atan2(math.sin(phi0), math.cos(phi0)), sol.t, sol.y[:2].T, sol.y[2])
