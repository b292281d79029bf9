"""Region-keyed subscriptions: which grid regions an agent must hear to compute a correct cell.

The domain's bounding box is cut into square regions of side ``size``; an agent publishes under
its own region and subscribes to every region that meets the disk of radius 2 R around it, R its
cell radius (the largest distance from p_i to its cell's vertices). Any agent whose bisector can
cut the cell lies within 2 R, so the cell is exact. A cell computed from fewer neighbours is larger,
so its R over-estimates the true one and the rule stays safe; when the subscribed set does not cover
the disk the agent widens it (and until then ``covers`` says the cell may be wrong).

    >>> g = RegionGrid((0.0, 0.0), (1.0, 1.0), 0.25)
    >>> g.shape, g.region_of((0.3, 0.9)), g.region_of((1.0, 1.0))
    ((4, 4), (1, 3), (3, 3))
    >>> sorted(g.regions_in_disk((0.1, 0.1), 0.2))
    [(0, 0), (0, 1), (1, 0)]
    >>> len(g.regions_in_disk((0.5, 0.5), 5.0)) == 16
    True
    >>> g.covers(g.regions_in_disk((0.5, 0.5), 0.3), (0.5, 0.5), 0.3), g.covers({(1, 1)}, (0.5, 0.5), 0.3)
    (True, False)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class RegionGrid:
    lo: tuple[float, float]
    hi: tuple[float, float]
    size: float

    @staticmethod
    def for_domain(polygon, size: float) -> RegionGrid:
        poly = np.asarray(polygon, dtype=float)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        return RegionGrid((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), float(size))

    @property
    def shape(self) -> tuple[int, int]:
        return (max(1, math.ceil((self.hi[0] - self.lo[0]) / self.size - 1e-9)),
                max(1, math.ceil((self.hi[1] - self.lo[1]) / self.size - 1e-9)))

    def region_of(self, p) -> tuple[int, int]:
        nx, ny = self.shape
        ix = int(np.clip(math.floor((p[0] - self.lo[0]) / self.size), 0, nx - 1))
        iy = int(np.clip(math.floor((p[1] - self.lo[1]) / self.size), 0, ny - 1))
        return ix, iy

    def all(self) -> set[tuple[int, int]]:
        nx, ny = self.shape
        return {(i, j) for i in range(nx) for j in range(ny)}

    def _box(self, r: tuple[int, int]) -> tuple[float, float, float, float]:
        x0, y0 = self.lo[0] + r[0] * self.size, self.lo[1] + r[1] * self.size
        nx, ny = self.shape
        x1 = self.hi[0] if r[0] == nx - 1 else x0 + self.size
        y1 = self.hi[1] if r[1] == ny - 1 else y0 + self.size
        return x0, y0, x1, y1

    def regions_in_disk(self, center, radius: float) -> set[tuple[int, int]]:
        """Every region whose box meets the closed disk (nearest-point test)."""
        out = set()
        for r in self.all():
            x0, y0, x1, y1 = self._box(r)
            dx = max(x0 - center[0], 0.0, center[0] - x1)
            dy = max(y0 - center[1], 0.0, center[1] - y1)
            if dx * dx + dy * dy <= radius * radius:
                out.add(r)
        return out

    def covers(self, regions: set[tuple[int, int]], center, radius: float) -> bool:
        """True if ``regions`` include every region the disk meets (domain outside the grid is empty)."""
        return self.regions_in_disk(center, radius) <= set(regions)
