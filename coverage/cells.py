"""Voronoi cells from local data only: the domain clipped by one bisector half-plane per known agent.

An agent computes V_i ∩ D (the V_i of eq. 23) from its own position p_i and the positions of the
agents it hears about; it needs no global diagram. Each clip keeps

    { q : (q - (p_i + p_j)/2) . (p_j - p_i) <= 0 }

and labels the new edge with j (compiled: ``coverage.kernels.clip_cell``), so the faces shared with neighbours (the ∂V_ij of eqs. 31-34) come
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
from zenswarm.core.geometry import convex_polygon
from zenswarm.coverage import kernels
from zenswarm.coverage.compiled import ensure_compiled

__all__ = ["Cell", "voronoi_cell", "as_domain", "DOMAIN_EDGE", "cell_from_edges", "raise_for_status", "status_message",
           "check_position", "neighbor_array"]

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
    p = check_position(p_i)
    ids = list(neighbors)
    q = neighbor_array(neighbors, ids)
    ensure_compiled("clip_cell")
    verts = np.empty((len(poly) + len(ids) + 1, 2))
    labels = np.empty(len(verts), np.int64)
    nv, status, bad = kernels.clip_cell(poly, p, q, verts, labels)
    raise_for_status(status, bad, p, ids)
    return cell_from_edges(verts[:nv], labels[:nv], ids, float(np.ptp(poly, axis=0).max()))


def check_position(p_i) -> np.ndarray:
    """p_i as a fresh (2,) array (a copy, so the kernels always see the same array type)."""
    p = np.array(p_i, dtype=float)
    if p.shape != (2,) or not math.isfinite(p[0] + p[1]):
        raise ZenswarmError(f"p_i must be two finite numbers, got {p_i!r}")
    return p


def status_message(status: int, bad: int, p: np.ndarray, ids: list) -> str | None:
    """The kernels' status code in words (None for OK)."""
    if status == kernels.OUTSIDE:
        return f"p_i = {p.tolist()} is outside the domain"
    if status == kernels.COINCIDENT:
        return f"neighbor {ids[bad]} coincides with p_i = {p.tolist()}: the Voronoi bisector is undefined"
    if status == kernels.EMPTY:     # cannot happen while p_i is inside the domain; keep the guard explicit
        return f"the cell became empty when clipped by neighbor {ids[bad]}"
    return None


def raise_for_status(status: int, bad: int, p: np.ndarray, ids: list) -> None:
    """The kernels' status code as the error a caller reads (nothing for OK)."""
    message = status_message(status, bad, p, ids)
    if message is not None:
        raise ZenswarmError(message)


def cell_from_edges(verts: np.ndarray, labels: np.ndarray, ids: list, scale: float) -> Cell:
    """A ``Cell`` from the clipped polygon and its edge labels (indices into ``ids``, -1 on the boundary)."""
    faces: dict[int, np.ndarray] = {}
    nxt = np.roll(verts, -1, axis=0)
    length = np.hypot(*(nxt - verts).T)
    for k in np.flatnonzero((labels >= 0) & (length > 1e-12 * scale)).tolist():
        faces[ids[labels[k]]] = np.array([verts[k], nxt[k]])
    order = sorted(faces)
    return Cell(verts.copy(), tuple(order), {j: faces[j] for j in order})


def neighbor_array(neighbors: Mapping[int, object], ids: list) -> np.ndarray:
    """Neighbour positions as an (n, 2) array; a bad one is an error naming it."""
    try:
        q = np.array([neighbors[j] for j in ids], dtype=float)
        if q.shape == (len(ids), 2) and math.isfinite(q.sum()):     # a sum: one pass, cheap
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
