"""Gaussian quadrature on polygons (fan of triangles) and on segments, adaptive to a tolerance.

Triangles use the collapsed (Duffy) tensor Gauss-Legendre rule: the unit square (u, v) maps onto
the reference triangle by xi = u, eta = (1 - u) v with Jacobian (1 - u), so n x n Gauss-Legendre
points integrate polynomials of total degree 2n - 2 exactly on a triangle. Segments use plain
Gauss-Legendre (``numpy.polynomial.legendre.leggauss``).

Adaptivity: every active triangle (segment) is integrated in one numpy call by a high and a low
order rule; the difference estimates the low rule's error, so it bounds the high rule's error
generously. Pieces whose estimate exceeds their share of the tolerance are split in four (two)
and tried again; the result is the sum of the high-rule values of accepted pieces.

    >>> tri = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
    >>> total, info = integrate_triangles(tri, lambda q: np.stack([q[:, 0] ** 5, np.exp(q[:, 1])], 1), 1e-12)
    >>> np.allclose(total, [1 / 42, np.e - 2], rtol=1e-13, atol=0), info["triangles"]
    (True, 1)
    >>> seg = np.array([[[0.0, 0.0], [2.0, 0.0]]])
    >>> integrate_segments(seg, lambda q: np.cos(q[:, :1]), np.ones((1, 1)), 1e-13).round(12).tolist()
    [[0.909297426826]]
"""

from __future__ import annotations

import logging
from functools import lru_cache
from typing import Callable

import numpy as np

log = logging.getLogger(__name__)

__all__ = ["triangle_rule", "segment_rule", "fan_triangles", "integrate_triangles", "integrate_segments",
           "TRI_ORDERS", "SEG_ORDERS", "MAX_LEVEL"]

#: (high, low) points per direction of the collapsed rule: 144 and 64 points per triangle (the
#: high rule is exact to total degree 22; measured fastest at 1e-8..1e-10, see benchmarks/)
TRI_ORDERS = (12, 8)
#: (high, low) Gauss-Legendre points per segment
SEG_ORDERS = (12, 8)
#: at most this many halvings of a triangle or segment; beyond it the result is kept with a warning
MAX_LEVEL = 10
#: a piece whose error estimate is below this (relative to the scales) is accepted: round-off level
ROUNDOFF = 1e-15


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


@lru_cache(maxsize=None)
def _pair_rule(nh: int, nl: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Both rules' points stacked (Nh + Nl, 2) and a (2, Nh + Nl) weight matrix: one evaluation call."""
    ch, wh = triangle_rule(nh)
    cl, wl = triangle_rule(nl)
    weights = np.zeros((2, len(wh) + len(wl)))
    weights[0, : len(wh)] = wh
    weights[1, len(wh):] = wl
    return np.concatenate([ch, cl]), weights, len(wh)


def _tri_points(tris: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadrature points (T*N, 2) and weights (T, N) scaled by each triangle's Jacobian."""
    coef, w = triangle_rule(n)
    a = tris[:, 0]
    e1, e2 = tris[:, 1] - a, tris[:, 2] - a
    pts = a[:, None, :] + coef[None, :, :1] * e1[:, None, :] + coef[None, :, 1:] * e2[:, None, :]
    jac = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])      # = 2 |T|
    return pts.reshape(-1, 2), jac[:, None] * w[None, :]


