r"""Time-to-capture by set inclusion (Proposition 3, Remark 2) and the modified front of eq. (128).

Both fronts advance together with one CFL-limited step: the pursuer's phi_P by (126) at speed u-bar,
the evader's phi_E by (127) at v-bar when u-bar >= v-bar, or by (128)-(129) -- speed v-bar outside
the pursuer's set, u-bar inside it -- when v-bar > u-bar. The evader's safe set is empty, so capture
is certain, once

    g(t) = max_{X in R_E(t)} phi_P(X, t) - l  <=  0,          l = capture radius (0 in the report)

(the pursuer's set, grown by l, covers the evader's). g is evaluated with sub-cell accuracy on the
points where the evader's front crosses grid edges (phi_P interpolated along the edge) and on the
grid nodes inside R_E; T is the root of g between the last two steps (quadratic through three).

Between two evaluations of g the fronts need not share a time grid: g falls at most at a known
rate, so until it could reach 0 (and for at most ``MACRO_STEPS`` pursuer steps) the pursuer takes
exactly the steps of lockstep and the slower evader its own CFL steps to the same end time, as two
separate solves would (``SolverSettings.own_steps``; off: one lockstep CFL step for both). In
uniform wind at 201^2 this is 23% less work for the same time to capture (1.15e-5 vs 1.19e-5 s
error); at 101^2 the evader's longer steps add 4e-5 s (6.1e-4 vs 5.7e-4).

Both sets start as points; the first ``t0`` (``start_cells`` = 16 cells of travel for the slower
player in uniform wind, 6 otherwise) is taken analytically: the set at t0 is, to second order in t0, the ellipse c(t0) + t0 s (I + J t0/2) B
with c the drifting start point, J the wind Jacobian there and s the player's speed -- exact for
uniform wind. A front that starts as a circle of radius r0 keeps, at distance r0 behind it, the
edge of a flat bottom (the viscosity solution's min over the ball): a kink in phi that moves with
the front. Its WENO5 leakage, summed over the O(1/h) steps, is an h-independent error floor: about
1e-3 at 2.5 cells, 5e-5 at 8, 1e-6 at 16 (measured in uniform wind). The start ellipse is exact in
uniform wind, so 16 cells there; elsewhere its O(t0^3) error limits t0 (6 cells).
"""

from __future__ import annotations

import logging
import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.reach.crossings import max_on_front
from zenswarm.reach.grid import Grid
from zenswarm.reach.reinit import reinitialize
from zenswarm.reach.solver import SolverSettings, Workspace, cfl_step, step

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Player:
    start: tuple[float, float]
    speed: float


@dataclass(frozen=True, eq=False)
class ReachGame:
    grid: Grid
    wind: object
    pursuer: Player
    evader: Player
    capture_radius: float = 0.0
    t_max: float = 60.0


@dataclass(frozen=True, eq=False)
class History:
    """Snapshots (float32, cropped to the grid) of both fronts at ``times``."""

    times: np.ndarray
    pursuer: np.ndarray  # (k, nx, ny)
    evader: np.ndarray


@dataclass(frozen=True, eq=False)
class CaptureResult:
    captured: bool
    time_to_capture: float | None
    capture_point: np.ndarray | None
    t0: float
    steps: int
    wall_time_s: float
    history: History | None = field(repr=False, default=None)


def _drift(wind, x0, t0, n=16):
    """Start point carried by the wind to t0 (RK4)."""
    x, h = np.asarray(x0, float), t0 / n
    for k in range(n):
        t = k * h
        k1 = wind.velocity(x, t)
        k2 = wind.velocity(x + 0.5 * h * k1, t + 0.5 * h)
        k3 = wind.velocity(x + 0.5 * h * k2, t + 0.5 * h)
        k4 = wind.velocity(x + h * k3, t + h)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def initial_front(ws: Workspace, player: Player, t0: float) -> np.ndarray:
    """phi at t0 on the workspace: |M^-1 (X - c)| - s t0, M = I + J t0 / 2 (second order in t0)."""
    x0 = np.asarray(player.start, float)
    c = _drift(ws.wind, x0, t0)
    M = np.eye(2) + 0.5 * t0 * np.asarray(ws.wind.jacobian(x0, 0.0))
    Mi = np.linalg.inv(M)
    dX, dY = ws.X - c[0], ws.Y - c[1]
    phi = np.hypot(Mi[0, 0] * dX + Mi[0, 1] * dY, Mi[1, 0] * dX + Mi[1, 1] * dY) - player.speed * t0
    phi = phi.astype(ws.settings.dtype, copy=False)
    return ws.clip_values(phi)


