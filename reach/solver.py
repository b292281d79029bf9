r"""Time integration of the front equation phi_t + H(x, t, grad phi) = 0 (eqs. 126-128).

Pure functions over an explicit, frozen ``SolverSettings`` and a ``Workspace`` (the grid, extended
to whole tiles, and the wind sampled on it once when it does not depend on time):

- ``step``: one TVD Runge-Kutta step (orders 1-3; Shu & Osher 1988) of size ``dt``, each stage one
  compiled pass (``kernels.rk_stage``: upwind derivatives, numerical Hamiltonian and the stage's
  combination fused per node);
- ``cfl_step``: the largest stable dt = CFL / max_x sum_i (c + |w_i|)/dx_i.

Narrow band (``band`` = half-width ahead of the front in cells, ``None`` = whole grid): the grid is
cut into ``tile`` x ``tile`` blocks and only blocks within the band (plus the stencil's 3 ghost
cells) are updated; phi is clipped to [-band_inside h, band h] after every step -- and, in the
capture solve, each front to just above its flat bottom (capture.flat_bottom) -- so blocks the front
has not reached, and blocks it has left behind, hold flat plateaus that the upwind scheme turns into
a ramp as the front arrives (Peng, Merriman, Osher, Zhao & Kang 1999). The clips are kinks in phi
that travel with the front; their WENO5 leakage accumulates over the O(1/h) steps (uniform wind,
401^2, float32: TTC error 2.7e-6 with 24 cells inside / 12 ahead, 2.0e-7 with 24 / 24; 201^2:
2.8e-5 at 12 ahead, 1.2e-5 at 24, the same as the whole grid) -- hence 24 / 24 by default. Active
tiles are handed to the kernel as runs along y, so that its inner loop is long enough to vectorise.
The zero level set -- all that the capture test and the path backtracking read -- moves by far less
than the scheme's error.

Fronts are float32 by default (``dtype``): the kernel computes in the fronts' type, and float32
fills twice the SIMD lanes of float64 (about 1.3-1.4x faster); the time to capture moves by under
1e-6 s (uniform 401^2: 7.7e-7 vs 4.7e-7 error; 201^2: 1.08e-5 vs 1.12e-5). ``dtype="float64"``
where accuracy needs more.

    >>> SolverSettings.preset("high").scheme
    'weno5'
    >>> SolverSettings.preset("ultra")
    Traceback (most recent call last):
    ...
    ValueError: unknown solver preset 'ultra' (expected one of: low, medium, high, reference)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from zenswarm.reach import kernels
from zenswarm.reach.grid import Grid
from zenswarm.reach.hamiltonian import get_hamiltonian
from zenswarm.reach.kernels import GHOST
from zenswarm.reach.upwind import get_scheme


@dataclass(frozen=True)
class SolverSettings:
    scheme: str = "weno5"
    hamiltonian: str = "lax_friedrichs"
    time_order: int = 3
    cfl: float = 0.75
    band: float | None = 24.0
    band_inside: float = 24.0
    tile: int = 8
    reinit_every: int = 0
    reinit_iterations: int = 4
    tube: bool = False
    dtype: str = "float32"
    own_steps: bool = True  # capture.py: between syncs each front takes its own CFL steps

    def __post_init__(self):
        get_scheme(self.scheme)
        get_hamiltonian(self.hamiltonian)
        if self.time_order not in (1, 2, 3):
            raise ValueError(f"time_order must be 1, 2 or 3, got {self.time_order!r}")
        if not 0 < self.cfl <= 1:
            raise ValueError(f"cfl must be in (0, 1], got {self.cfl!r}")
        if self.band is not None and (self.band < 4 or self.band_inside < 4):
            raise ValueError(f"band and band_inside must be at least 4 cells (the WENO5 stencil), "
                             f"got {self.band!r}, {self.band_inside!r}")
        if self.dtype not in ("float64", "float32"):
            raise ValueError(f"dtype must be 'float64' or 'float32', got {self.dtype!r}")
        if self.tile < 4:
            raise ValueError(f"tile must be at least 4 nodes, got {self.tile!r}")

    @classmethod
    def preset(cls, name: str, **overrides) -> "SolverSettings":
        """low: first order / Euler; medium: ENO2 / RK2; high: WENO5 / RK3 narrow band;
        reference: WENO5 / RK3 on the whole grid (hj_reachability's 'very_high')."""
        presets = {
            "low": dict(scheme="first", time_order=1),
            "medium": dict(scheme="eno2", time_order=2),
            "high": dict(scheme="weno5", time_order=3),
            "reference": dict(scheme="weno5", time_order=3, band=None),
        }
        if name not in presets:
            raise ValueError(f"unknown solver preset {name!r} (expected one of: {', '.join(presets)})")
        return cls(**{**presets[name], **overrides})

    def with_(self, **changes) -> "SolverSettings":
        return replace(self, **changes)


@dataclass(frozen=True, eq=False)
class Workspace:
    """The grid extended to whole tiles (extra nodes continue the lattice past ``hi``)."""

    grid: Grid
    wind: object
    settings: SolverSettings
    shape: tuple[int, int] = field(init=False)
    X: np.ndarray = field(init=False, repr=False)
    Y: np.ndarray = field(init=False, repr=False)
    wind_xy: tuple | None = field(init=False, repr=False)

    def __post_init__(self):
        nx, ny = self.grid.shape
        b = self.settings.tile
        shape = (nx, ny) if self.settings.band is None else (b * math.ceil(nx / b), b * math.ceil(ny / b))
        dx, dy = self.grid.spacing
        X, Y = np.meshgrid(self.grid.lo[0] + dx * np.arange(shape[0]), self.grid.lo[1] + dy * np.arange(shape[1]),
                           indexing="ij")
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "X", X)
        object.__setattr__(self, "Y", Y)
        steady = not (self.wind.is_uniform and not self.wind.is_constant)
        object.__setattr__(self, "wind_xy", self._sample(0.0) if steady else None)

    def _sample(self, t):
        if self.wind.is_uniform:
            w = self.wind.at(t)
            return float(w[0]), float(w[1])
        w = self.wind.velocity(np.stack([self.X, self.Y], axis=-1), t)
        dt = self.settings.dtype
        return np.ascontiguousarray(w[..., 0], dtype=dt), np.ascontiguousarray(w[..., 1], dtype=dt)

    def wind_at(self, t: float):
        return self.wind_xy if self.wind_xy is not None else self._sample(t)

    def crop(self, phi: np.ndarray) -> np.ndarray:
        return phi[: self.grid.shape[0], : self.grid.shape[1]]

    @property
    def clip(self) -> tuple[float, float]:
        """(lo, hi): phi is kept in [-band_inside h, band h] (upstream side wider: see the module doc)."""
        if self.settings.band is None:
            return -math.inf, math.inf
        h = min(self.grid.spacing)
        return -self.settings.band_inside * h, self.settings.band * h

    def clip_values(self, phi: np.ndarray, out=None) -> np.ndarray:
        lo, hi = self.clip
        return phi if math.isinf(hi) and out is None else np.clip(phi, lo, hi, out=out)


