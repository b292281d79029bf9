"""Pure pieces of a host's tick: all its agents' cells, quantities and law rounds, one compiled call each.

A host runs K agents; calling the per-agent step K times costs more in Python around the kernel
than in the kernel (0.2-0.3 ms an agent against 0.07 ms). Here the same work is done for the K
agents at once, with exactly the rules one agent would apply on its own:

- agent i's candidate neighbours are the positions heard this tick within its listen radius
  (every position heard while it has no cell yet), not its own entry and none at its position;
- its cell, m_i, c_i, dc_i/dt and dc_i/dp blocks come from those candidates alone
  (``coverage.integrals.quantities_among``), and an agent left without a cell (outside the domain,
  a neighbour on top of it) is reported alone while the others go on;
- each exchange round is e_i + dc_i/dp_i z_i + sum_j dc_i/dp_j z_j over its face neighbours heard in
  that round (``coverage.laws.khop_among``).

tests/test_host_step.py checks every output against ``local_quantities`` and ``next_vector`` agent by
agent.

    >>> from zenswarm.core.density import Density
    >>> square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> heard_ids, heard = np.array([0, 1, 2]), np.array([[0.25, 0.5], [0.75, 0.5], [0.75, 0.9]])
    >>> st = host_step(square, np.array([0, 1]), heard[:2], np.array([0.6, np.inf]), heard_ids, heard,
    ...                Density(1.0), 0.0)
    >>> st.indptr.tolist(), st.nbr_ids.tolist()     # agent 0 hears only 1 within 0.6 m; 1 hears all
    ([0, 1, 3], [1, 0, 2])
    >>> [st.face_neighbours(k) for k in range(2)], st.s.centroid[0].round(12).tolist()
    ([[1], [0, 2]], [0.25, 0.5])
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import chain

import numpy as np

from zenswarm.coverage import kernels
from zenswarm.coverage.cells import status_message
from zenswarm.coverage.integrals import Stacked, quantities_among
from zenswarm.coverage.laws import first_vectors, khop_among

#: a heard position this close to an agent's own is its own echo (or an impostor), not a neighbour
SAME_POINT_M = 1e-9
#: up to this many (agent, heard) pairs, candidates come from a dense distance matrix, not a k-d tree
DENSE_PAIRS = 4096


@dataclass(frozen=True, eq=False)
class HostStep:
    """The quantities of a host's K agents for one tick (row k: the agent with robot id ``ids[k]``)."""

    ids: np.ndarray            # (K,) robot ids
    s: Stacked                 # quantities; s.indices index the heard positions
    status: np.ndarray         # (K,) kernels.OK, or why the agent has no cell
    nbr_ids: np.ndarray        # (nnz,) robot id of each candidate (s.indices mapped through the heard ids)

    @property
    def indptr(self) -> np.ndarray:
        return self.s.indptr

    @property
    def ok(self) -> np.ndarray:
        return self.status == kernels.OK

    def error(self, k: int) -> str:
        """Why agent row k has no cell, in the words of the per-agent step ("ok" if it has one)."""
        lo, hi = self.s.indptr[k], self.s.indptr[k + 1]
        return status_message(int(self.status[k]), int(self.s.bad_neighbor[k]), self.s.positions[k],
                              self.nbr_ids[lo:hi].tolist()) or "ok"

    def radius(self) -> np.ndarray:
        """R_k = max over the cell's vertices of |v - p_k| (0 for an agent without a cell)."""
        v, p = self.s.verts, self.s.positions
        d = np.hypot(v[:, :, 0] - p[:, None, 0], v[:, :, 1] - p[:, None, 1])
        d[np.arange(v.shape[1])[None, :] >= self.s.nverts[:, None]] = 0.0
        return np.where(self.ok, d.max(axis=1, initial=0.0), 0.0)

    def centroid_error(self) -> np.ndarray:
        return np.where(self.ok, np.hypot(*(self.s.centroid - self.s.positions).T), 0.0)

    def face_neighbours(self, k: int) -> list[int]:
        """Robot ids sharing a face with agent row k, ascending."""
        lo, hi = self.s.indptr[k], self.s.indptr[k + 1]
        return sorted(self.nbr_ids[lo:hi][self.s.face_edge[lo:hi] >= 0].tolist())

    def face_mask(self, n: int) -> np.ndarray:
        """(n,) over robot ids: who shares a face with some agent of the host (whom its rounds wait for)."""
        out = np.zeros(n, dtype=bool)
        out[self.nbr_ids[self.s.face_edge >= 0]] = True
        return out

    def first_vectors(self, law: str, kappa: float) -> np.ndarray:
        """Lloyd's velocity or e (``coverage.laws.first_vectors``); zero for an agent without a cell."""
        return np.where(self.ok[:, None], first_vectors(law, self.s, kappa), 0.0)

    def next_vectors(self, e: np.ndarray, z: np.ndarray, z_by_id: np.ndarray, heard_by_id: np.ndarray) -> np.ndarray:
        """One exchange round for every agent (eq. 39, Horner step); neighbours not heard count as zero."""
        s = self.s
        return khop_among(e, s.dcdp_self, z, s.indptr, self.nbr_ids, s.blocks, s.face_edge, z_by_id, heard_by_id)


