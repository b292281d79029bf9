r"""Compiled (numba) stencil kernels of the front solver: one TVD-RK stage over the narrow band.

One pass per Runge-Kutta stage: for every node of every active tile, the upwind derivatives along
x and y (first order, ENO2 or WENO5, read straight from the 7-node stencil), the numerical
Hamiltonian (local Lax-Friedrichs or Godunov) and the stage's convex combination

    out = a * base + b * (P - dt * H(grad P)),

all in registers: no temporaries, one read of the stencil and one write per node. Arrays carry
``GHOST`` = 3 ghost nodes on both ends of their two spatial axes (``fill_ghosts`` extrapolates them
linearly, as ``upwind.pad_linear``); fronts are stacked on a leading axis and share the wind.
Arithmetic is in the fronts' type (float32 by default, float64 where the settings ask for it).

WENO5 is Jiang & Shu's scheme in the Hamilton-Jacobi form of Osher & Fedkiw (eqs. 3.25-3.35),
written as Jiang & Peng (2000) do: D- and D+ share the centred part and the smoothness indicators,
and local Lax-Friedrichs needs only their mean and half jump, so the kernel forms those two
directly (the indicators' epsilon, 1e-6 on O(1) slopes, is scaled by dx^2 because the differences
are left unscaled). tests/test_reach_numerics.py compares every scheme and Hamiltonian with the
plain-numpy forms of ``upwind`` and ``hamiltonian``, and the narrow band's runs and the ghost
nodes with numpy readings of the same rules.

Compiled on first use and cached on disk (``cache=True``): the benchmark reports the compile time
apart from the run time. One thread: a ``prange`` over the runs on this machine's 2 shared cores
made the solve 6x slower in wall time with numba's default OpenMP layer (its threads spin at every
stage's barrier, about 0.3 ms of work, while the other core is busy) and at most 1.2x faster with
the workqueue layer (docs/flow_games.md has the figures).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GHOST = 3
#: scheme and Hamiltonian codes of the kernels (names in upwind.SCHEMES, hamiltonian.HAMILTONIANS)
SCHEME_CODES = {"first": 0, "eno2": 1, "weno5": 2}
HAMILTONIAN_CODES = {"lax_friedrichs": 0, "godunov": 1}


#: kernel constants: small integers, exact in float32, so the arithmetic keeps the fronts' type
#: (a float64 literal would promote float32 fronts to float64, half the SIMD lanes)
_1, _2, _3, _6, _7, _12, _13 = (np.float32(v) for v in (1, 2, 3, 6, 7, 12, 13))
_HALF, _ZERO = np.float32(0.5), np.float32(0.0)
#: numpy's error model: a division by zero gives inf instead of raising, so the loops vectorise
_JIT = dict(cache=True, error_model="numpy")


@njit(inline="always", **_JIT)
def _mean_jump(q0, q1, q2, q3, q4, q5, q6, inv_h, eps, scheme):
    """((D- + D+)/2, (D+ - D-)/2) at the middle node q3 of seven consecutive values; inv_h = 1/h,
    eps = 12e-6 h^2 (WENO5's indicator epsilon, for the unscaled differences)."""
    d0, d1, d2, d3, d4, d5 = q1 - q0, q2 - q1, q3 - q2, q4 - q3, q5 - q4, q6 - q5
    if scheme == 0:  # first order: D- = d2 / h, D+ = d3 / h
        return _HALF * (d2 + d3) * inv_h, _HALF * (d3 - d2) * inv_h
    e0, e1, e2, e3, e4 = d1 - d0, d2 - d1, d3 - d2, d4 - d3, d5 - d4
    if scheme == 1:  # ENO2: each side corrects with the smaller second difference
        a, b, c = _HALF * e1, _HALF * e2, _HALF * e3
        minus = d2 + (a if abs(a) < abs(b) else b)
        plus = d3 - (b if abs(b) < abs(c) else c)
        return _HALF * (minus + plus) * inv_h, _HALF * (plus - minus) * inv_h
    # WENO5: 12 x the Osher-Fedkiw indicators, from neighbouring second differences (x, y):
    # 13 (x - y)^2 + 3 (x - 3y)^2, 13 (x - y)^2 + 3 (x + y)^2, 13 (x - y)^2 + 3 (3x - y)^2
    t01, t12, t23, t34 = _13 * (e0 - e1) ** 2, _13 * (e1 - e2) ** 2, _13 * (e2 - e3) ** 2, _13 * (e3 - e4) ** 2
    g0 = _1 / (eps + t01 + _3 * (e0 - _3 * e1) ** 2) ** 2  # a_k = w_k / (eps + IS_k)^2, w = 1, 6, 3
    g1 = _3 / (eps + t12 + _3 * (e1 - _3 * e2) ** 2) ** 2
    f1 = _6 / (eps + t12 + _3 * (e1 + e2) ** 2) ** 2
    f2 = _6 / (eps + t23 + _3 * (e2 + e3) ** 2) ** 2
    k2 = _3 / (eps + t23 + _3 * (_3 * e2 - e3) ** 2) ** 2
    k3 = _1 / (eps + t34 + _3 * (_3 * e3 - e4) ** 2) ** 2
    E0, E1, E2 = e0 - _2 * e1 + e2, e1 - _2 * e2 + e3, e2 - _2 * e3 + e4
    qm = (_2 * g0 * E0 + k2 * E1) / (_12 * (g0 + f1 + k2))  # D- = centre + E1/12 - 2 qm (all / h)
    qp = (_2 * k3 * E2 + g1 * E1) / (_12 * (k3 + f2 + g1))  # D+ = centre - E1/12 + 2 qp
    centre = (_7 * (d2 + d3) - (d1 + d4)) / _12
    return (centre + qp - qm) * inv_h, (qp + qm - E1 / _12) * inv_h


@njit(inline="always", **_JIT)
def _hamiltonian(px, jx, py, jy, c, wx, wy, ham):
    """H = c|p| + w.p from the means p and half jumps j: local Lax-Friedrichs (alpha_i = c + |w_i|)
    or Godunov (Osher-Sethian upwinding for c >= 0, the wind from the side it blows from)."""
    if ham == 0:
        return c * math.sqrt(px * px + py * py) + wx * px + wy * py - (c + abs(wx)) * jx - (c + abs(wy)) * jy
    xm, xp, ym, yp = px - jx, px + jx, py - jy, py + jy
    g = max(xm, _ZERO) ** 2 + min(xp, _ZERO) ** 2 + max(ym, _ZERO) ** 2 + min(yp, _ZERO) ** 2
    return c * math.sqrt(g) + wx * (xm if wx > _ZERO else xp) + wy * (ym if wy > _ZERO else yp)


@njit(inline="always", **_JIT)
def _run(P, base, out, f, i0, i1, j0, j1, a, b, dt, inv_dx, inv_dy, eps_x, eps_y, speed, wx, wy, scheme, ham, tube):
    for i in range(i0, i1):
        I = i + GHOST
        for j in range(j0, j1):
            J = j + GHOST
            px, jx = _mean_jump(P[f, I - 3, J], P[f, I - 2, J], P[f, I - 1, J], P[f, I, J], P[f, I + 1, J],
                                P[f, I + 2, J], P[f, I + 3, J], inv_dx, eps_x, scheme)
            py, jy = _mean_jump(P[f, I, J - 3], P[f, I, J - 2], P[f, I, J - 1], P[f, I, J], P[f, I, J + 1],
                                P[f, I, J + 2], P[f, I, J + 3], inv_dy, eps_y, scheme)
            h = _hamiltonian(px, jx, py, jy, speed[f, i, j], wx[i, j], wy[i, j], ham)
            if tube:
                h = max(h, _ZERO)
            out[f, I, J] = a * base[f, I, J] + b * (P[f, I, J] - dt * h)


@njit(**_JIT)
def rk_stage(P, base, out, runs, tile, a, b, dt, inv_dx, inv_dy, eps_x, eps_y, speed, wx, wy, scheme, ham, tube):
    """out = a base + b (P - dt H(P)) on the interior nodes of the listed runs of tiles
    (front, ti, first tj, last tj + 1): rows ti*tile.., columns tj*tile.. (cut at the grid's end).

    speed is (m, nx, ny), wx and wy (nx, ny), the scalars of P's type; tube clips H at 0 from below
    (phi never increases). Full arrays, not broadcast ones: a stride-0 index stops vectorisation,
    and so does a scheme chosen at run time inside the loop: the default pair (WENO5, local
    Lax-Friedrichs) gets its own copy of the loop with the choice fixed."""
    nx, ny = P.shape[1] - 2 * GHOST, P.shape[2] - 2 * GHOST
    for k in range(runs.shape[0]):
        f, i0, j0 = runs[k, 0], runs[k, 1] * tile, runs[k, 2] * tile
        i1, j1 = min(i0 + tile, nx), min(runs[k, 3] * tile, ny)
        if scheme == 2 and ham == 0:
            _run(P, base, out, f, i0, i1, j0, j1, a, b, dt, inv_dx, inv_dy, eps_x, eps_y, speed, wx, wy, 2, 0, tube)
        else:
            _run(P, base, out, f, i0, i1, j0, j1, a, b, dt, inv_dx, inv_dy, eps_x, eps_y, speed, wx, wy,
                 scheme, ham, tube)


@njit(**_JIT)
def fill_ghosts(P):
    """Linear extrapolation into the ghost nodes, in place: x first (interior columns), then y."""
    g = GHOST
    m, nx, ny = P.shape[0], P.shape[1] - 2 * g, P.shape[2] - 2 * g
    for f in range(m):
        for k in range(1, g + 1):  # ghost at distance k from the edge node
            for j in range(g, g + ny):
                P[f, g - k, j] = P[f, g, j] + k * (P[f, g, j] - P[f, g + 1, j])
                P[f, g + nx - 1 + k, j] = P[f, g + nx - 1, j] + k * (P[f, g + nx - 1, j] - P[f, g + nx - 2, j])
        for i in range(nx + 2 * g):
            for k in range(1, g + 1):
                P[f, i, g - k] = P[f, i, g] + k * (P[f, i, g] - P[f, i, g + 1])
                P[f, i, g + ny - 1 + k] = P[f, i, g + ny - 1] + k * (P[f, i, g + ny - 1] - P[f, i, g + ny - 2])


@njit(inline="always", **_JIT)
def _any_inside(Q, i0, i1, j0, j1, bottom, top):
    for i in range(i0, i1):
        for j in range(j0, j1):
            if bottom < Q[i, j] < top:
                return True
    return False


@njit(**_JIT)
def active_runs(P, lo, hi, tile):
    """Runs (front, ti, first tj, last tj + 1) of consecutive tiles along y whose nodes or 3-node
    ghost ring hold a value strictly inside (lo[front], hi) (both pulled in by a relative 1e-9, so
    that values clipped to a bound are outside). Runs, not single tiles: long inner loops vectorise."""
    m, nx, ny = P.shape[0], P.shape[1] - 2 * GHOST, P.shape[2] - 2 * GHOST
    nbx, nby = (nx + tile - 1) // tile, (ny + tile - 1) // tile
    free = np.zeros((m, nbx, nby), dtype=np.bool_)
    top = hi * (1.0 - 1e-9)
    for f in range(m):
        bottom = lo[f] * (1.0 - 1e-9)
        for ti in range(nbx):
            for tj in range(nby):
                free[f, ti, tj] = _any_inside(P[f], ti * tile, min(ti * tile + tile, nx) + 2 * GHOST, tj * tile,
                                              min(tj * tile + tile, ny) + 2 * GHOST, bottom, top)
    count = 0
    for f in range(m):
        for ti in range(nbx):
            for tj in range(nby):
                if free[f, ti, tj] and (tj == 0 or not free[f, ti, tj - 1]):
                    count += 1
    runs = np.empty((count, 4), dtype=np.int64)
    r = 0
    for f in range(m):
        for ti in range(nbx):
            for tj in range(nby):
                if free[f, ti, tj] and (tj == 0 or not free[f, ti, tj - 1]):
                    runs[r, 0], runs[r, 1], runs[r, 2] = f, ti, tj
                    r += 1
                if free[f, ti, tj] and (tj == nby - 1 or not free[f, ti, tj + 1]):
                    runs[r - 1, 3] = tj + 1
    return runs


def all_runs(m: int, nx: int, ny: int, tile: int) -> np.ndarray:
    """The whole grid as ``active_runs`` lists it: one run per front and row of tiles."""
    f, ti = np.meshgrid(np.arange(m), np.arange(-(-nx // tile)), indexing="ij")
    return np.stack([f.ravel(), ti.ravel(), np.zeros(f.size, int), np.full(f.size, -(-ny // tile))], axis=1)