def cfl_step(ws: Workspace, speed, t: float) -> float:
    """Largest stable time step at time t (speed: scalar or array on the workspace)."""
    dx, dy = ws.grid.spacing
    wx, wy = ws.wind_at(t)
    c = np.max(speed)
    rate = (c + np.max(np.abs(wx))) / dx + (c + np.max(np.abs(wy))) / dy
    return float(ws.settings.cfl / rate)  # a Python float: a numpy float64 would promote float32 fronts


def _floors(ws: Workspace, phi: np.ndarray, floor):
    """Lower clip per front as an (m,) array: max(-band_inside h, floor_k)."""
    lo, _ = ws.clip
    if floor is None:
        return np.full(phi.shape[0], lo, dtype=phi.dtype)
    return np.maximum(lo, np.asarray(floor, dtype=phi.dtype).reshape(-1))


def _stack(phi, speed):
    """phi as (m, X, Y) and speed as a full (m, X, Y) array of phi's type (what the kernel reads)."""
    single = phi.ndim == 2
    phi = phi[None] if single else phi
    if phi.dtype.kind != "f":  # the kernels take float32 or float64 fronts
        phi = phi.astype(float)
    speeds = [speed] if single else list(speed)
    sp = np.empty(phi.shape, dtype=phi.dtype)
    for k, v in enumerate(speeds):
        sp[k] = v
    return single, phi, sp