def flat_bottom(ws: Workspace, speeds, t0: float):
    """Per-front lower clip for the narrow band: half a cell above the start set's depth -s t0.

    A front that starts as a set of radius r0 = s t0 keeps phi >= -r0 for ever (the viscosity
    solution's min over the ball), so behind the front phi ramps down to a flat bottom at about
    -r0 that never reaches the band's -band_inside h when r0 is shorter; numerically that bottom
    is not exactly flat (the scheme lifts it by about 0.08 h, with 1e-5-level ripples), so without
    this clip every tile inside the front stays active. Clipping 0.1 h above -r0 makes the bottom
    an exact plateau whose tiles are skipped; the bottom's kink moves by 0.1 h (0.5 h moved the
    time to capture by 1e-4 on the uniform 101^2 case, 0.1 h by 1e-5). None on the whole grid."""
    if ws.settings.band is None:
        return None
    h = min(ws.grid.spacing)
    return [-(s * t0) + 0.1 * h for s in speeds]


def inclusion_gap(grid: Grid, phi_p: np.ndarray, phi_e: np.ndarray) -> tuple[float, np.ndarray | None]:
    """g = max of phi_P over the evader's set (sub-cell on its front, nodes inside) and where."""
    best, point = max_on_front(grid, phi_e, phi_p)
    inside = phi_e <= 0
    if inside.any():
        k = np.argmax(np.where(inside, phi_p, -np.inf))
        i, j = np.unravel_index(k, phi_p.shape)
        if phi_p[i, j] > best:
            best, point = float(phi_p[i, j]), np.array([grid.x[i], grid.y[j]])
    return best, point


def _root(ts, gs):
    """First zero of g between the last two samples, quadratic through the last three if possible."""
    t1, t2 = ts[-2], ts[-1]
    g1, g2 = gs[-2], gs[-1]
    lin = t1 + (t2 - t1) * g1 / (g1 - g2) if g1 != g2 else t2
    if len(ts) < 3 or not math.isfinite(gs[-3]):
        return lin
    c = np.polyfit(ts[-3:], gs[-3:], 2)
    roots = [r.real for r in np.roots(c) if abs(r.imag) < 1e-12 and t1 - 1e-12 <= r.real <= t2 + 1e-12]
    return min(roots) if roots else lin


def _edge_touched(phi_e: np.ndarray) -> bool:
    return bool((phi_e[0] <= 0).any() or (phi_e[-1] <= 0).any() or (phi_e[:, 0] <= 0).any() or (phi_e[:, -1] <= 0).any())