def candidates(xy: np.ndarray, listen: np.ndarray, ids: np.ndarray, heard_ids: np.ndarray,
               heard: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """CSR (indptr (K + 1,), indices into ``heard``) of each agent's candidate neighbours: the heard
    positions within its listen radius (``inf``: all), minus its own entry and any at its position."""
    k = len(xy)
    if not len(heard):
        return np.zeros(k + 1, np.int64), np.empty(0, np.int64)
    if k * len(heard) <= DENSE_PAIRS:   # small hosts: every distance at once beats building a tree
        d = np.hypot(heard[None, :, 0] - xy[:, None, 0], heard[None, :, 1] - xy[:, None, 1])
        rows, idx = np.nonzero((d <= np.asarray(listen, float).reshape(-1, 1)) & (d > SAME_POINT_M)
                               & (heard_ids[None, :] != ids[:, None]))
        indptr = np.zeros(k + 1, np.int64)
        np.cumsum(np.bincount(rows, minlength=k), out=indptr[1:])
        return indptr, idx.astype(np.int64)
    from scipy.spatial import cKDTree

    hits = cKDTree(heard).query_ball_point(xy, listen)
    counts = np.fromiter(map(len, hits), np.int64, k)
    idx = np.fromiter(chain.from_iterable(hits), np.int64, int(counts.sum()))
    rows = np.repeat(np.arange(k), counts)
    keep = (heard_ids[idx] != ids[rows]) & (np.hypot(*(heard[idx] - xy[rows]).T) > SAME_POINT_M)
    indptr = np.zeros(k + 1, np.int64)
    np.cumsum(np.bincount(rows[keep], minlength=k), out=indptr[1:])
    return indptr, idx[keep]


def host_step(domain, ids: np.ndarray, xy: np.ndarray, listen: np.ndarray, heard_ids: np.ndarray,
              heard: np.ndarray, density, t: float, tol: float = 1e-10) -> HostStep:
    """Every hosted agent's cell and quantities from the positions heard this tick (module docstring).

    ``ids``/``xy``/``listen``: the agents' robot ids, positions and listen radii (inf while an
    agent has no cell); ``heard_ids``/``heard``: every position heard this tick, the host's own
    agents' included.
    """
    ids = np.asarray(ids, np.int64)
    heard_ids = np.asarray(heard_ids, np.int64)
    heard = np.asarray(heard, float).reshape(-1, 2)
    indptr, indices = candidates(xy, listen, ids, heard_ids, heard)
    s, status = quantities_among(domain, xy, heard, indptr, indices, density, t, tol)
    return HostStep(ids, s, status, heard_ids[s.indices])
