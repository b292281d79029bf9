"""The numpy coverage step that the compiled kernels replaced, kept here only as the tests' reference.

It is the code of coverage/cells.py, coverage/quadrature.py and coverage/integrals.py before the
kernels (same rules and acceptance tests, evaluated by vectorised numpy calls instead of compiled
loops): tests/test_coverage_kernels.py checks that both agree to round-off on random configurations.
The triangle rule orders are passed explicitly (the reference keeps its own, 12 x 12 and 8 x 8).
"""

from __future__ import annotations

import logging
import math
from typing import Callable, Mapping

import numpy as np

from zenswarm.core.density import Density
from zenswarm.coverage.cells import as_domain
from zenswarm.coverage.quadrature import fan_triangles, segment_rule, triangle_rule

log = logging.getLogger(__name__)

TRI_ORDERS = (12, 8)
SEG_ORDERS = (12, 8)
MAX_LEVEL = 10
ROUNDOFF = 1e-15


def reference_cell(domain, p_i, neighbors: Mapping[int, object]):
    """(polygon (v, 2), faces {id: (2, 2)}) of V_i ∩ D by the numpy clipping loop."""
    poly = as_domain(domain)
    p = np.asarray(p_i, dtype=float)
    scale = float(np.ptp(poly, axis=0).max())
    px, py = float(p[0]), float(p[1])
    verts = [(float(x), float(y)) for x, y in poly]
    labels: list = [None] * len(verts)
    eps = 1e-14 * scale
    ids = list(neighbors)
    q = np.array([neighbors[j] for j in ids], dtype=float).reshape(-1, 2)
    d = q - p
    dist = np.hypot(d[:, 0], d[:, 1])
    radius = max(math.hypot(x - px, y - py) for x, y in verts)
    for k in np.argsort(dist, kind="stable").tolist():
        if dist[k] > 2.0 * radius + eps:
            break
        nx, ny = float(d[k, 0] / dist[k]), float(d[k, 1] / dist[k])
        offset = nx * (px + 0.5 * float(d[k, 0])) + ny * (py + 0.5 * float(d[k, 1]))
        verts, labels = _clip(verts, labels, (nx, ny), offset, ids[k], eps)
        radius = max(math.hypot(x - px, y - py) for x, y in verts)
    faces: dict[int, np.ndarray] = {}
    m = len(verts)
    for k, lab in enumerate(labels):
        if lab is None:
            continue
        a, b = verts[k], verts[(k + 1) % m]
        if math.hypot(b[0] - a[0], b[1] - a[1]) > 1e-12 * scale:
            faces[lab] = np.array([a, b])
    return np.array(verts), {j: faces[j] for j in sorted(faces)}


def _clip(verts, labels, n, offset, label, eps):
    """Sutherland-Hodgman clip of a convex polygon by {q : n.q <= offset}; edge k runs v[k] -> v[k+1]."""
    s = [n[0] * v[0] + n[1] * v[1] - offset for v in verts]
    if max(s) <= eps:
        return verts, labels
    out_v, out_l = [], []
    m = len(verts)
    for k in range(m):
        a, b = verts[k], verts[(k + 1) % m]
        sa, sb = s[k], s[(k + 1) % m]
        a_in, b_in = sa <= eps, sb <= eps
        if a_in:
            out_v.append(a)
            out_l.append(labels[k])
        if a_in != b_in:
            u = sa / (sa - sb)
            x = (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1]))
            out_v.append(x)
            out_l.append(label if a_in else labels[k])
    # drop zero-length edges (an intersection on an existing vertex); the later edge's label wins
    keep_v, keep_l = [], []
    m = len(out_v)
    for k in range(m):
        a, b = out_v[k], out_v[(k + 1) % m]
        if abs(a[0] - b[0]) + abs(a[1] - b[1]) <= eps:
            continue
        keep_v.append(a)
        keep_l.append(out_l[k])
    return keep_v, keep_l


def _pair_rule(nh: int, nl: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Both rules' points stacked (Nh + Nl, 2) and a (2, Nh + Nl) weight matrix: one evaluation call."""
    ch, wh = triangle_rule(nh)
    cl, wl = triangle_rule(nl)
    weights = np.zeros((2, len(wh) + len(wl)))
    weights[0, : len(wh)] = wh
    weights[1, len(wh):] = wl
    return np.concatenate([ch, cl]), weights, len(wh)


def split4_reference(tris: np.ndarray) -> np.ndarray:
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
        active = split4_reference(active[~ok]) if not ok.all() else active[:0]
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


def reference_local_quantities(domain, p_i, neighbors: Mapping[int, object], density: Density, t: float,
                               tol: float = 1e-10) -> dict:
    """mass, centroid, dcdt, cost, mass_rate, dcdp_self, dcdp {id: (2, 2)}, polygon, faces."""
    polygon, faces = reference_cell(domain, p_i, neighbors)
    p = np.asarray(p_i, dtype=float)
    poly = polygon
    size = float(np.ptp(poly, axis=0).max())
    field = density.at(t)

    def area_integrand(q):
        phi, rate = field.phi_and_rate(q)
        r = q - p
        out = np.empty((len(q), 7))
        out[:, 0], out[:, 4] = phi, rate
        out[:, 1:3] = phi[:, None] * r
        out[:, 3] = phi * (r[:, 0] ** 2 + r[:, 1] ** 2)
        out[:, 5:7] = rate[:, None] * r
        return out

    def scale(est):
        m = abs(est[0])
        return np.array([m, m * size, m * size, m * size * size, m, m * size, m * size])

    tot, _ = integrate_triangles(fan_triangles(poly), area_integrand, tol, scale)
    m = float(tot[0])
    c = p + tot[1:3] / m
    dcdt = (tot[5:7] - (c - p) * tot[4]) / m

    dcdp: dict[int, np.ndarray] = {}
    dcdp_self = np.zeros((2, 2))
    if faces:
        ids = tuple(faces)
        segs = np.stack([faces[j] for j in ids])
        dvec = np.stack([np.asarray(neighbors[j], dtype=float) - p for j in ids])
        dist = np.hypot(dvec[:, 0], dvec[:, 1])

        def face_integrand(q):
            phi = field.phi(q)
            u, w = q - c, q - p
            return np.stack([phi * u[:, 0], phi * u[:, 1], phi * u[:, 0] * w[:, 0], phi * u[:, 0] * w[:, 1],
                             phi * u[:, 1] * w[:, 0], phi * u[:, 1] * w[:, 1]], axis=1)

        scales = np.repeat(np.stack([np.full(len(ids), m), m * dist], axis=1), [2, 4], axis=1)
        vals = integrate_segments(segs, face_integrand, scales, tol)
        g = vals[:, :2]                                 # ∫ phi (q - c)
        G = vals[:, 2:].reshape(-1, 2, 2)               # ∫ phi (q - c)(q - p_i)^T
        blocks_self = G / (m * dist)[:, None, None]
        dcdp_self = blocks_self.sum(axis=0)
        cross = (G - g[:, :, None] * dvec[:, None, :]) / (m * dist)[:, None, None]   # ∫ phi (q-c)(q-p_j)^T /(m d)
        dcdp = {j: -cross[k] for k, j in enumerate(ids)}
    return {"mass": m, "centroid": c, "dcdt": dcdt, "cost": float(tot[3]), "mass_rate": float(tot[4]),
            "dcdp_self": dcdp_self, "dcdp": dcdp, "polygon": polygon, "faces": faces}