def solve_capture(game: ReachGame, settings: SolverSettings | None = None, keep_history: bool = True,
                  max_snapshots: int = 96, start_cells: float | None = None,
                  start_time: float | None = None, progress=None) -> CaptureResult:
    """Advance both fronts until the evader's safe set is empty or ``t_max``; see the module doc.
    ``progress(t)``, if given, is called with the fronts' time after every step (``cli.common.Progress``)."""
    settings = settings or SolverSettings()
    start = _time.perf_counter()
    grid, u, v = game.grid, game.pursuer.speed, game.evader.speed
    ws = Workspace(grid, game.wind, settings)
    h = max(grid.spacing)
    if start_cells is None:  # exact start for uniform wind; keep the ellipse's O(t0^3) error small otherwise
        start_cells = 16.0 if game.wind.is_uniform else 6.0
    if start_time is None:
        # ... but never more than half of a rough lower bound of the game's length, d / (u + v + 2 max|w|)
        wx, wy = ws.wind_at(0.0)
        d = max(math.dist(game.pursuer.start, game.evader.start) - game.capture_radius, 0.0)
        bound = 0.5 * d / (u + v + 2.0 * float(np.max(np.hypot(wx, wy))))
        t = min(start_cells * h / min(u, v), max(bound, 2.5 * h / min(u, v)))
    else:
        t = float(start_time)
    t0 = t
    phi_p, phi_e = initial_front(ws, game.pursuer, t), initial_front(ws, game.evader, t)
    floor = flat_bottom(ws, (u, v), t0)
    modified = v > u  # eq. (128)-(129)
    times, snaps_p, snaps_e, stride = [], [], [], 1

    def record(n, force=False):
        nonlocal stride
        if not keep_history or (n % stride and not force):
            return
        times.append(t)
        snaps_p.append(ws.crop(phi_p).astype(np.float32))
        snaps_e.append(ws.crop(phi_e).astype(np.float32))
        if len(times) > max_snapshots:
            for lst in (times, snaps_p, snaps_e):
                del lst[1::2]
            stride *= 2

    ts, gs, pts = [], [], []
    n = 0
    g, pt = inclusion_gap(grid, ws.crop(phi_p), ws.crop(phi_e))
    ts.append(t), gs.append(g - game.capture_radius), pts.append(pt)
    record(0, force=True)
    captured = gs[-1] <= 0
    # g falls at most at about u + v + 2 max|w| (unit gradients; 2x margin): skip tests while far from 0
    wx, wy = ws.wind_at(t)
    rate = 2.0 * (u + v + 2.0 * float(np.max(np.hypot(wx, wy))))
    phi = np.stack([phi_p, phi_e])
    if floor is not None:
        np.maximum(phi, np.reshape(floor, (2, 1, 1)).astype(phi.dtype), out=phi)
    k = 0  # loop iterations (history slots)
    while not captured and t < game.t_max:
        dt = min(cfl_step(ws, max(u, v), t), game.t_max - t)
        # no capture before `horizon` (g falls at most at `rate`): far from it, each front takes its
        # own CFL steps there (the slower evader's are up to (u + |w|)/(v + |w|) longer)
        horizon = min(ts[-1] + gs[-1] / rate, t + MACRO_STEPS * dt, game.t_max)
        if modified or not settings.own_steps or horizon - t < 2.0 * dt:  # lockstep (the modified evader's speed reads phi_P)
            speed_e = np.where(phi[0] >= 0, v, u) if modified else v
            phi = step(ws, phi, t, dt, [u, speed_e], floor)
            t, n = t + dt, n + 1
            steps = 1
        else:  # the pursuer's steps are those of lockstep; the evader catches up in its own
            fp, fe = (None, None) if floor is None else floor
            t_p, steps, p = t, 0, phi[0]
            while steps < 2 or t_p + dt <= horizon:
                p = step(ws, p, t_p, dt, u, fp)
                t_p, steps = t_p + dt, steps + 1
                dt = min(cfl_step(ws, u, t_p), game.t_max - t_p)
                if dt <= 0:
                    break
            phi[0] = p
            phi[1], _ = _advance(ws, phi[1], t, t_p, v, fe)
            t, n = t_p, n + steps
        k += 1
        if progress is not None:
            progress(t)
        if settings.reinit_every and n // settings.reinit_every > (n - steps) // settings.reinit_every:
            phi = np.stack([_reinit(ws, phi[0], settings), _reinit(ws, phi[1], settings)])
        phi_p, phi_e = phi[0], phi[1]
        ce = ws.crop(phi_e)
        if _edge_touched(ce):
            raise ZenswarmError(
                f"the evader's reachable set reached the edge of the domain at t={t:.3f} before capture: "
                f"enlarge the domain")
        if gs[-1] - rate * (t - ts[-1]) > 1e-12 * rate and t < game.t_max:
            record(k)
            continue
        g, pt = inclusion_gap(grid, ws.crop(phi_p), ce)
        ts.append(t), gs.append(g - game.capture_radius), pts.append(pt)
        captured = gs[-1] <= 0
        record(k, force=captured)
    wall = _time.perf_counter() - start
    history = History(np.array(times), np.array(snaps_p), np.array(snaps_e)) if keep_history else None
    if not captured:
        return CaptureResult(False, None, None, t0, n, wall, history)
    T = _root(ts, gs) if len(ts) > 1 else ts[-1]
    if len(ts) > 1 and pts[-2] is not None:
        a = (T - ts[-2]) / (ts[-1] - ts[-2])
        point = (1 - a) * pts[-2] + a * pts[-1]
    else:
        point = pts[-1]
    log.info("capture at T=%.4f after %d steps (%.2f s)", T, n, wall)
    return CaptureResult(True, float(T), point, t0, n, wall, history)


#: longest stretch, in the pursuer's CFL steps, that the fronts advance apart between two syncs
MACRO_STEPS = 8


def _advance(ws, phi, t, t_end, speed, floor):
    """One front from t to exactly t_end in its own CFL steps (the last two split evenly)."""
    steps = 0
    while t < t_end:
        dt = cfl_step(ws, speed, t)
        left = t_end - t
        dt = left if left <= dt * (1.0 + 1e-9) else (0.5 * left if left < 2.0 * dt else dt)
        phi = step(ws, phi, t, dt, speed, floor)
        t = t_end if dt == left else t + dt
        steps += 1
    return phi, steps


def _reinit(ws, phi, settings):
    out = reinitialize(phi, ws.grid.spacing, settings.reinit_iterations, settings.scheme)
    return ws.clip_values(out)
