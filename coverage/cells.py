"""Voronoi cells from local data only: the domain clipped by one bisector half-plane per known agent.

An agent computes V_i ∩ D (the V_i of eq. 23) from its own position p_i and the positions of the
agents it hears about; it needs no global diagram. Each clip keeps

    { q : (q - (p_i + p_j)/2) . (p_j - p_i) <= 0 }

and labels the new edge with j, so the faces shared with neighbours (the ∂V_ij of eqs. 31-34) come
out with the polygon. A neighbour whose bisector only touches the cell at a vertex is not a face
neighbour (Lemma 4: its block dc_i/dp_j is zero).

    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> cell = voronoi_cell(square, [0.25, 0.5], {7: [0.75, 0.5]})
    >>> cell.polygon.tolist(), cell.neighbors, cell.faces[7].tolist()
    ([[0.0, 0.0], [0.5, 0.0], [0.5, 1.0], [0.0, 1.0]], (7,), [[0.5, 0.0], [0.5, 1.0]])

Degenerate input is handled deliberately:
- a single agent (no neighbours): the cell is the domain;
- collinear agents: parallel strips, nothing special;
- a neighbour at p_i (closer than 1e-12 of the domain size): ``ZenswarmError`` naming it, since
  the bisector and dc/dp (divided by ||p_j - p_i||) are undefined;
- p_i outside the domain (beyond 1e-9 of its size): ``ZenswarmError``; callers that must keep
  going can ``core.geometry.project_into`` the position first.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import convex_polygon, inside_convex

__all__ = ["Cell", "voronoi_cell", "as_domain", "DOMAIN_EDGE"]

#: label of an edge that lies on the domain boundary (neighbour ids are any other ints)
DOMAIN_EDGE = None


@dataclass(frozen=True, eq=False)
class Cell:
    polygon: np.ndarray                              # (v, 2) counter-clockwise
    neighbors: tuple[int, ...]                       # face-sharing neighbour ids, ascending
    faces: dict[int, np.ndarray] = field(default_factory=dict)   # id -> (2, 2) segment [a, b]

    @property
    def area(self) -> float:
        x, y = self.polygon[:, 0], self.polygon[:, 1]
        return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


_DOMAIN_CACHE: dict[bytes, np.ndarray] = {}


def as_domain(domain) -> np.ndarray:
    """Validated CCW (m, 2) domain; arrays seen before are not re-validated."""
    arr = np.asarray(domain, dtype=float)
    key = arr.tobytes() + bytes(str(arr.shape), "ascii")
    hit = _DOMAIN_CACHE.get(key)
    if hit is None:
        hit = convex_polygon(arr, "domain")
        hit.setflags(write=False)
        if len(_DOMAIN_CACHE) < 64:
            _DOMAIN_CACHE[key] = hit
    return hit


def voronoi_cell(domain, p_i, neighbors: Mapping[int, object]) -> Cell:
    """V_i ∩ D from p_i (2,) and neighbour positions {id: (2,)}; see the module docstring."""
    poly = as_domain(domain)
    p = np.asarray(p_i, dtype=float)
    scale = float(np.ptp(poly, axis=0).max())
    if p.shape != (2,) or not np.all(np.isfinite(p)):
        raise ZenswarmError(f"p_i must be two finite numbers, got {p_i!r}")
    if not inside_convex(poly, p, 1e-9 * scale):
        raise ZenswarmError(f"p_i = {p.tolist()} is outside the domain")
    px, py = float(p[0]), float(p[1])
    verts = [(float(x), float(y)) for x, y in poly]
    labels: list = [DOMAIN_EDGE] * len(verts)
    eps = 1e-14 * scale
    ids = list(neighbors)
    q = _neighbor_array(neighbors, ids)
    d = q - p
    dist = np.hypot(d[:, 0], d[:, 1])
    for k in np.flatnonzero(dist <= 1e-12 * scale):
        raise ZenswarmError(f"neighbor {ids[k]} coincides with p_i = {p.tolist()}: the Voronoi bisector is undefined")
    # nearest first; a neighbour farther than twice the cell's radius cannot cut it (its bisector
    # is dist/2 from p_i), and neither can any after it: clipping stops there
    radius = max(math.hypot(x - px, y - py) for x, y in verts)
    for k in np.argsort(dist, kind="stable").tolist():
        if dist[k] > 2.0 * radius + eps:
            break
        nx, ny = float(d[k, 0] / dist[k]), float(d[k, 1] / dist[k])
        offset = nx * (px + 0.5 * float(d[k, 0])) + ny * (py + 0.5 * float(d[k, 1]))
        verts, labels = _clip(verts, labels, (nx, ny), offset, ids[k], eps)
        if len(verts) < 3:     # cannot happen while p_i is inside the domain; keep the guard explicit
            raise ZenswarmError(f"the cell became empty when clipped by neighbor {ids[k]}")
        radius = max(math.hypot(x - px, y - py) for x, y in verts)
    faces: dict[int, np.ndarray] = {}
    min_len = 1e-12 * scale
    m = len(verts)
    for k, lab in enumerate(labels):
        if lab is DOMAIN_EDGE:
            continue
        a, b = verts[k], verts[(k + 1) % m]
        if math.hypot(b[0] - a[0], b[1] - a[1]) > min_len:
            faces[lab] = np.array([a, b])
    return Cell(np.array(verts), tuple(sorted(faces)), {j: faces[j] for j in sorted(faces)})


def _neighbor_array(neighbors: Mapping[int, object], ids: list) -> np.ndarray:
    """Neighbour positions as an (n, 2) array; a bad one is an error naming it."""
    try:
        q = np.array([neighbors[j] for j in ids], dtype=float)
        if q.shape == (len(ids), 2) and np.all(np.isfinite(q)):
            return q
    except (TypeError, ValueError):
        pass
    for j in ids:
        try:
            v = np.asarray(neighbors[j], dtype=float)
            ok = v.shape == (2,) and bool(np.all(np.isfinite(v)))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ZenswarmError(f"neighbor {j}: position must be two finite numbers, got {neighbors[j]!r}")
    return np.empty((0, 2))  # unreachable: the array failed, so some neighbour is bad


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
