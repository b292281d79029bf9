r"""Per-cell integrals and centroid derivatives from local data (report eqs. 22, 25-26, 33-36).

For agent i with cell V_i (neighbours N_i, faces ∂V_ij, d_ij = ||p_j - p_i||):

    m_i = ∫ phi,   c_i = ∫ q phi / m_i                                          (25, 26)
    dc_i/dt = ∫ (q - c_i) dphi/dt / m_i                                         (36)
    dc_i/dp_j = - ∫_{∂V_ij} phi (q - c_i)(q - p_j)^T / (m_i d_ij)               (33)
    dc_i/dp_i =   sum_k ∫_{∂V_ik} phi (q - c_i)(q - p_i)^T / (m_i d_ik)         (34, denominator
                                                                                 corrected to ||p_k - p_i||)
    H_i = ∫ ||q - p_i||^2 phi,   H = sum_i H_i                                  (22)

(derivation: on ∂V_ij the boundary moves with normal speed (p_j - q) . e_b / d_ij per unit of
p_j^(b) and (q - p_i) . e_b / d_ij per unit of p_i^(b); Leibniz' rule, Lemma 2). The domain
boundary does not move. tests/test_coverage_integrals.py checks every block against central
differences of ``centroid``.

Area integrals are taken in coordinates relative to p_i (better conditioned) on a fan of the
cell, adaptively to the relative tolerance ``tol`` (mass to tol * m_i, moments to tol * m_i * L
with L the cell's size, so the centroid is good to about tol * L); face integrals to an absolute
tol on the blocks dc_i/dp_j. The work depends only on the number of neighbours given.

    >>> from zenswarm.core.density import Density
    >>> q = local_quantities([[0, 0], [1, 0], [1, 1], [0, 1]], [0.25, 0.5], {1: [0.75, 0.5]}, Density(1.0), 0.0)
    >>> round(q.mass, 12), q.centroid.round(12).tolist(), (q.dcdp[1].round(12) + 0.0).tolist()
    (0.5, [0.25, 0.5], [[0.25, 0.0], [0.0, -0.333333333333]])

(moving the neighbour right by delta moves the face by delta/2: dc_x = delta/4; moving it up turns
the face about its midpoint: dc_y = -delta/3.)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from zenswarm.core.density import Density
from zenswarm.coverage.cells import Cell, as_domain, voronoi_cell
from zenswarm.coverage.quadrature import fan_triangles, integrate_segments, integrate_triangles

__all__ = ["LocalQuantities", "local_quantities", "global_quantities", "locational_cost", "centroid",
           "delaunay_candidates"]


@dataclass(frozen=True, eq=False)
class LocalQuantities:
    cell: Cell
    mass: float                        # m_i (25)
    centroid: np.ndarray               # c_i (26), (2,)
    dcdt: np.ndarray                   # (36), (2,)
    dcdp_self: np.ndarray              # (34), (2, 2)
    dcdp: dict[int, np.ndarray]        # (33), face neighbour id -> (2, 2)
    position: np.ndarray               # p_i, (2,)
    cost: float                        # H_i, the agent's term of (22)
    mass_rate: float                   # dm_i/dt = ∫ dphi/dt


def local_quantities(domain, p_i, neighbors: Mapping[int, object], density: Density, t: float,
                     tol: float = 1e-10) -> LocalQuantities:
    """Cell, mass, centroid, dc/dt and the dc/dp blocks of agent i from its neighbours' positions."""
    cell = voronoi_cell(domain, p_i, neighbors)
    p = np.asarray(p_i, dtype=float)
    poly = cell.polygon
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
    if cell.neighbors:
        ids = cell.neighbors
        segs = np.stack([cell.faces[j] for j in ids])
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
    return LocalQuantities(cell, m, c, dcdt, dcdp_self, dcdp, p.copy(), float(tot[3]), float(tot[4]))


def centroid(domain, p_i, neighbors: Mapping[int, object], density: Density, t: float, tol: float = 1e-12) -> np.ndarray:
    """c_i alone (what the finite-difference checks differentiate)."""
    return local_quantities(domain, p_i, neighbors, density, t, tol).centroid


def delaunay_candidates(positions: np.ndarray) -> list[list[int]]:
    """For each agent, the Delaunay neighbours: a superset of its face neighbours in any convex domain.

    Falls back to "everyone" when Qhull cannot triangulate (fewer than 3 agents, all collinear).
    """
    from scipy.spatial import Delaunay, QhullError  # here, not at import: an agent never needs it (0.2 s)

    n = len(positions)
    try:
        if n < 4:
            raise QhullError("too few points")
        indptr, indices = Delaunay(positions).vertex_neighbor_vertices
        return [indices[indptr[i]:indptr[i + 1]].tolist() for i in range(n)]
    except QhullError:
        return [[j for j in range(n) if j != i] for i in range(n)]


def global_quantities(domain, positions, density: Density, t: float, tol: float = 1e-10) -> list[LocalQuantities]:
    """Everyone's local quantities (neighbour ids are indices into ``positions``)."""
    domain = as_domain(domain)
    pos = np.asarray(positions, dtype=float)
    cand = delaunay_candidates(pos)
    return [local_quantities(domain, pos[i], {j: pos[j] for j in cand[i]}, density, t, tol)
            for i in range(len(pos))]


def locational_cost(domain, positions, density: Density, t: float, tol: float = 1e-10) -> float:
    """H(p, t) of eq. 22 over the Voronoi partition."""
    return float(sum(q.cost for q in global_quantities(domain, positions, density, t, tol)))
