"""A user-written coverage law for zenswarm: Lloyd's rule, with the cell found by sampling.

Each robot lays a fixed grid of sample points over the domain, keeps the points nearer to itself
than to any neighbour it heard (its Voronoi cell, sampled), weights them by the density phi and
moves toward their weighted mean c at ``GAIN * (c - p)``. Robots spread out over the domain and
gather where phi is high; at rest each sits on its own sampled centroid.

Run it with ``zenswarm launch examples/spread.toml`` (``[control] law = "spread_law:spread"``: the
module is found because it sits beside the scenario), or offline with ``zenswarm coverage run
examples/spread.toml``. It needs only numpy; the argument ``inp`` is described in docs/coverage.md.
"""

import numpy as np

GAIN = 1.0        # 1/s: the velocity is GAIN times the distance to the sampled centroid
SAMPLES = 40      # grid points per side of the domain's bounding box


def sample_points(domain: np.ndarray, n: int = SAMPLES) -> np.ndarray:
    """An n x n grid over the bounding box of a convex counter-clockwise polygon, kept if inside."""
    lo, hi = domain.min(axis=0), domain.max(axis=0)
    u = (np.arange(n) + 0.5) / n
    xs, ys = np.meshgrid(lo[0] + u * (hi[0] - lo[0]), lo[1] + u * (hi[1] - lo[1]))
    q = np.column_stack([xs.ravel(), ys.ravel()])
    edges = np.roll(domain, -1, axis=0) - domain
    # inside a counter-clockwise convex polygon: to the left of every edge
    cross = edges[:, 0] * (q[:, None, 1] - domain[:, 1]) - edges[:, 1] * (q[:, None, 0] - domain[:, 0])
    return q[(cross >= 0).all(axis=1)]


def sampled_centroid(position, neighbours, density, t, domain) -> np.ndarray:
    """The phi-weighted mean of the sample points nearest to ``position``."""
    q = sample_points(domain)
    d_me = ((q - position) ** 2).sum(axis=1)
    mine = np.ones(len(q), dtype=bool)
    if neighbours:
        others = np.array(list(neighbours.values()))                    # (m, 2)
        mine = d_me <= ((q[:, None, :] - others[None]) ** 2).sum(axis=2).min(axis=1)
    if not mine.any():            # a cell thinner than the grid: stay put
        return np.array(position, dtype=float)
    w = density.phi(q[mine], t)
    return (w[:, None] * q[mine]).sum(axis=0) / w.sum()


def spread(inp) -> np.ndarray:
    """The law zenswarm calls every tick: a velocity (m/s) toward the sampled centroid."""
    c = sampled_centroid(inp.position, inp.neighbours, inp.density, inp.t, inp.domain)
    return GAIN * (c - inp.position)