def _padded(phi: np.ndarray) -> np.ndarray:
    """(m, X, Y) fronts copied into (m, X + 6, Y + 6) with linearly extrapolated ghosts."""
    m, nx, ny = phi.shape
    P = np.empty((m, nx + 2 * GHOST, ny + 2 * GHOST), dtype=phi.dtype)
    P[:, GHOST:-GHOST, GHOST:-GHOST] = phi
    kernels.fill_ghosts(P)
    return P


def _wind(ws: Workspace, t: float, dtype):
    """The wind at t as two full (X, Y) arrays for the kernel."""
    return tuple(np.full(ws.shape, w, dtype) if np.ndim(w) == 0 else np.asarray(w, dtype) for w in ws.wind_at(t))


def step(ws: Workspace, phi: np.ndarray, t: float, dt: float, speed, floor=None) -> np.ndarray:
    """One TVD-RK step (Shu-Osher form) of size dt for phi (X, Y) or a stack (m, X, Y) of fronts
    (``speed`` then a sequence of m speeds); returns the new phi (clipped to the band).

    Each stage is one compiled pass (``kernels.rk_stage``) over the tiles that are active at the
    start of the step. ``floor`` (one value per front, narrow band only) raises the band's lower clip
    to the front's flat bottom (see ``capture.flat_bottom``), so that the interior it covers is a
    plateau the band skips."""
    single, phi, sp = _stack(phi, speed)
    dt = float(dt)  # keep float32 fronts float32 (NEP 50: a numpy float64 scalar promotes them)
    if single and floor is not None:
        floor = [floor]
    s = ws.settings
    A = _padded(phi)
    m, nx, ny = phi.shape
    if s.band is None:
        runs = kernels.all_runs(m, nx, ny, s.tile)
    else:
        runs = kernels.active_runs(A, _floors(ws, phi, floor).astype(np.float64), float(ws.clip[1]), s.tile)
    typed = phi.dtype.type  # every scalar in the fronts' type (float32 stays float32 in the kernel)
    (dx, dy), dt_ = ws.grid.spacing, typed(dt)
    spacing = typed(1.0 / dx), typed(1.0 / dy), typed(12e-6 * dx * dx), typed(12e-6 * dy * dy)
    codes = kernels.SCHEME_CODES[s.scheme], kernels.HAMILTONIAN_CODES[s.hamiltonian], s.tube

    def stage(src, out, a, b, tt):  # out = a phi + b (src + dt L(src)) on the active runs
        wx, wy = _wind(ws, tt, phi.dtype)
        kernels.rk_stage(src, A, out, runs, s.tile, typed(a), typed(b), dt_, *spacing, sp, wx, wy, *codes)
        kernels.fill_ghosts(out)

    B = A.copy()  # inactive tiles keep phi in every stage (their right-hand side is 0)
    stage(A, B, 0.0, 1.0, t)
    new = B
    if s.time_order == 2:
        new = A.copy()
        stage(B, new, 0.5, 0.5, t + dt)
    elif s.time_order == 3:
        C = A.copy()
        stage(B, C, 0.75, 0.25, t + dt)
        stage(C, B, 1.0 / 3.0, 2.0 / 3.0, t + 0.5 * dt)
    new = new[:, GHOST:-GHOST, GHOST:-GHOST]
    if s.band is not None:
        np.clip(new, _floors(ws, new, floor).reshape(-1, 1, 1), ws.clip[1], out=new)
    return new[0] if single else new
