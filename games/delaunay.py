"""A small dynamic Delaunay triangulation: insert, delete, Lawson flips, embedding check.

The dual of the (Zermelo-)Voronoi diagram used by Algorithm 1 (report section 3.4). Written for
tens of generators updated at 50 Hz, where rebuilding with Qhull costs more than a few local
flips. Four fixed dummy vertices (ids -1..-4) at the corners of a far box make every generator an
interior vertex, so deletion always leaves a closed star-shaped hole and there is no convex-hull
special case. Edges between real generators are those of the true Delaunay triangulation except
ones whose every empty circle has a radius comparable to the box (>= ~1e3 times the spread of the
generators): far Voronoi edges that never matter for assigning a pursuer.

Triangles are counter-clockwise triples; ``opp[(a, b)] = c`` for the triangle (a, b, c), so the
neighbour across edge a->b is the triangle holding b->a.

    >>> dt = DelaunayTriangulation.build([[0, 0], [1, 0], [0, 1], [1, 1.1]])
    >>> sorted(dt.neighbors(0))
    [1, 2]
"""

from __future__ import annotations

import numpy as np

from zenswarm.core.errors import ZenswarmError

_EPS = 1e-12


def orient(a, b, c) -> float:
    """Twice the signed area of (a, b, c): > 0 when counter-clockwise."""
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def in_circle(a, b, c, d) -> float:
    """> 0 when d is strictly inside the circumcircle of the counter-clockwise triangle (a, b, c)."""
    adx, ady = a[0] - d[0], a[1] - d[1]
    bdx, bdy = b[0] - d[0], b[1] - d[1]
    cdx, cdy = c[0] - d[0], c[1] - d[1]
    ad, bd, cd = adx * adx + ady * ady, bdx * bdx + bdy * bdy, cdx * cdx + cdy * cdy
    return (adx * (bdy * cd - bd * cdy) - ady * (bdx * cd - bd * cdx) + ad * (bdx * cdy - bdy * cdx))


def circumcenter(a, b, c) -> np.ndarray:
    d = 2.0 * orient(a, b, c)
    a2, b2, c2 = a[0] ** 2 + a[1] ** 2, b[0] ** 2 + b[1] ** 2, c[0] ** 2 + c[1] ** 2
    ux = (a2 * (b[1] - c[1]) + b2 * (c[1] - a[1]) + c2 * (a[1] - b[1])) / d
    uy = (a2 * (c[0] - b[0]) + b2 * (a[0] - c[0]) + c2 * (b[0] - a[0])) / d
    return np.array([ux, uy])


