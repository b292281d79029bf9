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
tol on the blocks dc_i/dp_j. The work depends only on the number of neighbours given. All of it
runs in the compiled ``coverage.kernels.agent_step`` (``global_quantities`` and ``stacked_quantities``
loop over the agents inside the compiled code); this module wraps its arrays.

    >>> from zenswarm.core.density import Density
    >>> q = local_quantities([[0, 0], [1, 0], [1, 1], [0, 1]], [0.25, 0.5], {1: [0.75, 0.5]}, Density(1.0), 0.0)
    >>> round(q.mass, 12), q.centroid.round(12).tolist(), (q.dcdp[1].round(12) + 0.0).tolist()
    (0.5, [0.25, 0.5], [[0.25, 0.0], [0.0, -0.333333333333]])

(moving the neighbour right by delta moves the face by delta/2: dc_x = delta/4; moving it up turns
the face about its midpoint: dc_y = -delta/3.)
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Mapping

import numpy as np

from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage import kernels
from zenswarm.coverage.cells import Cell, as_domain, check_position, neighbor_array, raise_for_status
from zenswarm.coverage.compiled import RULES, ensure_compiled, pack_density

log = logging.getLogger(__name__)

__all__ = ["LocalQuantities", "local_quantities", "global_quantities", "locational_cost", "centroid",
           "delaunay_candidates", "candidate_csr", "Stacked", "stacked_quantities", "quantities_among", "ALL_PAIRS_UP_TO"]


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
    poly = as_domain(domain)
    p = check_position(p_i)
    ids = list(neighbors)
    nbrs = neighbor_array(neighbors, ids)
    ensure_compiled("agent_step")
    dens, floor = pack_density(density, t)
    n = len(ids)
    verts, labels = np.empty((len(poly) + n + 1, 2)), np.empty(len(poly) + n + 1, np.int64)
    scalars, dcdp_self = np.empty(kernels.N_SCALARS), np.empty((2, 2))
    blocks, face_edge = np.empty((n, 2, 2)), np.empty(n, np.int64)
    status = kernels.agent_step(poly, p, nbrs, dens, floor, *RULES, float(tol),
                                verts, labels, scalars, dcdp_self, blocks, face_edge)
    if status:
        raise_for_status(status, int(scalars[kernels.BAD_NEIGHBOR]), p, ids)
    return _wrap(p, ids, verts[:int(scalars[kernels.NVERTS]) + 1], scalars, dcdp_self, blocks, face_edge)


def _wrap(p, ids, verts, scalars, dcdp_self, blocks, face_edge) -> LocalQuantities:
    """The kernels' arrays for one agent as ``LocalQuantities`` (``verts`` closed; neighbour ids ascending)."""
    if scalars[kernels.FORCED]:
        log.warning("quadrature stopped at %d levels on %d pieces (error estimate above tol)",
                    kernels.MAX_LEVEL, int(scalars[kernels.FORCED]))
    fe = face_edge.tolist()
    ks = sorted((k for k, e in enumerate(fe) if e >= 0), key=ids.__getitem__)
    faces = {ids[k]: verts[fe[k]:fe[k] + 2] for k in ks}
    dcdp = {ids[k]: blocks[k] for k in ks}
    cell = Cell(verts[:-1], tuple(faces), faces)
    sc = scalars.tolist()
    return LocalQuantities(cell, sc[kernels.MASS], scalars[kernels.CX:kernels.CY + 1],
                           scalars[kernels.DCDT_X:kernels.DCDT_Y + 1], dcdp_self, dcdp, p.copy(),
                           sc[kernels.COST], sc[kernels.MASS_RATE])


