r"""Rigidity matrix of a framework (x, G) and its leader/follower split (report §2.1, eqs. 2-3).

Keeping every edge length constant, d/dt ||x_i - x_j||^2 = 0, expands to eq. 2,

    (x_i - x_j)^T (x_i' - x_j') = 0   for every edge (i, j),

which stacked over the edges is R(x, G) x' = 0. Row e = (i, j) of R holds (x_i - x_j)^T in the d
columns of agent i and -(x_i - x_j)^T in those of agent j, so R is one half of the Jacobian of the
squared-edge-length map (checked against finite differences in tests/test_hsi_rigidity.py).

Unlike the report, which numbers the followers first, agents keep their own ids here: ``split``
takes the leader ids and returns R_f (follower columns, in increasing id) and R_l (leader columns,
in the order the leaders were given).

    >>> import numpy as np
    >>> x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    >>> rigidity_matrix(x, [(0, 1), (1, 2), (0, 2)])
    array([[-1.,  0.,  1., -0.,  0.,  0.],
           [ 0.,  0.,  1., -1., -1.,  1.],
           [ 0., -1.,  0.,  0., -0.,  1.]])
    >>> is_infinitesimally_rigid(x, [(0, 1), (1, 2), (0, 2)])
    True
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from zenswarm.core.errors import ZenswarmError


def as_positions(x, n: int | None = None) -> np.ndarray:
    """Positions as an (N, d) float array with d in {2, 3}, all finite; a ZenswarmError otherwise."""
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 2 or arr.shape[1] not in (2, 3) or arr.shape[0] < 1:
        raise ZenswarmError(f"positions must be a list of N points of dimension 2 or 3, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ZenswarmError("positions must be finite numbers")
    if n is not None and arr.shape[0] != n:
        raise ZenswarmError(f"positions must hold {n} points, got {arr.shape[0]}")
    return arr


def as_edges(edges: Iterable[Sequence[int]], n: int) -> list[tuple[int, int]]:
    """Validated undirected edges (i, j), i != j, both in range(n), no duplicates; order kept."""
    out: list[tuple[int, int]] = []
    seen: set[frozenset[int]] = set()
    for k, edge in enumerate(edges):
        try:
            i, j = (int(v) for v in edge)
        except (TypeError, ValueError):
            raise ZenswarmError(f"edges[{k}] must be a pair of agent ids, got {edge!r}") from None
        if not (0 <= i < n and 0 <= j < n):
            raise ZenswarmError(f"edges[{k}] = ({i}, {j}) names an agent outside 0..{n - 1}")
        if i == j:
            raise ZenswarmError(f"edges[{k}] = ({i}, {j}) is a self-loop")
        key = frozenset((i, j))
        if key in seen:
            raise ZenswarmError(f"edges[{k}] = ({i}, {j}) is listed twice")
        seen.add(key)
        out.append((i, j))
    return out


def is_connected(n: int, edges: Iterable[tuple[int, int]]) -> bool:
    """True when the undirected graph on range(n) is connected (breadth-first search)."""
    adjacency: dict[int, set[int]] = {i: set() for i in range(n)}
    for i, j in edges:
        adjacency[i].add(j)
        adjacency[j].add(i)
    seen, frontier = {0}, [0]
    while frontier:
        nxt = [j for i in frontier for j in adjacency[i] if j not in seen]
        seen.update(nxt)
        frontier = list(set(nxt))
    return len(seen) == n


def rigidity_matrix(x, edges) -> np.ndarray:
    """R(x, G) in R^{|E| x N d} (eq. 2 stacked): row e = (i, j) is (x_i - x_j)^T at i, minus that at j."""
    x = as_positions(x)
    n, d = x.shape
    edges = as_edges(edges, n)
    r = np.zeros((len(edges), n * d))
    for row, (i, j) in enumerate(edges):
        diff = x[i] - x[j]
        r[row, i * d:(i + 1) * d] = diff
        r[row, j * d:(j + 1) * d] = -diff
    return r


def edge_lengths_squared(x, edges) -> np.ndarray:
    """||x_i - x_j||^2 per edge; R(x) is half its Jacobian."""
    x = as_positions(x)
    return np.array([float(np.sum((x[i] - x[j]) ** 2)) for i, j in as_edges(edges, x.shape[0])])


def as_leaders(leaders: Iterable[int], n: int) -> list[int]:
    """Validated leader ids: distinct, inside range(n), at least one, at least one follower left."""
    out = [int(v) for v in leaders]
    for v in out:
        if not 0 <= v < n:
            raise ZenswarmError(f"leader id {v} is not an agent of the graph (ids 0..{n - 1})")
    if len(set(out)) != len(out):
        raise ZenswarmError(f"leader ids must be distinct, got {out}")
    if not out:
        raise ZenswarmError("at least one leader is required")
    if len(out) == n:
        raise ZenswarmError("every agent is a leader: no followers left")
    return out


def followers_of(n: int, leaders: Sequence[int]) -> list[int]:
    return [i for i in range(n) if i not in set(leaders)]


def split(r: np.ndarray, n: int, d: int, leaders: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """(R_f, R_l): the follower columns (ids ascending) and the leader columns (in ``leaders`` order)."""
    leaders = as_leaders(leaders, n)
    cols = lambda ids: [k for i in ids for k in range(i * d, (i + 1) * d)]  # noqa: E731
    return r[:, cols(followers_of(n, leaders))], r[:, cols(leaders)]


def is_infinitesimally_rigid(x, edges) -> bool:
    """rank R reaches its generic maximum: only rigid motions keep every edge length to first order.

    The maximum is N d - d (d + 1) / 2 for N >= d + 1 points and N (N - 1) / 2 (the complete graph)
    for fewer points.
    """
    x = as_positions(x)
    n, d = x.shape
    full = n * d - d * (d + 1) // 2 if n >= d + 1 else n * (n - 1) // 2
    return int(np.linalg.matrix_rank(rigidity_matrix(x, edges))) == full
