r"""Optimal paths by backtracking along the fronts' normals (eqs. 130-132).

From the capture point X_f at T, integrate backwards in time

    dX_P/dt = u-bar grad phi_P / |grad phi_P| + w(X_P, t),   dX_E/dt = v-bar grad phi_E / |grad phi_E| + w(X_E, t)

with phi at time t interpolated linearly between the stored snapshots and its gradient by central
differences blended bilinearly (``Grid.gradient_at``). Each path rides its own front (phi = 0) back
to the start set at t0; the last stretch [0, t0], inside the analytic start ellipse, is the
straight segment to the start point. The controls (132) are returned with the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.reach.grid import Grid


@dataclass(frozen=True, eq=False)
class Path:
    times: np.ndarray  # (m,) increasing, times[0] = 0, times[-1] = T
    points: np.ndarray  # (m, 2)
    controls: np.ndarray  # (m, 2) u* of eq. (132) (air velocity), last row repeats


def _phi_at(times, snaps, t):
    k = int(np.clip(np.searchsorted(times, t) - 1, 0, len(times) - 2))
    a = (t - times[k]) / (times[k + 1] - times[k]) if times[k + 1] > times[k] else 0.0
    return k, float(np.clip(a, 0.0, 1.0))


def _control(grid, times, snaps, speed, x, t):
    k, a = _phi_at(times, snaps, t)
    g = (1 - a) * grid.gradient_at(snaps[k], x[None])[0] + a * grid.gradient_at(snaps[k + 1], x[None])[0]
    n = np.linalg.norm(g)
    return speed * g / n if n > 0 else np.zeros(2)


def backtrack(grid: Grid, wind, times: np.ndarray, snaps: np.ndarray, speed: float, start, end, T: float,
              t0: float, substeps: int = 4) -> Path:
    """Path from ``start`` (t = 0) to ``end`` (t = T) along the normals of ``snaps`` (k, nx, ny)."""
    times = np.asarray(times, float)
    h = min(grid.spacing)
    wmax = float(np.max(np.linalg.norm(wind.velocity(grid.states, T), axis=-1)))
    n = max(8, int(np.ceil((T - t0) * (speed + wmax) / h)) * substeps // 4)
    dt = (T - t0) / n
    x = np.asarray(end, float)
    t = T
    pts, ts = [x], [t]

    def f(x, t):
        return _control(grid, times, snaps, speed, x, t) + wind.velocity(x, t)

    for _ in range(n):  # RK4 backwards in time
        k1 = f(x, t)
        k2 = f(x - 0.5 * dt * k1, t - 0.5 * dt)
        k3 = f(x - 0.5 * dt * k2, t - 0.5 * dt)
        k4 = f(x - dt * k3, t - dt)
        x = x - dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t -= dt
        pts.append(x), ts.append(t)
    ctl = [_control(grid, times, snaps, speed, p, tt) for p, tt in zip(pts, ts)]
    start = np.asarray(start, float)
    first = (x - start) / t0 - wind.velocity(start, 0.0) if t0 > 0 else ctl[-1]
    pts.append(start), ts.append(0.0), ctl.append(first)
    return Path(np.array(ts[::-1]), np.array(pts[::-1]), np.array(ctl[::-1]))


def optimal_paths(game, result) -> tuple[Path, Path]:
    """Both players' time-optimal paths for a captured ``solve_capture`` result (needs its history)."""
    if not result.captured or result.history is None:
        raise ValueError("optimal paths need a captured result with its history (keep_history=True)")
    h = result.history
    T, xf = result.time_to_capture, result.capture_point
    pursuer = backtrack(game.grid, game.wind, h.times, h.pursuer, game.pursuer.speed, game.pursuer.start, xf, T,
                        result.t0)
    evader = backtrack(game.grid, game.wind, h.times, h.evader, game.evader.speed, game.evader.start, xf, T,
                       result.t0)
    return pursuer, evader
