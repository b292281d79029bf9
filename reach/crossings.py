r"""Sub-cell points of a front and the largest value of another level-set function on them.

The capture test needs  max_{X in front of R_E} phi_P(X)  to better than the grid spacing. The
front's points are where phi_E changes sign along grid edges, located by a cubic (4-node Lagrange)
interpolant and two Newton steps from the linear guess (error O(h^4) instead of O(h^2)); phi_P is
read with the same cubic along the edge. The discrete maximum over those points is then refined by
a least-squares parabola along the front's tangent through the points within 1.75 cells, so the
sampling of the curve (points about a cell apart) does not bias the maximum by O(h^2).

    >>> import numpy as np
    >>> from zenswarm.reach.grid import Grid
    >>> g = Grid.box((-2, 2), (-2, 2), 41)
    >>> X, Y = g.states[..., 0], g.states[..., 1]
    >>> value, point = max_on_front(g, np.hypot(X, Y) - 1.0, X)   # max of x on the unit circle
    >>> round(value, 4), np.round(point, 4).tolist()
    (1.0, [1.0, 0.0])
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.reach.grid import Grid


def _weights(s):
    return (-s * (s - 1) * (s - 2) / 6, (s + 1) * (s - 1) * (s - 2) / 2, -(s + 1) * s * (s - 2) / 2, (s + 1) * s * (s - 1) / 6)


def _dweights(s):
    return (-(3 * s * s - 6 * s + 2) / 6, (3 * s * s - 4 * s - 1) / 2, -(3 * s * s - 2 * s - 2) / 2, (3 * s * s - 1) / 6)


def front_points(grid: Grid, phi: np.ndarray, other: np.ndarray):
    """(points (m, 2), values of ``other`` there) where ``phi`` crosses zero along grid edges."""
    pts, vals = [], []
    dx, dy = grid.spacing
    for axis in (0, 1):
        f = phi if axis == 0 else phi.T
        g = other if axis == 0 else other.T
        n = f.shape[0]
        i, j = np.nonzero((f[:-1] <= 0) != (f[1:] <= 0))
        if i.size == 0:
            continue
        f0, f1 = f[i, j], f[i + 1, j]
        s = f0 / (f0 - f1)
        im, ip = np.maximum(i - 1, 0), np.minimum(i + 2, n - 1)
        cubic = (i >= 1) & (i + 2 <= n - 1)
        fm, fp = f[im, j], f[ip, j]
        for _ in range(2):
            w, dw = _weights(s), _dweights(s)
            p = w[0] * fm + w[1] * f0 + w[2] * f1 + w[3] * fp
            dp = dw[0] * fm + dw[1] * f0 + dw[2] * f1 + dw[3] * fp
            step = np.where(cubic & (np.abs(dp) > 1e-300), p / np.where(dp == 0, 1.0, dp), 0.0)
            s = np.clip(s - step, 0.0, 1.0)
        w = _weights(s)
        lin = g[i, j] + s * (g[i + 1, j] - g[i, j])
        cub = w[0] * g[im, j] + w[1] * g[i, j] + w[2] * g[i + 1, j] + w[3] * g[ip, j]
        vals.append(np.where(cubic, cub, lin))
        if axis == 0:
            pts.append(np.stack([grid.x[i] + s * dx, grid.y[j]], axis=-1))
        else:  # transposed: i runs along y
            pts.append(np.stack([grid.x[j], grid.y[i] + s * dy], axis=-1))
    if not pts:
        return np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(pts), np.concatenate(vals)


def max_on_front(grid: Grid, phi: np.ndarray, other: np.ndarray) -> tuple[float, np.ndarray | None]:
    """Largest value of ``other`` on the zero level set of ``phi``, and where (None if no front)."""
    pts, vals = front_points(grid, phi, other)
    if vals.size == 0:
        return -math.inf, None
    k = int(np.argmax(vals))
    p, best = pts[k], float(vals[k])
    h = max(grid.spacing)
    near = np.linalg.norm(pts - p, axis=1) < 1.75 * h
    if near.sum() < 3:
        return best, p
    normal = grid.gradient_at(phi, p[None])[0]
    norm = np.linalg.norm(normal)
    if norm == 0:
        return best, p
    tangent = np.array([-normal[1], normal[0]]) / norm
    s = (pts[near] - p) @ tangent
    if np.ptp(s) < 0.5 * h:
        return best, p
    a, b, c = np.polyfit(s, vals[near], 2)
    if a >= 0:
        return best, p
    s_star = -b / (2 * a)
    if abs(s_star) > 1.5 * h:
        return best, p
    return float(max(best, c - b * b / (4 * a))), p + s_star * tangent