@dataclass(frozen=True, eq=False)
class Stacked:
    """Everyone's quantities as arrays (what the offline simulation and TVD-C use, no per-agent objects).

    Candidate neighbours in CSR form: agent i's are ``indices[indptr[i]:indptr[i+1]]``; ``blocks`` and
    ``face_edge`` follow that list (a block is dc_i/dp_j, zero where j shares no face with i).
    """
    positions: np.ndarray          # (n, 2)
    mass: np.ndarray               # (n,)
    centroid: np.ndarray           # (n, 2)
    dcdt: np.ndarray               # (n, 2)
    cost: np.ndarray               # (n,)
    mass_rate: np.ndarray          # (n,)
    dcdp_self: np.ndarray          # (n, 2, 2)
    indptr: np.ndarray             # (n + 1,)
    indices: np.ndarray            # (nnz,)
    blocks: np.ndarray             # (nnz, 2, 2)
    face_edge: np.ndarray          # (nnz,) the cell edge shared with the candidate, -1 if none
    verts: np.ndarray              # (n, vmax, 2)
    nverts: np.ndarray             # (n,)
    forced: int                    # quadrature pieces kept at the level cap
    bad_neighbor: np.ndarray       # (n,) the candidate (index into its list) that left an agent without a cell, else -1

    def jacobian(self) -> np.ndarray:
        """The stacked (2n, 2n) dc/dp."""
        n = len(self.mass)
        J = np.zeros((n, 2, n, 2))
        J[np.arange(n), :, np.arange(n), :] = self.dcdp_self
        rows = np.repeat(np.arange(n), np.diff(self.indptr))
        J[rows, :, self.indices, :] += self.blocks
        return J.reshape(2 * n, 2 * n)


def stacked_quantities(domain, positions, density: Density, t: float, tol: float = 1e-10) -> Stacked:
    """Everyone's cells, integrals and blocks in one compiled call (candidates: ``candidate_csr``)."""
    pos = np.array(positions, dtype=float, order="C")   # a fresh writable copy: one kernel signature
    if pos.ndim != 2 or pos.shape[1] != 2 or not math.isfinite(pos.sum()):
        raise ZenswarmError(f"positions must be finite (n, 2), got shape {pos.shape}")
    indptr, indices = candidate_csr(pos)
    s, status = quantities_among(domain, pos, pos, indptr, indices, density, t, tol)
    bad = np.flatnonzero(status)
    if len(bad):
        i = int(bad[0])
        ids = indices[indptr[i]:indptr[i + 1]].tolist()
        raise_for_status(int(status[i]), int(s.bad_neighbor[i]), pos[i], ids)
    return s


def quantities_among(domain, centers, points, indptr, indices, density: Density, t: float,
                     tol: float = 1e-10) -> tuple[Stacked, np.ndarray]:
    """The quantities of agents at ``centers`` (K, 2) whose candidate neighbours are
    ``points[indices[indptr[i]:indptr[i+1]]]``, in one compiled call, and each agent's status
    (``kernels.OK`` or the reason it has no cell; such an agent's outputs are zero).

    This is a host's step: its agents among the positions it heard, an agent failing alone.
    The returned ``indices`` index ``points`` (``centers`` itself in ``stacked_quantities``).
    """
    poly = as_domain(domain)
    # fresh writable arrays whatever came in (read-only Delaunay output, views): one kernel signature
    centers = np.array(centers, dtype=float, order="C").reshape(-1, 2)
    points = np.array(points, dtype=float, order="C").reshape(-1, 2)
    indptr, indices = np.array(indptr, dtype=np.int64), np.array(indices, dtype=np.int64)
    ensure_compiled("agents_among")
    dens, floor = pack_density(density, t)
    n, nnz = len(centers), len(indices)
    vmax = len(poly) + int(np.diff(indptr).max(initial=0)) + 1
    verts, nverts = np.empty((n, vmax, 2)), np.empty(n, np.int64)
    scalars, dcdp_self = np.empty((n, kernels.N_SCALARS)), np.empty((n, 2, 2))
    blocks, face_edge = np.empty((nnz, 2, 2)), np.empty(nnz, np.int64)
    kernels.agents_among(poly, centers, points, indptr, indices, dens, floor, *RULES, float(tol), verts, nverts,
                         scalars, dcdp_self, blocks, face_edge)
    forced = int(scalars[:, kernels.FORCED].sum())
    if forced:
        log.warning("quadrature stopped at %d levels on %d pieces (error estimate above tol)", kernels.MAX_LEVEL, forced)
    s = Stacked(centers, scalars[:, kernels.MASS].copy(), scalars[:, kernels.CX:kernels.CY + 1].copy(),
                scalars[:, kernels.DCDT_X:kernels.DCDT_Y + 1].copy(), scalars[:, kernels.COST].copy(),
                scalars[:, kernels.MASS_RATE].copy(), dcdp_self, indptr, indices, blocks, face_edge,
                verts, nverts, forced, scalars[:, kernels.BAD_NEIGHBOR].astype(np.int64))
    return s, scalars[:, kernels.STATUS].astype(np.int64)


