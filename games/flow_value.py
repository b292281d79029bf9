r"""Game of degree of the affine-flow game (report eqs. 103-114): time-to-capture map and play.

Value map. The capture set K(t) = {x : V(x) <= t} grows from the ball B with normal speed
(v_P - v_E) - n . A x (the optimal Hamiltonian (107) with V_x = n mu), never shrinking, so

    phi_t + (v_P - v_E) |grad phi| + (-A x) . grad phi = 0  (clipped at phi_t <= 0),  phi(x, 0) = |x| - l,

is the reachability-front equation (126) with wind -A x and speed v_P - v_E, solved by the same
``zenswarm.reach`` solver in tube mode; V(x) is the time phi(x, .) first reaches 0 (interpolated
within the step). Points never reached by ``t_max`` are the escape zone (V = inf) -- the barriers
of ``flow_barrier`` bound it. The characteristics (114) give V = tau exactly along each of them;
tests compare the two.

Play. From relative state x0 = x_E - x_P find the characteristic (s, tau) through it (least-squares
on the closed form, smallest tau), then both players head along nu(tau) = e^{A^T tau} n (eq. 106) and
the inertial paths follow from x_P' = v_P u + A x_P + gamma (85)-(86), x_E = x_P + x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.optimize import least_squares

from zenswarm.core.wind import AffineWind
from zenswarm.games.flow_barrier import closed_form_path
from zenswarm.games.flow_game import FlowGame, is_usable
from zenswarm.reach.grid import Grid
from zenswarm.reach.solver import SolverSettings, Workspace, cfl_step, step


@dataclass(frozen=True, eq=False)
class ValueMap:
    grid: Grid
    values: np.ndarray  # (n, n) time to capture, inf in the escape zone
    t_max: float


def value_map(game: FlowGame, extent: float, n: int = 161, t_max: float = 2.0,
              settings: SolverSettings | None = None) -> ValueMap:
    """V on [-extent, extent]^2 by the tube front of the module doc."""
    settings = (settings or SolverSettings(band=None)).with_(tube=True)
    grid = Grid.box((-extent, extent), (-extent, extent), n)
    ws = Workspace(grid, AffineWind(-game.A), settings)
    speed = game.pursuer_speed - game.evader_speed
    phi = np.hypot(ws.X, ws.Y) - game.capture_radius
    values = np.where(ws.crop(phi) <= 0, 0.0, np.inf)
    t = 0.0
    while t < t_max:
        dt = min(cfl_step(ws, speed, t), t_max - t)
        new = step(ws, phi, t, dt, speed)
        a, b = ws.crop(phi), ws.crop(new)
        hit = (b <= 0) & ~np.isfinite(values)
        frac = np.where(hit, a / np.where(a - b == 0, 1.0, a - b), 0.0)
        values[hit] = t + dt * np.clip(frac[hit], 0.0, 1.0)
        phi, t = new, t + dt
    return ValueMap(grid, values, t_max)


@dataclass(frozen=True, eq=False)
class Play:
    s: float
    tau: float  # time to capture
    times: np.ndarray
    pursuer: np.ndarray  # (m, 2) inertial
    evader: np.ndarray
    relative: np.ndarray


def _nu(game, s, tau):
    return expm(tau * game.A).T @ np.array([np.cos(s), np.sin(s)])


def _endpoint(game, s, tau):
    """x(tau) of the characteristic from s by integrating (108)-(111) (delta scales out)."""
    from zenswarm.games.flow_barrier import _retrograde_rhs

    n0 = np.array([np.cos(s), np.sin(s)])
    z0 = np.concatenate([game.capture_radius * n0, n0])
    if tau <= 0:
        return z0[:2]
    sol = solve_ivp(_retrograde_rhs(game), (0.0, tau), z0, method="DOP853", rtol=1e-11, atol=1e-13)
    return sol.y[:2, -1]


def locate_characteristic(game: FlowGame, x0, tau_max: float = 3.0, count: int = 240) -> tuple[float, float]:
    """(s, tau) of the characteristic (114) through relative state x0 (smallest tau found)."""
    x0 = np.asarray(x0, float)
    s_all = np.linspace(0, 2 * np.pi, count, endpoint=False)
    s_all = s_all[is_usable(game, s_all)]
    best = []
    for s in s_all:
        taus, pts = closed_form_path(game, s, tau_max, 241)
        dist = np.linalg.norm(pts - x0, axis=1)
        k = int(np.argmin(dist))
        best.append((dist[k], taus[k], s))
    best.sort()
    candidates = []
    for _, tau, s in best[:4]:
        sol = least_squares(lambda z: _endpoint(game, z[0], z[1]) - x0, [s, max(tau, 1e-3)],
                            bounds=([-np.inf, 0.0], [np.inf, np.inf]), xtol=1e-12, ftol=1e-12, gtol=1e-12)
        if np.linalg.norm(sol.fun) < 1e-7 and is_usable(game, sol.x[0]):
            candidates.append((sol.x[1], sol.x[0] % (2 * np.pi)))
    if not candidates:
        raise ValueError(f"no optimal characteristic reaches x0 = {x0.tolist()} (escape zone or beyond tau_max)")
    tau, s = min(candidates)
    return float(s), float(tau)


def play(game: FlowGame, pursuer0, evader0, gamma=(0.0, 0.0), n: int = 201) -> Play:
    """Both players' optimal inertial paths from the given starts (report figures 22-24 (b))."""
    pursuer0, evader0 = np.asarray(pursuer0, float), np.asarray(evader0, float)
    s, T = locate_characteristic(game, evader0 - pursuer0)
    taus, rel = closed_form_path(game, s, T, n)
    times = T - taus[::-1]
    rel = rel[::-1]

    def heading(t):
        nu = _nu(game, s, T - t)
        return nu / np.linalg.norm(nu)

    gamma = np.asarray(gamma, float)
    sol = solve_ivp(lambda t, x: game.pursuer_speed * heading(t) + game.A @ x + gamma, (0, T), pursuer0,
                    t_eval=times, rtol=1e-10, atol=1e-12)
    pursuer = sol.y.T
    return Play(s, T, times, pursuer, pursuer + rel, rel)


def classify(vm: ValueMap, points) -> list[str]:
    """"capture" where the map's time to capture is finite (within its t_max), else "escape"."""
    points = np.atleast_2d(np.asarray(points, float))
    inside = np.all(np.abs(points) <= vm.grid.hi[0], axis=1)
    V = np.where(np.isfinite(vm.values), vm.values, np.inf)
    # nearest node: bilinear interpolation would mix inf with finite values across the barrier
    dx, dy = vm.grid.spacing
    i = np.clip(np.rint((points[:, 0] - vm.grid.lo[0]) / dx).astype(int), 0, vm.grid.shape[0] - 1)
    j = np.clip(np.rint((points[:, 1] - vm.grid.lo[1]) / dy).astype(int), 0, vm.grid.shape[1] - 1)
    return ["capture" if ok and np.isfinite(V[a, b]) else "escape" for ok, a, b in zip(inside, i, j)]
