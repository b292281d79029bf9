r"""Time integration of the front equation phi_t + H(x, t, grad phi) = 0 (eqs. 126-128).

Pure functions over an explicit, frozen ``SolverSettings`` and a ``Workspace`` (the grid, extended
to whole tiles, and the wind sampled on it once when it does not depend on time):

- ``rhs``: -H of the chosen numerical Hamiltonian on the chosen upwind derivatives;
- ``step``: one TVD Runge-Kutta step (orders 1-3; Shu & Osher 1988) of size ``dt``;
- ``cfl_step``: the largest stable dt = CFL / max_x sum_i (c + |w_i|)/dx_i.

Narrow band (``band`` = half-width in cells, ``None`` = whole grid): the grid is cut into
``tile`` x ``tile`` blocks and only blocks within ``band`` cells of the front (plus the stencil's
3 ghost cells) are updated; phi is clipped to +-band*dx after every step, so blocks the front has
not reached hold a flat plateau of the right sign that the upwind scheme turns into a ramp as the
front arrives (Peng, Merriman, Osher, Zhao & Kang 1999). The zero level set -- all that the
capture test and the path backtracking read -- is unchanged to round-off by the band.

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

from zenswarm.games.reach.grid import Grid
from zenswarm.games.reach.hamiltonian import get_hamiltonian
from zenswarm.games.reach.upwind import GHOST, get_scheme, pad_linear


@dataclass(frozen=True)
class SolverSettings:
    scheme: str = "weno5"
    hamiltonian: str = "godunov"
    time_order: int = 3
    cfl: float = 0.75
    band: float | None = 10.0
    tile: int = 8
    reinit_every: int = 0
    reinit_iterations: int = 4
    tube: bool = False

    def __post_init__(self):
        get_scheme(self.scheme)
        get_hamiltonian(self.hamiltonian)
        if self.time_order not in (1, 2, 3):
            raise ValueError(f"time_order must be 1, 2 or 3, got {self.time_order!r}")
        if not 0 < self.cfl <= 1:
            raise ValueError(f"cfl must be in (0, 1], got {self.cfl!r}")
        if self.band is not None and self.band < 4:
            raise ValueError(f"band must be at least 4 cells (the WENO5 stencil), got {self.band!r}")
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
        return np.ascontiguousarray(w[..., 0]), np.ascontiguousarray(w[..., 1])

    def wind_at(self, t: float):
        return self.wind_xy if self.wind_xy is not None else self._sample(t)

    def crop(self, phi: np.ndarray) -> np.ndarray:
        return phi[: self.grid.shape[0], : self.grid.shape[1]]

    @property
    def clip(self) -> float:
        return math.inf if self.settings.band is None else self.settings.band * min(self.grid.spacing)


def cfl_step(ws: Workspace, speed, t: float) -> float:
    """Largest stable time step at time t (speed: scalar or array on the workspace)."""
    dx, dy = ws.grid.spacing
    wx, wy = ws.wind_at(t)
    c = np.max(speed)
    rate = (c + np.max(np.abs(wx))) / dx + (c + np.max(np.abs(wy))) / dy
    return ws.settings.cfl / rate


def _tiles(a: np.ndarray, b: int, halo: int) -> np.ndarray:
    """View of a halo-padded array as (nbx, nby, b + 2 halo, b + 2 halo) overlapping blocks."""
    nbx, nby = (a.shape[0] - 2 * halo) // b, (a.shape[1] - 2 * halo) // b
    s0, s1 = a.strides
    return as_strided(a, (nbx, nby, b + 2 * halo, b + 2 * halo), (b * s0, b * s1, s0, s1), writeable=False)


def _blocks(a: np.ndarray, b: int) -> np.ndarray:
    """(nx, ny) as (nbx, b, nby, b) (a view)."""
    return a.reshape(a.shape[0] // b, b, a.shape[1] // b, b)


def active_tiles(ws: Workspace, phi: np.ndarray):
    """Indices (ti, tj) of the tiles whose values or ghost ring come within the band of the front."""
    b = ws.settings.tile
    halo = _tiles(pad_linear(np.abs(phi)), b, GHOST)
    near = halo.min(axis=(2, 3)) < ws.clip * (1.0 - 1e-9)
    return np.nonzero(near)


def _hamiltonian(settings, P, dx, dy, speed, wx, wy):
    scheme, ham = get_scheme(settings.scheme), get_hamiltonian(settings.hamiltonian)
    pxm, pxp = scheme(P, dx, -2)
    pym, pyp = scheme(P, dy, -1)
    h = ham(pxm, pxp, pym, pyp, speed, wx, wy)
    if settings.tube:
        np.maximum(h, 0.0, out=h)
    return h


def _gather(value, ti, tj, b):
    return value if np.ndim(value) == 0 else _blocks(value, b)[ti, :, tj, :]


def rhs(ws: Workspace, phi: np.ndarray, t: float, speed, active=None, chunk: int = 96) -> np.ndarray:
    """d phi / dt = -H, evaluated on the whole workspace or on the ``active`` tiles only."""
    settings = ws.settings
    dx, dy = ws.grid.spacing
    wx, wy = ws.wind_at(t)
    P = pad_linear(phi)
    out = np.zeros_like(phi)
    if settings.band is None:  # whole grid, in row chunks that stay in cache
        rows = max(8, chunk // 2)
        for r in range(0, phi.shape[0], rows):
            sl = slice(r, min(r + rows, phi.shape[0]))
            sub = P[r: sl.stop + 2 * GHOST]
            out[sl] = -_hamiltonian(settings, sub, dx, dy, *(v if np.ndim(v) == 0 else v[sl] for v in (speed, wx, wy)))
        return out
    b = settings.tile
    ti, tj = active
    view = _tiles(P, b, GHOST)
    blocks = _blocks(out, b)
    for k in range(0, len(ti), chunk):
        a, c = ti[k: k + chunk], tj[k: k + chunk]
        patch = view[a, c]
        h = _hamiltonian(settings, patch, dx, dy, _gather(speed, a, c, b), _gather(wx, a, c, b), _gather(wy, a, c, b))
        blocks[a, :, c, :] = -h
    return out


def step(ws: Workspace, phi: np.ndarray, t: float, dt: float, speed) -> np.ndarray:
    """One TVD-RK step (Shu-Osher form) of size dt; returns the new phi (clipped to the band)."""
    active = None if ws.settings.band is None else active_tiles(ws, phi)
    order = ws.settings.time_order
    p1 = phi + dt * rhs(ws, phi, t, speed, active)
    if order == 1:
        new = p1
    elif order == 2:
        new = 0.5 * (phi + p1 + dt * rhs(ws, p1, t + dt, speed, active))
    else:
        p2 = 0.75 * phi + 0.25 * (p1 + dt * rhs(ws, p1, t + dt, speed, active))
        new = phi / 3.0 + (2.0 / 3.0) * (p2 + dt * rhs(ws, p2, t + 0.5 * dt, speed, active))
    if ws.settings.band is not None:
        np.clip(new, -ws.clip, ws.clip, out=new)
    return new
