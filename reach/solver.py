r"""Time integration of the front equation phi_t + H(x, t, grad phi) = 0 (eqs. 126-128).

Pure functions over an explicit, frozen ``SolverSettings`` and a ``Workspace`` (the grid, extended
to whole tiles, and the wind sampled on it once when it does not depend on time):

- ``rhs``: -H of the chosen numerical Hamiltonian on the chosen upwind derivatives;
- ``step``: one TVD Runge-Kutta step (orders 1-3; Shu & Osher 1988) of size ``dt``;
- ``cfl_step``: the largest stable dt = CFL / max_x sum_i (c + |w_i|)/dx_i.

Narrow band (``band`` = half-width ahead of the front in cells, ``None`` = whole grid): the grid is
cut into ``tile`` x ``tile`` blocks and only blocks within the band (plus the stencil's 3 ghost
cells) are updated; phi is clipped to [-band_inside h, band h] after every step -- and, in the
capture solve, each front to just above its flat bottom (capture.flat_bottom) -- so blocks the front
has not reached, and blocks it has left behind, hold flat plateaus that the upwind scheme turns into
a ramp as the front arrives (Peng, Merriman, Osher, Zhao & Kang 1999). The clips are kinks in phi
that travel with the front; their WENO5 leakage accumulates over the O(1/h) steps (uniform wind,
401^2, float32: TTC error 2.7e-6 with 24 cells inside / 12 ahead, 2.0e-7 with 24 / 24; 201^2:
2.8e-5 at 12 ahead, 1.2e-5 at 24, the same as the whole grid) -- hence 24 / 24 by default. When the
band covers more than ``WHOLE_GRID_ABOVE`` of the tiles (coarse grids, late in the game) the step
runs on the whole grid instead. The zero level set -- all that the capture test and the path
backtracking read -- moves by far less than the scheme's error.

Fronts are float32 by default: the kernel's numpy passes are about 2x faster than in float64, and
the time to capture moves by under 1e-7 s (uniform 401^2: 1.8e-7 vs 1.3e-7 error; 201^2 the same
to 1e-8).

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
from numpy.lib.stride_tricks import as_strided

from zenswarm.reach.grid import Grid
from zenswarm.reach.hamiltonian import get_hamiltonian, lax_friedrichs_mean_jump
from zenswarm.reach.upwind import GHOST, get_scheme, pad_linear, weno5_mean_jump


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


#: bytes of one front array per chunk of work (whole-grid rows or a batch of tiles): about 128 kB,
#: so that the kernel's ~20 live temporaries stay in a 2 MB L2 cache (measured on 101^2-401^2:
#: 20-30% faster than 384 kB chunks, and fewer numpy calls than smaller ones)
CHUNK_BYTES = 131072
#: the band is dropped for the whole grid above this fraction of active tiles (a tile costs about
#: 1.3x per node: its ghost ring and the gather/scatter)
WHOLE_GRID_ABOVE = 0.75


def cfl_step(ws: Workspace, speed, t: float) -> float:
    """Largest stable time step at time t (speed: scalar or array on the workspace)."""
    dx, dy = ws.grid.spacing
    wx, wy = ws.wind_at(t)
    c = np.max(speed)
    rate = (c + np.max(np.abs(wx))) / dx + (c + np.max(np.abs(wy))) / dy
    return float(ws.settings.cfl / rate)  # a Python float: a numpy float64 would promote float32 fronts


def _tiles(a: np.ndarray, b: int, halo: int) -> np.ndarray:
    """View of halo-padded (m, X, Y) as (m, nbx, nby, b + 2 halo, b + 2 halo) overlapping blocks."""
    m, nbx, nby = a.shape[0], (a.shape[1] - 2 * halo) // b, (a.shape[2] - 2 * halo) // b
    s, s0, s1 = a.strides
    return as_strided(a, (m, nbx, nby, b + 2 * halo, b + 2 * halo), (s, b * s0, b * s1, s0, s1), writeable=False)


def _blocks(a: np.ndarray, b: int) -> np.ndarray:
    """(..., nx, ny) as (..., nbx, b, nby, b) (a view)."""
    return a.reshape(a.shape[:-2] + (a.shape[-2] // b, b, a.shape[-1] // b, b))


def _floors(ws: Workspace, phi: np.ndarray, floor):
    """Lower clip per front as an (m, 1, 1) array: max(-band_inside h, floor_k)."""
    lo, _ = ws.clip
    if floor is None:
        return np.full((phi.shape[0], 1, 1), lo, dtype=phi.dtype)
    return np.maximum(lo, np.asarray(floor, dtype=phi.dtype).reshape(-1, 1, 1))


def active_tiles(ws: Workspace, phi: np.ndarray, floor=None):
    """Indices (front, ti, tj) of the tiles whose values or ghost ring come within the band of the front."""
    b = ws.settings.tile
    _, hi = ws.clip
    lo = _floors(ws, phi, floor)
    P = pad_linear(phi)
    free = np.ascontiguousarray((P > lo * (1.0 - 1e-9)) & (P < hi * (1.0 - 1e-9)))
    return np.nonzero(_tiles(free, b, GHOST).any(axis=(3, 4)))


FUSED = True


def _hamiltonian(settings, P, dx, dy, speed, wx, wy):
    if FUSED and settings.scheme == "weno5" and settings.hamiltonian == "lax_friedrichs":  # fused: fewer array passes
        px, jx = weno5_mean_jump(P, dx, -2)
        py, jy = weno5_mean_jump(P, dy, -1)
        h = lax_friedrichs_mean_jump(px, jx, py, jy, speed, wx, wy)
    else:
        scheme, ham = get_scheme(settings.scheme), get_hamiltonian(settings.hamiltonian)
        pxm, pxp = scheme(P, dx, -2)
        pym, pyp = scheme(P, dy, -1)
        h = ham(pxm, pxp, pym, pyp, speed, wx, wy)
    if settings.tube:
        np.maximum(h, 0.0, out=h)
    return h


def _stack(phi, speed):
    """phi as (m, X, Y) and speed as an (m, 1, 1) or (m, X, Y) array."""
    single = phi.ndim == 2
    phi = phi[None] if single else phi
    speeds = [speed] if single else list(speed)
    if all(np.ndim(v) == 0 for v in speeds):
        sp = np.array(speeds, dtype=phi.dtype).reshape(-1, 1, 1)
    else:
        sp = np.stack([np.broadcast_to(np.asarray(v, phi.dtype), phi.shape[1:]) for v in speeds])
    return single, phi, sp


def rhs(ws: Workspace, phi: np.ndarray, t: float, speed, active=None) -> np.ndarray:
    """d phi / dt = -H for phi (X, Y) or a stack of fronts (m, X, Y) sharing the wind (speed per front)."""
    single, phi, sp = _stack(phi, speed)
    out = _rhs(ws, phi, t, sp, active)
    return out[0] if single else out


def _rhs(ws, phi, t, sp, active):
    settings = ws.settings
    dx, dy = ws.grid.spacing
    wx, wy = ws.wind_at(t)
    P = pad_linear(phi)
    out = np.zeros_like(phi)
    nodes = CHUNK_BYTES // phi.itemsize
    if active is None:  # whole grid, in chunks of rows
        rows = max(8, nodes // (phi.shape[0] * phi.shape[2]))
        for r in range(0, phi.shape[1], rows):
            sl = slice(r, min(r + rows, phi.shape[1]))
            sub = P[:, r: sl.stop + 2 * GHOST]
            cut = lambda v: v if np.ndim(v) == 0 or v.shape[-2] == 1 else v[..., sl, :]  # noqa: E731
            out[:, sl] = -_hamiltonian(settings, sub, dx, dy, cut(sp), cut(wx), cut(wy))
        return out
    b = settings.tile
    f, ti, tj = active
    view = _tiles(P, b, GHOST)
    blocks = _blocks(out, b)
    sp_blocks = None if sp.shape[-1] == 1 else _blocks(sp, b)
    w_blocks = [None if np.ndim(w) == 0 else _blocks(w, b) for w in (wx, wy)]
    chunk = max(16, nodes // b ** 2)
    for k in range(0, len(ti), chunk):
        a, c, m = ti[k: k + chunk], tj[k: k + chunk], f[k: k + chunk]
        patch = view[m, a, c]
        speed = sp[m] if sp_blocks is None else sp_blocks[m, a, :, c, :]
        wxs, wys = (w if wb is None else wb[a, :, c, :] for w, wb in zip((wx, wy), w_blocks))
        blocks[m, a, :, c, :] = -_hamiltonian(settings, patch, dx, dy, speed, wxs, wys)
    return out


def step(ws: Workspace, phi: np.ndarray, t: float, dt: float, speed, floor=None) -> np.ndarray:
    """One TVD-RK step (Shu-Osher form) of size dt for phi (X, Y) or a stack (m, X, Y) of fronts
    (``speed`` then a sequence of m speeds); returns the new phi (clipped to the band).

    ``floor`` (one value per front, narrow band only) raises the band's lower clip to the front's
    flat bottom (see ``flat_bottom``), so that the interior it covers is a plateau the band skips."""
    single, phi, sp = _stack(phi, speed)
    dt = float(dt)  # keep float32 fronts float32 (NEP 50: a numpy float64 scalar promotes them)
    if single and floor is not None:
        floor = [floor]
    active = None if ws.settings.band is None else active_tiles(ws, phi, floor)
    if active is not None and len(active[0]) > WHOLE_GRID_ABOVE * phi.size / ws.settings.tile ** 2:
        active = None  # the band covers most tiles: the whole grid is cheaper (no ghost overhead)
    order = ws.settings.time_order
    L = lambda p, tt: _rhs(ws, p, tt, sp, active)  # noqa: E731
    p1 = phi + dt * L(phi, t)
    if order == 1:
        new = p1
    elif order == 2:
        new = 0.5 * (phi + p1 + dt * L(p1, t + dt))
    else:
        p2 = 0.75 * phi + 0.25 * (p1 + dt * L(p1, t + dt))
        new = phi / 3.0 + (2.0 / 3.0) * (p2 + dt * L(p2, t + 0.5 * dt))
    if ws.settings.band is not None:
        np.clip(new, _floors(ws, new, floor), ws.clip[1], out=new)
    return new[0] if single else new
