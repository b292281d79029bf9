"""What the live view shows, computed without any renderer: cells, centroids, heat map, contours.

Coordinates are mapped to a pixel frame (y down, ``scale`` pixels per metre) so the density image and
the vector layers line up in any 2-D viewer.

    >>> import numpy as np
    >>> from zenswarm.core.density import Density
    >>> px = PixelFrame.for_domain([[0, 0], [1, 0], [1, 1], [0, 1]], scale=100)
    >>> px.to_px([[0.0, 0.0], [1.0, 1.0]]).tolist()
    [[0.0, 100.0], [100.0, 0.0]]
    >>> m = frame_model([[0, 0], [1, 0], [1, 1], [0, 1]], np.array([[0.25, 0.5], [0.75, 0.5]]), Density(1.0), 0.0)
    >>> [len(c) for c in m.cells], np.round(m.centroids, 6).tolist(), round(m.centroid_error, 6)
    ([4, 4], [[0.25, 0.5], [0.75, 0.5]], 0.0)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.core.density import Density
from zenswarm.coverage.integrals import stacked_quantities


@dataclass(frozen=True)
class PixelFrame:
    lo: np.ndarray
    hi: np.ndarray
    scale: float

    @staticmethod
    def for_domain(polygon, scale: float = 400.0) -> PixelFrame:
        p = np.asarray(polygon, dtype=float)
        return PixelFrame(p.min(axis=0), p.max(axis=0), float(scale))

    @property
    def size(self) -> tuple[int, int]:
        w, h = (self.hi - self.lo) * self.scale
        return int(round(w)), int(round(h))

    def to_px(self, xy) -> np.ndarray:
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        return np.column_stack([(xy[:, 0] - self.lo[0]) * self.scale, (self.hi[1] - xy[:, 1]) * self.scale])


@dataclass(frozen=True)
class FrameModel:
    positions: np.ndarray          # (n, 2) metres
    cells: list[np.ndarray]        # closed polygons, metres
    centroids: np.ndarray          # (n, 2)
    centroid_error: float
    cost: float


def frame_model(domain, positions: np.ndarray, density: Density, t: float, tol: float = 1e-6) -> FrameModel:
    # the stacked arrays as they come from the compiled kernel: per-agent LocalQuantities objects
    # (global_quantities) cost a third of a 1,000-robot scene and the view needs none of their blocks
    s = stacked_quantities(domain, positions, density, t, tol)
    cells = [s.verts[i, :k] for i, k in enumerate(s.nverts.tolist())]
    return FrameModel(s.positions, cells, s.centroid, float(np.sqrt(((s.positions - s.centroid) ** 2).sum())),
                      float(s.cost.sum()))


def heat_map(frame: PixelFrame, density: Density, t: float, resolution: int = 96) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(phi image with row 0 at the top, x grid, y grid) on ``resolution`` columns."""
    w, h = frame.size
    nx = resolution
    ny = max(2, int(round(resolution * h / max(w, 1))))
    xs = np.linspace(frame.lo[0], frame.hi[0], nx)
    ys = np.linspace(frame.hi[1], frame.lo[1], ny)
    X, Y = np.meshgrid(xs, ys)
    phi = density.phi(np.stack([X, Y], axis=-1), t)
    return phi, xs, ys


def contours(phi: np.ndarray, xs: np.ndarray, ys: np.ndarray, levels: int = 5) -> list[np.ndarray]:
    """Iso-lines of phi (metres) at evenly spaced levels between its min and max (contourpy)."""
    import contourpy

    gen = contourpy.contour_generator(xs, ys, phi)
    lo, hi = float(phi.min()), float(phi.max())
    out = []
    for level in np.linspace(lo, hi, levels + 2)[1:-1]:
        out.extend(line for line in gen.lines(level) if len(line) > 1)
    return out