class DelaunayTriangulation:
    """Mutable triangulation of generators 0..n-1 plus the four dummies; see the module docstring."""

    def __init__(self, center, half_width: float):
        cx, cy = float(center[0]), float(center[1])
        self.half_width = float(half_width)
        self.center = (cx, cy)
        self.pts: dict[int, tuple[float, float]] = {
            -1: (cx - half_width, cy - half_width), -2: (cx + half_width, cy - half_width),
            -3: (cx + half_width, cy + half_width), -4: (cx - half_width, cy + half_width),
        }
        self.opp: dict[tuple[int, int], int] = {}
        self._add(-1, -2, -3)
        self._add(-1, -3, -4)

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def build(cls, points) -> DelaunayTriangulation:
        """From-scratch triangulation by incremental (Bowyer-Watson) insertion."""
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        if not np.all(np.isfinite(points)):
            raise ZenswarmError("Delaunay: generator positions must be finite")
        lo, hi = points.min(axis=0), points.max(axis=0)
        spread = max(float(np.max(hi - lo)), 1.0)
        dt = cls((lo + hi) / 2, 1.0e3 * spread)
        for i, p in enumerate(points):
            dt.insert(i, p)
        return dt

    def copy(self) -> DelaunayTriangulation:
        new = DelaunayTriangulation.__new__(DelaunayTriangulation)
        new.half_width, new.center = self.half_width, self.center
        new.pts, new.opp = dict(self.pts), dict(self.opp)
        return new

    # -- primitive edits -----------------------------------------------------------------------
    def _add(self, a, b, c):
        self.opp[(a, b)], self.opp[(b, c)], self.opp[(c, a)] = c, a, b

    def _remove(self, a, b, c):
        del self.opp[(a, b)], self.opp[(b, c)], self.opp[(c, a)]

    def triangles(self) -> list[tuple[int, int, int]]:
        return [(a, b, c) for (a, b), c in self.opp.items() if a < b and a < c]

    def inside_box(self, p) -> bool:
        return (abs(p[0] - self.center[0]) < 0.5 * self.half_width
                and abs(p[1] - self.center[1]) < 0.5 * self.half_width)

    # -- insertion (Bowyer-Watson) -------------------------------------------------------------------
    def _locate(self, p) -> tuple[int, int, int]:
        P = self.pts
        for a, b, c in self.triangles():
            if orient(P[a], P[b], p) >= 0 and orient(P[b], P[c], p) >= 0 and orient(P[c], P[a], p) >= 0:
                return a, b, c
        raise ZenswarmError(f"Delaunay: point {tuple(p)} is outside the triangulated box")

    def insert(self, i: int, p) -> None:
        p = (float(p[0]), float(p[1]))
        if not self.inside_box(p):
            raise ZenswarmError(f"Delaunay: point {p} is outside the triangulated box; rebuild")
        P = self.pts
        first = self._locate(p)
        bad, stack = {first}, [first]
        while stack:  # grow the conflict region across edges
            a, b, c = stack.pop()
            for u, v in ((a, b), (b, c), (c, a)):
                w = self.opp.get((v, u))
                if w is None:
                    continue
                tri = _canon(v, u, w)
                if tri in bad:
                    continue
                det = in_circle(P[v], P[u], P[w], p)
                if det > 0 and det > _EPS * _scale(P[v], P[u], P[w]):
                    bad.add(tri)
                    stack.append(tri)
        boundary = []
        for a, b, c in bad:
            for u, v in ((a, b), (b, c), (c, a)):
                w = self.opp.get((v, u))
                if w is None or _canon(v, u, w) not in bad:
                    boundary.append((u, v))
        for tri in bad:
            self._remove(*tri)
        P[i] = p
        for u, v in boundary:
            self._add(u, v, i)

    # -- deletion ------------------------------------------------------------------------------
    def link(self, i: int) -> list[int]:
        """The vertices around i in counter-clockwise order."""
        nxt = {a: b for (x, a), b in self.opp.items() if x == i}
        start = next(iter(nxt))
        cycle, v = [start], nxt[start]
        while v != start:
            cycle.append(v)
            v = nxt[v]
        return cycle

    def delete(self, i: int) -> None:
        """Remove generator i; refill its star-shaped hole with Delaunay ears (each ear's circle is
        empty of every link vertex, so it is a triangle of the Delaunay triangulation of the link,
        which restricted to the hole equals the new triangulation there)."""
        ring = self.link(i)
        for a, b in zip(ring, ring[1:] + ring[:1]):
            self._remove(i, a, b)
        del self.pts[i]
        P = self.pts
        poly, everyone = list(ring), list(ring)
        while len(poly) > 3:
            k = len(poly)
            for j in range(k):
                u, v, w = poly[j - 1], poly[j], poly[(j + 1) % k]
                if orient(P[u], P[v], P[w]) <= 0:
                    continue
                s = _scale(P[u], P[v], P[w])
                if all(in_circle(P[u], P[v], P[w], P[q]) <= _EPS * s for q in everyone if q not in (u, v, w)):
                    self._add(u, v, w)
                    poly.pop(j)
                    break
            else:  # only possible with (near-)degenerate input: take any convex ear
                j = next(j for j in range(k) if orient(P[poly[j - 1]], P[poly[j]], P[poly[(j + 1) % k]]) > 0)
                self._add(poly[j - 1], poly[j], poly[(j + 1) % k])
                poly.pop(j)
        self._add(*poly)

    # -- moving points ---------------------------------------------------------------------------
    def inverted_around(self, i: int, positions: dict[int, tuple[float, float]]) -> bool:
        """Would the triangles around i fold over with the coordinates ``positions`` (others unchanged)?"""
        P = {**self.pts, **positions}
        return any(orient(P[i], P[a], P[b]) <= 0 for (x, a), b in self.opp.items() if x == i)

    def legalize(self, edges) -> int:
        """Lawson flips from the given directed edges until every edge is locally Delaunay; returns flips."""
        P, flips, stack = self.pts, 0, list(edges)
        while stack:
            a, b = stack.pop()
            c, d = self.opp.get((a, b)), self.opp.get((b, a))
            if c is None or d is None:
                continue
            det = in_circle(P[a], P[b], P[c], P[d])
            if det > 0 and det > _EPS * _scale(P[a], P[b], P[c]):
                if orient(P[a], P[d], P[c]) <= 0 or orient(P[d], P[b], P[c]) <= 0:
                    continue  # not a convex quadrilateral: cannot happen in an embedded triangulation
                self._remove(a, b, c)
                self._remove(b, a, d)
                self._add(a, d, c)
                self._add(d, b, c)
                flips += 1
                stack.extend([(a, d), (d, b), (b, c), (c, a)])
        return flips

    # -- queries --------------------------------------------------------------------------------
    def star_edges(self, moved) -> list[tuple[int, int]]:
        """Directed edges whose local Delaunay test can change when the points ``moved`` move:
        the edges at each moved point and the edges of its link."""
        out = []
        for (x, a), b in self.opp.items():
            if x in moved:
                out.append((x, a))
                out.append((a, b))
        return out

    def neighbors(self, i: int) -> set[int]:
        """Delaunay neighbours of generator i among the generators (dummies left out)."""
        return {a for (x, a) in self.opp if x == i and a >= 0}

    def edges(self) -> set[tuple[int, int]]:
        return {(min(a, b), max(a, b)) for (a, b) in self.opp if a >= 0 and b >= 0}

    def voronoi_cell(self, i: int) -> np.ndarray:
        """Voronoi cell of generator i: circumcentres of its triangles, counter-clockwise (v, 2)."""
        ring, P = self.link(i), self.pts
        return np.array([circumcenter(P[i], P[a], P[b]) for a, b in zip(ring, ring[1:] + ring[:1])])

    def nearest(self, y, start: int = 0) -> int:
        """Nearest generator to y by a greedy walk on the Delaunay graph (exact on a Delaunay graph)."""
        P = self.pts
        cur = start if start in P and start >= 0 else min(k for k in P if k >= 0)
        best = (P[cur][0] - y[0]) ** 2 + (P[cur][1] - y[1]) ** 2
        while True:
            moved = False
            for j in self.neighbors(cur):
                dj = (P[j][0] - y[0]) ** 2 + (P[j][1] - y[1]) ** 2
                if dj < best:
                    cur, best, moved = j, dj, True
            if not moved:
                return cur


def _canon(a, b, c):
    if a < b and a < c:
        return a, b, c
    if b < c:
        return b, c, a
    return c, a, b


def _scale(a, b, c) -> float:
    """Magnitude of the in-circle determinant for this triangle, for a relative tolerance."""
    r2 = max((a[0] - b[0]) ** 2 + (a[1] - b[1]) ** 2, (b[0] - c[0]) ** 2 + (b[1] - c[1]) ** 2,
             (c[0] - a[0]) ** 2 + (c[1] - a[1]) ** 2)
    return r2 * r2
