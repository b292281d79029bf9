"""Zermelo-Voronoi diagram (ZVD) and relay pursuit in a uniform time-varying wind (report section 3.4).

For pursuers P_i (airspeed v, dynamics eq. 115 with w = w(t), |w| < v by eq. 116) the Zermelo time
to a point X from time t is the first root of v T = |X - P_i - W(t, t + T)| (eq. 118). The root is
the same increasing function for every pursuer, so pursuer i is fastest to X exactly when P_i is
the nearest generator to Y = X - W(t, t + T*(X)): the map

    Phi_t(Y) = Y + W(t, t + dist(Y, P) / v)

is a homeomorphism from the ordinary Voronoi diagram of the current positions onto the ZVD
(Z_i = Phi_t(V_i)). So the ZVD is kept as an ordinary Delaunay triangulation (its dual), updated
by Algorithm 1 when pursuers move, and mapped by Phi_t only when cells are drawn.

    >>> from zenswarm.core.wind import UniformWind
    >>> P = [[0.0, 0.0], [4.0, 0.0]]
    >>> active_pursuer(P, [2.2, 0.0], UniformWind((0.0, 0.0)), 0.0, 1.0)
    1
    >>> active_pursuer(P, [2.2, 0.0], UniformWind((0.5, 0.0)), 0.0, 1.0)   # the wind helps pursuer 0
    0
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.delaunay import DelaunayTriangulation
from zenswarm.games.zermelo import _first_root_constant, _newton_in_bracket, displacement, time_to_reach


def _positions(pursuers) -> np.ndarray:
    P = np.asarray(pursuers, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2 or len(P) == 0 or not np.all(np.isfinite(P)):
        raise ZenswarmError(f"pursuers: expected an (n, 2) array of finite positions, got shape {P.shape}")
    return P


def zermelo_times(pursuers, target, wind, t: float, airspeed: float) -> np.ndarray:
    """Zermelo time (eq. 118) from every pursuer to the (momentarily fixed) target, shape (n,)."""
    P = _positions(pursuers)
    if getattr(wind, "is_constant", False):
        w = wind.at(t)
        if float(np.hypot(*w)) >= airspeed:
            return np.array([time_to_reach(P[0], target, wind, t, airspeed)])  # raises with the message
        X = np.asarray(target, dtype=float)
        return np.array([_first_root_constant(X - p, -w, float(airspeed)) for p in P])
    return np.array([time_to_reach(p, target, wind, t, airspeed) for p in P])


def first_arrival(pursuers, target, wind, t: float, airspeed: float, nearest=None) -> tuple[float, int]:
    """(T*, i): the earliest Zermelo time over all pursuers and who achieves it, by one scalar root.

    F(T) = v T - dist(X - W(t, t + T), P) is increasing while |w| < v and its root is
    T* = min_i T_i (the homeomorphism of the module docstring), so one bracketed Newton solve
    (F' = v + e.w(t + T), e the unit vector from the nearest pursuer to X - W) replaces n of them.
    ``nearest(Y) -> index`` may be a Delaunay walk; the default is a vectorised argmin.
    """
    P = _positions(pursuers)
    X = np.asarray(target, dtype=float)
    v = float(airspeed)
    if nearest is None:
        def nearest(Y):
            return int(np.argmin(np.einsum("ij,ij->i", P - Y, P - Y)))
    w0 = wind.at(t)
    if float(np.hypot(*w0)) >= v:
        raise _wind_error(float(np.hypot(*w0)), t, v)
    if getattr(wind, "is_constant", False):
        times = [_first_root_constant(X - p, -w0, v) for p in P]
        i = int(np.argmin(times))
        return float(times[i]), i
    i0 = nearest(X)
    if float(np.hypot(*(X - P[i0]))) == 0.0:
        return 0.0, i0

    def g(T):
        Y = X - displacement(wind, t, T)
        i = nearest(Y)
        d = Y - P[i]
        n = float(np.hypot(*d))
        return v * T - n, v + (float(d @ wind.at(t + T)) / n if n > 0 else 0.0)

    guess = min(_first_root_constant(X - p, -w0, v) for p in P)
    lo, hi = 0.0, max(guess, 1e-9)
    while True:
        speeds = np.linalg.norm(wind.at_many(np.linspace(t + lo, t + hi, 17)), axis=-1)
        if speeds.max() >= v:
            k = int(np.argmax(speeds))
            raise _wind_error(float(speeds[k]), t + lo + (hi - lo) * k / 16, v)
        if g(hi)[0] >= 0:
            break
        lo, hi = hi, 2 * hi
    T = _newton_in_bracket(g, lo, hi, guess)
    return T, nearest(X - displacement(wind, t, T))


def _wind_error(speed, t, v):
    return ZenswarmError(f"wind speed {speed:.4g} at t={t:.4g} is not below the airspeed {v:.4g}: "
                         "the Zermelo-Voronoi diagram needs |w(t)| < airspeed (eq. 116)")


def active_pursuer(pursuers, target, wind, t: float, airspeed: float) -> int:
    """Index of the pursuer whose Zermelo-Voronoi cell holds the target at time t.

    One scalar root for all pursuers (``first_arrival``); ties go to the nearest after the wind shift."""
    return first_arrival(pursuers, target, wind, t, airspeed)[1]


@dataclass(frozen=True)
class ZermeloVoronoi:
    """The ZVD at time ``t``: generator positions and their Delaunay triangulation (the dual)."""

    t: float
    positions: np.ndarray  # (n, 2)
    triangulation: DelaunayTriangulation
    wind: object
    airspeed: float

    def locate(self, target, hint: int = 0) -> int:
        """Active pursuer from the diagram: the root T* of v T = dist(X - W(t, t + T), P), with the
        nearest generator found by a walk on the Delaunay graph (started at ``hint``)."""
        state = {"i": hint}

        def nearest(Y):
            state["i"] = self.triangulation.nearest(Y, state["i"])
            return state["i"]

        return first_arrival(self.positions, target, self.wind, self.t, self.airspeed, nearest)[1]

    def voronoi_cell(self, i: int, window) -> np.ndarray:
        """Ordinary Voronoi cell of pursuer i clipped to window (xmin, xmax, ymin, ymax), CCW polygon."""
        return clip_polygon(self.triangulation.voronoi_cell(i), window)

    def zermelo_cell(self, i: int, window, samples: int = 400) -> np.ndarray:
        """Zermelo-Voronoi cell Z_i = Phi_t(V_i) as a densely sampled closed curve (k, 2)."""
        cell = self.voronoi_cell(i, window)
        if len(cell) == 0:
            return cell
        closed = np.vstack([cell, cell[:1]])
        lengths = np.linalg.norm(np.diff(closed, axis=0), axis=1)
        pts = []
        for a, b, L in zip(closed[:-1], closed[1:], lengths):
            k = max(2, int(samples * L / max(lengths.sum(), 1e-300)))
            pts.append(a + np.linspace(0, 1, k, endpoint=False)[:, None] * (b - a))
        Y = np.vstack(pts)
        d = np.linalg.norm(Y - self.positions[i], axis=1)
        return Y + displacement(self.wind, self.t, d / self.airspeed)


def build_zvd(pursuers, wind, t: float, airspeed: float) -> ZermeloVoronoi:
    """From-scratch ZVD (the reference Algorithm 1 is tested against)."""
    P = _positions(pursuers)
    _check_wind(wind, t, airspeed)
    return ZermeloVoronoi(float(t), P.copy(), DelaunayTriangulation.build(P), wind, float(airspeed))


def _check_wind(wind, t, airspeed):
    if not getattr(wind, "is_uniform", False):
        raise ZenswarmError("the Zermelo-Voronoi diagram needs a spatially uniform wind w(t)")
    speed = float(np.hypot(*wind.at(t)))
    if speed >= airspeed:
        raise _wind_error(speed, t, airspeed)


def update_zvd(zvd: ZermeloVoronoi, pursuers, t: float, order=None) -> tuple[ZermeloVoronoi, dict]:
    """Algorithm 1: the ZVD at time t from the one at the previous step, via the Delaunay dual.

    A common translation of every generator changes nothing (and is what idle pursuers drifting in
    a uniform wind do), so the positions are first expressed relative to the mean displacement.
    Then (lines 2-5) while a moved generator would fold a triangle over, it is deleted (the active
    pursuer first, or ``order``) and remembered in R; the remaining, embedded triangulation is
    flipped to Delaunay (line 7; also needed when nothing folded, since moved points can break
    local Delaunayness); R is re-inserted (lines 9-11). Returns the new diagram and statistics
    ``{"removed": [...], "flips": k, "rebuilt": bool}``.
    """
    P = _positions(pursuers)
    if P.shape != zvd.positions.shape:
        raise ZenswarmError(f"update_zvd: expected {zvd.positions.shape[0]} pursuers, got {P.shape[0]}")
    _check_wind(zvd.wind, t, zvd.airspeed)
    old = zvd.positions
    shift = np.sort(P - old, axis=0)[len(P) // 2]  # common drift (exact when the idle pursuers drift together)
    rel = P - shift
    tol = 1e-12 * (1.0 + np.abs(old).max())
    moved = [int(i) for i in np.nonzero(np.abs(rel - old).max(axis=1) > tol)[0]]
    dt = zvd.triangulation.copy()
    stats = {"removed": [], "flips": 0, "rebuilt": False}
    if any(not dt.inside_box(rel[i]) for i in moved):
        stats["rebuilt"] = True
        return build_zvd(P, zvd.wind, t, zvd.airspeed), stats
    if order is not None:
        moved = [i for i in order if i in moved] + [i for i in moved if i not in order]
    new = {i: (float(rel[i, 0]), float(rel[i, 1])) for i in moved}
    removed, folded = [], True
    while folded:  # lines 2-5: until no triangle folds over under the new coordinates
        folded = False  # (deletions refill holes in the old, embedded coordinates)
        for i in moved:
            if i in removed:
                continue
            current = {k: v for k, v in new.items() if k not in removed}
            if dt.inverted_around(i, current):
                dt.delete(i)
                removed.append(i)
                folded = True
    for i in moved:
        if i not in removed:
            dt.pts[i] = new[i]
    stats["flips"] = dt.legalize(dt.star_edges(new))  # line 7
    for i in removed:  # lines 9-11
        dt.insert(i, new[i])
    stats["removed"] = removed
    return ZermeloVoronoi(float(t), P.copy(), _shifted(dt, shift, P), zvd.wind, zvd.airspeed), stats


def _shifted(dt: DelaunayTriangulation, shift, P) -> DelaunayTriangulation:
    """Store the true coordinates (the combinatorics do not change under a translation)."""
    if not np.any(shift):
        return dt
    for i in range(len(P)):
        dt.pts[i] = (float(P[i, 0]), float(P[i, 1]))
    dt.center = (dt.center[0] + float(shift[0]), dt.center[1] + float(shift[1]))
    for k in (-1, -2, -3, -4):
        x, y = dt.pts[k]
        dt.pts[k] = (x + float(shift[0]), y + float(shift[1]))
    return dt


def clip_polygon(poly: np.ndarray, window) -> np.ndarray:
    """Sutherland-Hodgman clip of a convex polygon to the box (xmin, xmax, ymin, ymax)."""
    xmin, xmax, ymin, ymax = window
    pts = [tuple(p) for p in np.asarray(poly, dtype=float)]
    for axis, bound, keep_less in ((0, xmax, True), (0, xmin, False), (1, ymax, True), (1, ymin, False)):
        if not pts:
            break
        out = []
        for k, cur in enumerate(pts):
            prev = pts[k - 1]
            cin = cur[axis] <= bound if keep_less else cur[axis] >= bound
            pin = prev[axis] <= bound if keep_less else prev[axis] >= bound
            if cin != pin:
                s = (bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append((prev[0] + s * (cur[0] - prev[0]), prev[1] + s * (cur[1] - prev[1])))
            if cin:
                out.append(cur)
        pts = out
    return np.array(pts).reshape(-1, 2)