def _split4(tris: np.ndarray) -> np.ndarray:
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
    return np.concatenate([np.stack(t, axis=1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])


def integrate_triangles(tris: np.ndarray, f: Callable[[np.ndarray], np.ndarray], tol: float,
                        scale: Callable[[np.ndarray], np.ndarray] | None = None,
                        orders: tuple[int, int] = TRI_ORDERS) -> tuple[np.ndarray, dict]:
    """Sum over triangles (T, 3, 2) of the integrals of f: (N, 2) -> (N, K); returns ((K,), info).

    A triangle is accepted when max_k |high_k - low_k| / scale_k <= tol * area_T / area_total;
    ``scale(total_high) -> (K,)`` sets the magnitudes (default: |total_high| with a tiny floor).
    """
    coef, wpair, _ = _pair_rule(*orders)
    area_total = float(np.sum(_areas(tris)))
    total = None
    count, level = 0, 0
    active = tris
    scales = None
    while len(active):
        T = len(active)
        a = active[:, 0]
        e1, e2 = active[:, 1] - a, active[:, 2] - a
        pts = a[:, None, :] + coef[None, :, :1] * e1[:, None, :] + coef[None, :, 1:] * e2[:, None, :]
        jac = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])          # = 2 |T|
        vals = f(pts.reshape(-1, 2))
        K = vals.shape[1]
        both = jac[:, None, None] * np.einsum("rn,tnk->trk", wpair, vals.reshape(T, -1, K))
        hi, lo = both[:, 0], both[:, 1]
        if scales is None:
            est = hi.sum(axis=0)
            scales = np.asarray(scale(est) if scale is not None else np.abs(est), dtype=float)
            scales = np.maximum(scales, 1e-300)
            total = np.zeros(K)
        err = np.max(np.abs(hi - lo) / scales, axis=1)
        ok = err <= np.maximum(tol * _areas(active) / area_total, ROUNDOFF)
        if level >= MAX_LEVEL:
            log.warning("triangle quadrature stopped at %d levels (error estimate %.3g > tol %.3g)",
                        level, float(err.max()), tol)
            ok[:] = True
        total += hi[ok].sum(axis=0)
        count += int(ok.sum())
        active = _split4(active[~ok]) if not ok.all() else active[:0]
        level += 1
    return total, {"triangles": count, "levels": level}


def _areas(tris: np.ndarray) -> np.ndarray:
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def integrate_segments(segs: np.ndarray, f: Callable[[np.ndarray], np.ndarray], scales: np.ndarray,
                       tol: float, orders: tuple[int, int] = SEG_ORDERS) -> np.ndarray:
    """Line integrals (arc length) of f: (N, 2) -> (N, K) over each segment (F, 2, 2) -> (F, K).

    A piece of segment s of relative length r is accepted when max_k |high - low| / scales[s, k]
    <= tol * r.
    """
    nh, nl = orders
    xh, wh = segment_rule(nh)
    xl, wl = segment_rule(nl)
    F = len(segs)
    owner = np.arange(F)
    a, b = segs[:, 0], segs[:, 1]
    frac = np.ones(F)
    out = None
    level = 0
    while len(owner):
        S = len(owner)
        d = b - a
        length = np.hypot(d[:, 0], d[:, 1])
        ph = a[:, None, :] + xh[None, :, None] * d[:, None, :]
        pl = a[:, None, :] + xl[None, :, None] * d[:, None, :]
        vals = f(np.concatenate([ph.reshape(-1, 2), pl.reshape(-1, 2)]))
        K = vals.shape[1]
        hi = length[:, None] * np.einsum("n,snk->sk", wh, vals[: S * nh].reshape(S, nh, K))
        lo = length[:, None] * np.einsum("n,snk->sk", wl, vals[S * nh:].reshape(S, nl, K))
        if out is None:
            out = np.zeros((F, K))
        err = np.max(np.abs(hi - lo) / np.maximum(scales[owner], 1e-300), axis=1)
        good = err <= np.maximum(tol * frac, ROUNDOFF)
        ok = good | (level >= MAX_LEVEL)
        if level >= MAX_LEVEL and not good.all():
            log.warning("segment quadrature stopped at %d levels", level)
        np.add.at(out, owner[ok], hi[ok])
        bad = ~ok
        mid = (a[bad] + b[bad]) / 2
        a = np.concatenate([a[bad], mid])
        b = np.concatenate([mid, b[bad]])
        owner = np.concatenate([owner[bad], owner[bad]])
        frac = np.concatenate([frac[bad], frac[bad]]) / 2
        level += 1
    return out if out is not None else np.zeros((0, 0))
