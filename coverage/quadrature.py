"""Gaussian quadrature rules on triangles and segments (the compiled kernels apply them adaptively).

Triangles use the collapsed (Duffy) tensor Gauss-Legendre rule: the unit square (u, v) maps onto
the reference triangle by xi = u, eta = (1 - u) v with Jacobian (1 - u), so n x n Gauss-Legendre
points integrate polynomials of total degree 2n - 2 exactly on a triangle. Segments use plain
Gauss-Legendre (``numpy.polynomial.legendre.leggauss``).

Adaptivity lives in ``coverage.kernels``: every triangle (segment) is integrated by a high and a low
order rule; the difference estimates the low rule's error, so it bounds the high rule's error
generously. Pieces whose estimate exceeds their share of the tolerance are split in four (two).
``fixed_rule_points`` (a fixed rule on a uniformly refined fan) is what the benchmark's reference uses.

    >>> coef, w = triangle_rule(4)
    >>> x, y = coef[:, 0], coef[:, 1]
    >>> bool(np.isclose(w.sum(), 0.5, rtol=1e-15)), bool(np.isclose(w @ (x ** 3 * y ** 3), 1 / 1120, rtol=1e-13))
    (True, True)
    >>> x, w = segment_rule(3)
    >>> bool(np.isclose(w @ x ** 5, 1 / 6, rtol=1e-14))          # degree 2n - 1 = 5: exact
    True
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

__all__ = ["triangle_rule", "segment_rule", "fan_triangles", "fixed_rule_points", "split4", "TRI_ORDERS",
           "TRI_ORDERS_HIGH", "SEG_ORDERS"]

#: (high, low) points per direction of the collapsed rules, tried in turn on a triangle before it is
#: split: 100 + 49, then 196 + 144 points (high rules exact to total degree 18 and 26). Measured
#: (compiled, tol 1e-8 and 1e-10): (10, 7) alone is fastest on small cells (the benchmark's, ~34 us
#: for the area integrals) but 2-4x slower than (14, 12) on cells wide against the Gaussians (the
#: shipped scenario's 12 cells, 110-145 us against 33-43 us); the pair of pairs takes the better of both.
TRI_ORDERS = (10, 7)
TRI_ORDERS_HIGH = (14, 12)
#: (high, low) Gauss-Legendre points per segment
SEG_ORDERS = (12, 8)


@lru_cache(maxsize=None)
def segment_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


@lru_cache(maxsize=None)
def triangle_rule(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Collapsed Gauss-Legendre rule on the reference triangle (0,0),(1,0),(0,1).

    Returns barycentric-like coefficients (N, 2) = (xi, eta) and weights (N,) summing to 1/2.
    """
    x, w = segment_rule(n)
    u, v = np.meshgrid(x, x, indexing="ij")
    wu, wv = np.meshgrid(w, w, indexing="ij")
    xi, eta = u.ravel(), ((1 - u) * v).ravel()
    weights = (wu * wv * (1 - u)).ravel()
    return np.stack([xi, eta], axis=1), weights


def fan_triangles(polygon: np.ndarray) -> np.ndarray:
    """(v - 2, 3, 2) triangles fanning from vertex 0 of a convex CCW polygon (fewest triangles)."""
    v = len(polygon)
    return np.stack([np.broadcast_to(polygon[0], (v - 2, 2)), polygon[1:-1], polygon[2:]], axis=1)


def fixed_rule_points(tris: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature points (T*N, 2) and weights (T, N) scaled by each triangle's Jacobian."""
    coef, w = triangle_rule(n)
    a = tris[:, 0]
    e1, e2 = tris[:, 1] - a, tris[:, 2] - a
    pts = a[:, None, :] + coef[None, :, :1] * e1[:, None, :] + coef[None, :, 1:] * e2[:, None, :]
    jac = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])      # = 2 |T|
    return pts.reshape(-1, 2), jac[:, None] * w[None, :]


def split4(tris: np.ndarray) -> np.ndarray:
    """Each triangle (T, 3, 2) into its four midpoint children (4T, 3, 2)."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    return np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