def centroid(domain, p_i, neighbors: Mapping[int, object], density: Density, t: float, tol: float = 1e-12) -> np.ndarray:
    """c_i alone (what the finite-difference checks differentiate)."""
    return local_quantities(domain, p_i, neighbors, density, t, tol).centroid


def delaunay_candidates(positions: np.ndarray) -> list[list[int]]:
    """For each agent, candidate neighbours: a superset of its face neighbours in any convex domain
    (everyone else up to ``ALL_PAIRS_UP_TO`` agents, else the Delaunay neighbours; everyone when Qhull
    cannot triangulate, e.g. all collinear)."""
    indptr, indices = candidate_csr(np.asarray(positions, dtype=float))
    return [indices[indptr[i]:indptr[i + 1]].tolist() for i in range(len(indptr) - 1)]


#: up to this many agents every other agent is a candidate neighbour: clipping stops at the first
#: one too far to cut the cell, so that costs less than a Delaunay triangulation (and scipy's import)
ALL_PAIRS_UP_TO = 32


def candidate_csr(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Candidate neighbours in CSR form (indptr (n + 1,), indices), int64: a superset of the face
    neighbours. Everyone else for small swarms (``ALL_PAIRS_UP_TO``), else the Delaunay neighbours.
    """
    n = len(positions)
    if n <= ALL_PAIRS_UP_TO:
        return _all_pairs(n)
    from scipy.spatial import Delaunay, QhullError  # here, not at import: an agent never needs it (0.2 s)

    try:
        indptr, indices = (a.astype(np.int64) for a in Delaunay(positions).vertex_neighbor_vertices)
        indptr.setflags(write=False)    # read-only like the cached all-pairs arrays: one kernel signature
        indices.setflags(write=False)
        return indptr, indices
    except QhullError:      # all collinear
        return _all_pairs(n)


@lru_cache(maxsize=ALL_PAIRS_UP_TO + 1)
def _all_pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    others = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int64).reshape(-1)
    indptr = np.arange(n + 1, dtype=np.int64) * max(n - 1, 0)
    indptr.setflags(write=False)
    others.setflags(write=False)
    return indptr, others


def global_quantities(domain, positions, density: Density, t: float, tol: float = 1e-10) -> list[LocalQuantities]:
    """Everyone's local quantities (neighbour ids are indices into ``positions``)."""
    s = stacked_quantities(domain, positions, density, t, tol)
    out = []
    for i in range(len(s.mass)):
        lo, hi = s.indptr[i], s.indptr[i + 1]
        scalars = np.empty(kernels.N_SCALARS)
        scalars[kernels.MASS], scalars[kernels.CX:kernels.CY + 1] = s.mass[i], s.centroid[i]
        scalars[kernels.DCDT_X:kernels.DCDT_Y + 1], scalars[kernels.COST] = s.dcdt[i], s.cost[i]
        scalars[kernels.MASS_RATE], scalars[kernels.FORCED] = s.mass_rate[i], 0
        out.append(_wrap(s.positions[i], s.indices[lo:hi].tolist(), s.verts[i, :s.nverts[i] + 1], scalars,
                         s.dcdp_self[i], s.blocks[lo:hi], s.face_edge[lo:hi]))
    return out


def locational_cost(domain, positions, density: Density, t: float, tol: float = 1e-10) -> float:
    """H(p, t) of eq. 22 over the Voronoi partition."""
    return float(sum(q.cost for q in global_quantities(domain, positions, density, t, tol)))
