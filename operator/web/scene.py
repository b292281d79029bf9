"""What the web console draws, as plain JSON-ready values computed from what the swarm publishes.

Pure functions (no Zenoh, no HTTP): the live side (``live.py``) calls them a few times a second and
the page only paints. Coordinates stay in metres; the page maps them to pixels.

    >>> from zenswarm.core.density import Density
    >>> d = Density.from_dict({"floor": 0.1, "gaussian": [{"name": "a", "mean": [0.5, 0.5], "sigma": 0.1}]})
    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> s = coverage_scene(square, [0, 1], [[0.25, 0.5], [0.75, 0.5]], d, 0.0)
    >>> len(s["cells"]), s["centroid_error"] < 0.5, s["heat"]["cols"], max(s["heat"]["values"])
    (2, True, 64, 255)
    >>> components(d, 0.0)[0]["mean_now"], components(d, 0.0)[0]["weight_now"]
    ([0.5, 0.5], 1.0)
"""

from __future__ import annotations

import numpy as np

from zenswarm.core.density import Density


def _r(a, nd: int = 4):
    """Rounded nested lists: JSON a tenth of the size, and millimetres are all a page can show."""
    return np.round(np.asarray(a, dtype=float), nd).tolist()


def window(domain) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the domain polygon."""
    p = np.asarray(domain, dtype=float)
    return float(p[:, 0].min()), float(p[:, 0].max()), float(p[:, 1].min()), float(p[:, 1].max())


def components(density: Density, t: float) -> list[dict]:
    """The density's components as their spec (``Density.to_dict``) plus where they are at t."""
    out = []
    for c, spec in zip(density.components, density.to_dict()["gaussian"]):
        out.append({**spec, "mean_now": _r(c.mean(t)), "weight_now": round(c.weight_at(t), 6),
                    "sigma_now": round(float(np.sqrt(np.sqrt(np.linalg.det(np.array(c.cov))))), 6)})
    return out


def heat_grid(domain, density: Density, t: float, cols: int = 64) -> dict:
    """phi(., t) on a cols x rows grid over the domain's window, row 0 at the top (max y), as bytes
    0..255 of log(phi) between its min and max (phi >= floor > 0): on a linear scale one heavy
    component leaves every other one black. The page colours it (a colormap lookup per cell)."""
    xmin, xmax, ymin, ymax = window(domain)
    rows = max(2, int(round(cols * (ymax - ymin) / max(xmax - xmin, 1e-12))))
    X, Y = np.meshgrid(np.linspace(xmin, xmax, cols), np.linspace(ymax, ymin, rows))
    phi = density.phi(np.stack([X, Y], axis=-1), t)
    lo, hi = float(phi.min()), float(phi.max())
    logphi = np.log(phi)
    scaled = np.zeros_like(phi) if hi - lo < 1e-12 else 255.0 * (logphi - np.log(lo)) / (np.log(hi) - np.log(lo))
    # iso-lines of log(phi): evenly spaced in log, so the weak components get theirs too
    return {"cols": cols, "rows": rows, "min": lo, "max": hi, "values": scaled.round().astype(int).ravel().tolist(),
            "contours": [_r(line) for line in _contours(X[0], Y[:, 0], logphi)]}


def _contours(xs, ys, phi, levels: int = 5) -> list[np.ndarray]:
    from zenswarm.operator.view_model import contours

    return contours(phi, xs, ys, levels)


def coverage_scene(domain, ids, positions, density: Density, t: float, cols: int = 64) -> dict:
    """Voronoi cells, centroids and centroid error of the robots' positions, and the heat map."""
    from zenswarm.operator.view_model import frame_model

    scene = {"heat": heat_grid(domain, density, t, cols), "cells": [], "centroids": [], "centroid_error": None}
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    if len(pos):
        try:
            m = frame_model(domain, pos, density, t)
        except ValueError:  # coincident robots or one outside the domain: no diagram this frame
            return scene
        scene.update(cells=[_r(c) for c in m.cells], centroids=_r(m.centroids), centroid_error=m.centroid_error,
                     cost=m.cost, ids=list(ids))
    return scene


def pursuit_scene(domain, ids, positions, active, target, wind, tau: float, airspeed: float) -> dict:
    """Zermelo-Voronoi cells (``games.zvd`` via the Rerun pursuit view's model) and the wind field
    on a coarse grid at chase time tau."""
    from zenswarm.bridge.pursuit_view import pursuit_frame

    xmin, xmax, ymin, ymax = window(domain)
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, 7)[1:-1], np.linspace(ymin, ymax, 7)[1:-1])
    pts = np.column_stack([gx.ravel(), gy.ravel()])
    arrows = [[*_r(p, 3), *_r(wind.velocity(p, tau), 3)] for p in pts]
    try:
        f = pursuit_frame(ids, positions, active, target, wind, tau, airspeed, (xmin, xmax, ymin, ymax))
        cells = [_r(c, 3) for c in f.cells if len(c)]
    except Exception:  # noqa: BLE001 - a degenerate diagram (coincident pursuers) must not stop the view
        cells = []
    return {"zvd": cells, "wind": arrows}
