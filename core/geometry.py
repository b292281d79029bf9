"""Small planar-geometry checks shared by scenarios and the coverage library.

    >>> convex_polygon([[0, 0], [0, 1], [1, 1], [1, 0]]).tolist()      # clockwise in, CCW out
    [[1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]]
    >>> bool(inside_convex(convex_polygon([[0, 0], [1, 0], [0, 1]]), [0.2, 0.2]))
    True
"""

from __future__ import annotations

import numpy as np

from zenswarm.core.errors import ZenswarmError


def polygon_area(poly: np.ndarray) -> float:
    """Signed area (positive for counter-clockwise vertices)."""
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def convex_polygon(points, where: str = "domain.polygon") -> np.ndarray:
    """Validate a convex polygon (either orientation) and return it counter-clockwise, (m, 2).

    Repeated consecutive vertices and collinear middle vertices are errors: the caller's data is
    then probably not what they meant.
    """
    try:
        poly = np.array(points, dtype=float)
    except (TypeError, ValueError):
        raise ZenswarmError(f"{where} must be a list of [x, y] points, got {points!r}") from None
    if poly.ndim != 2 or poly.shape[1] != 2 or len(poly) < 3:
        raise ZenswarmError(f"{where} must be at least three [x, y] points, got {points!r}")
    if not np.all(np.isfinite(poly)):
        raise ZenswarmError(f"{where} has a non-finite coordinate")
    area = polygon_area(poly)
    scale = float(np.ptp(poly, axis=0).max())
    if abs(area) <= 1e-12 * scale * scale:
        raise ZenswarmError(f"{where} has zero area")
    if area < 0:
        poly = poly[::-1].copy()
    e = np.roll(poly, -1, axis=0) - poly
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    if np.any(cross <= 1e-12 * scale * scale):
        raise ZenswarmError(f"{where} must be strictly convex (no repeated, collinear or reflex vertices)")
    return poly


def inside_convex(poly: np.ndarray, q, tol: float = 0.0) -> np.ndarray:
    """Whether points q (..., 2) lie in the CCW convex polygon (within ``tol`` of its edges)."""
    q = np.asarray(q, dtype=float)
    e = np.concatenate((poly[1:], poly[:1])) - poly           # (m, 2); np.roll costs 5x (every host's tick)
    d = q[..., None, :] - poly                                 # (..., m, 2)
    cross = e[:, 0] * d[..., 1] - e[:, 1] * d[..., 0]
    return (cross >= (-tol * np.hypot(e[:, 0], e[:, 1]) if tol else 0.0)).all(axis=-1)


#: how far outside the domain a reported robot position may be (rounding of a projection): m
REPORTED_POSITION_TOL_M = 1e-3


def plausible_position(poly: np.ndarray, x: float, y: float) -> bool:
    """Whether a position a robot reports about itself can be true: inside the domain (within
    ``REPORTED_POSITION_TOL_M``). simworld keeps every robot inside and senders project their own
    position, so a state 1e6 m away is a faulty or hostile sender; receivers refuse it instead of
    projecting it onto the boundary, where it would be a phantom neighbour that shrinks real cells.

        >>> square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
        >>> plausible_position(square, 0.5, 1.0), plausible_position(square, 0.5, 1.1), plausible_position(square, 1e6, 0.5)
        (True, False, False)
    """
    return bool(inside_convex(poly, np.array([x, y]), REPORTED_POSITION_TOL_M))


def project_points(poly: np.ndarray, points) -> np.ndarray:
    """``project_into`` for many points (n, 2): one vectorised inside test, a loop only over the few outside."""
    pts = np.array(points, dtype=float).reshape(-1, 2)
    for i in np.flatnonzero(~inside_convex(poly, pts)):
        pts[i] = project_into(poly, pts[i])
    return pts


def project_into(poly: np.ndarray, p) -> np.ndarray:
    """The point of the CCW convex polygon nearest to p (p itself when inside)."""
    p = np.asarray(p, dtype=float)
    if inside_convex(poly, p):
        return p.copy()
    a, b = poly, np.roll(poly, -1, axis=0)
    ab = b - a
    s = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    candidates = a + s[:, None] * ab
    return candidates[np.argmin(np.hypot(*(candidates - p).T))]
