"""A uniform 2-D grid on a box: node coordinates, spacing and local interpolation.

Nodes include both ends of each axis (n nodes, n - 1 cells), indexed ``[i, j]`` with i along x.

    >>> g = Grid.box((-1.0, 1.0), (-2.0, 2.0), 9)
    >>> g.spacing, g.shape
    ((0.25, 0.5), (9, 9))
    >>> float(g.interpolate(g.x[:, None] + 0 * g.y, [[0.25, 0.3]])[0])
    0.25
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zenswarm.core.errors import ZenswarmError


@dataclass(frozen=True, eq=False)
class Grid:
    lo: tuple[float, float]
    hi: tuple[float, float]
    shape: tuple[int, int]
    x: np.ndarray = field(init=False, repr=False)
    y: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        lo, hi = tuple(map(float, self.lo)), tuple(map(float, self.hi))
        shape = tuple(int(n) for n in self.shape)
        if len(lo) != 2 or len(hi) != 2 or len(shape) != 2:
            raise ZenswarmError("grid: lo, hi and shape need two entries each")
        if not all(h > l for l, h in zip(lo, hi)):
            raise ZenswarmError(f"grid: every hi must exceed lo, got lo={lo} hi={hi}")
        if min(shape) < 9:
            raise ZenswarmError(f"grid: need at least 9 nodes per axis, got {shape}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)
        object.__setattr__(self, "shape", shape)
        object.__setattr__(self, "x", np.linspace(lo[0], hi[0], shape[0]))
        object.__setattr__(self, "y", np.linspace(lo[1], hi[1], shape[1]))

    @classmethod
    def box(cls, xrange, yrange, n: int) -> "Grid":
        return cls((xrange[0], yrange[0]), (xrange[1], yrange[1]), (n, n))

    @property
    def spacing(self) -> tuple[float, float]:
        return ((self.hi[0] - self.lo[0]) / (self.shape[0] - 1), (self.hi[1] - self.lo[1]) / (self.shape[1] - 1))

    @property
    def states(self) -> np.ndarray:
        """(nx, ny, 2) node coordinates."""
        X, Y = np.meshgrid(self.x, self.y, indexing="ij")
        return np.stack([X, Y], axis=-1)

    def contains(self, p, margin: float = 0.0) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= np.array(self.lo) + margin) and np.all(p <= np.array(self.hi) - margin))

    def _cell(self, points):
        points = np.atleast_2d(np.asarray(points, dtype=float))
        dx, dy = self.spacing
        fx = np.clip((points[:, 0] - self.lo[0]) / dx, 0.0, self.shape[0] - 1 - 1e-9)
        fy = np.clip((points[:, 1] - self.lo[1]) / dy, 0.0, self.shape[1] - 1 - 1e-9)
        i, j = np.floor(fx).astype(int), np.floor(fy).astype(int)
        return i, j, fx - i, fy - j

    def interpolate(self, values: np.ndarray, points) -> np.ndarray:
        """Bilinear interpolation of node values at (m, 2) points (clamped to the box)."""
        i, j, a, b = self._cell(points)
        v = values
        return ((1 - a) * (1 - b) * v[i, j] + a * (1 - b) * v[i + 1, j]
                + (1 - a) * b * v[i, j + 1] + a * b * v[i + 1, j + 1])

    def gradient_at(self, values: np.ndarray, points) -> np.ndarray:
        """(m, 2) gradient at points: central differences at the 4 surrounding nodes, bilinearly blended."""
        i, j, a, b = self._cell(points)
        dx, dy = self.spacing
        nx, ny = self.shape
        out = np.zeros((len(i), 2))
        for di, dj, wgt in ((0, 0, (1 - a) * (1 - b)), (1, 0, a * (1 - b)), (0, 1, (1 - a) * b), (1, 1, a * b)):
            ii, jj = i + di, j + dj
            ip, im = np.minimum(ii + 1, nx - 1), np.maximum(ii - 1, 0)
            jp, jm = np.minimum(jj + 1, ny - 1), np.maximum(jj - 1, 0)
            gx = (values[ip, jj] - values[im, jj]) / ((ip - im) * dx)
            gy = (values[ii, jp] - values[ii, jm]) / ((jp - jm) * dy)
            out += wgt[:, None] * np.stack([gx, gy], axis=-1)
        return out
