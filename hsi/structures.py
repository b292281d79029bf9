r"""Human-swarm interaction structures (report §2.2, eqs. 11-19).

The team's dynamics x' = f(x, u) respect the network when state information only flows along
edges (eq. 11). The report prints the condition as "j not in N̄(i) => df/dx_i = 0"; the meaning
(and what is checked here) is per block: agent i's dynamics do not depend on agent j's state,

    j not in N̄(i)  =>  d f_i(x, u) / d x_j = 0   for all x, u,        N̄(i) = N(i) ∪ {i}.

An HSI structure is a map H(x, v) -> u (eq. 12) whose closed loop f_H(x, v) = f(x, H(x, v)) keeps
that sparsity (eq. 13). For single integrators x_i' = u_i (eq. 15) the shipped structures are
linear, f_H(x, v) = A x + B v:

* single leader (eqs. 16-19): A = -L_f, the Laplacian with the leader's row zeroed, B = l = e_leader;
* multiple leaders: every leader's row zeroed, one input column per leader;
* broadcast: A = -L (everyone runs consensus), B = 1 (the same input to every agent).

Per-agent states of dimension d > 1 use A ⊗ I_d, B ⊗ I_d (the coordinates decouple).

    >>> s = single_leader(path_graph(3), leader=2)
    >>> s.a
    array([[-1.,  1.,  0.],
           [ 1., -2.,  1.],
           [ 0.,  0.,  0.]])
    >>> sparsity_violations(s)
    []
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from zenswarm.core.config import load_toml
from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi.rigidity import as_edges, as_leaders, is_connected

SHIPPED = ("single-leader", "multi-leader", "broadcast")
GRAPHS = ("path", "star", "cycle")


@dataclass(frozen=True)
class Graph:
    n: int
    edges: tuple[tuple[int, int], ...]

    def neighbours(self, i: int) -> set[int]:
        return {b for a, b in self.edges if a == i} | {a for a, b in self.edges if b == i}

    def laplacian(self) -> np.ndarray:
        lap = np.zeros((self.n, self.n))
        for i, j in self.edges:
            lap[i, j] -= 1.0
            lap[j, i] -= 1.0
            lap[i, i] += 1.0
            lap[j, j] += 1.0
        return lap

    def connected(self) -> bool:
        return is_connected(self.n, self.edges)


def path_graph(n: int) -> Graph:
    return Graph(n, tuple((i, i + 1) for i in range(n - 1)))


def star_graph(n: int) -> Graph:
    """Centre 0 joined to every other agent."""
    return Graph(n, tuple((0, i) for i in range(1, n)))


def cycle_graph(n: int) -> Graph:
    if n < 3:
        raise ZenswarmError(f"a cycle needs n >= 3 agents, got {n}")
    return Graph(n, tuple((i, (i + 1) % n) for i in range(n)))


def graph_from_spec(spec: str, n: int | None) -> Graph:
    """'path' | 'star' | 'cycle' (need n) or a JSON edge list '[[0,1],[1,2]]' (n inferred if absent)."""
    if spec in GRAPHS:
        if n is None or n < 2:
            raise ZenswarmError(f"--n must be an integer >= 2 for graph '{spec}'")
        return {"path": path_graph, "star": star_graph, "cycle": cycle_graph}[spec](n)
    try:
        raw = json.loads(spec)
    except json.JSONDecodeError:
        raise ZenswarmError(f"graph must be one of {', '.join(GRAPHS)} or a JSON edge list, got {spec!r}") from None
    if not isinstance(raw, list):
        raise ZenswarmError("graph edges must be a JSON list of [i, j] pairs")
    ids = [v for e in raw if isinstance(e, list) for v in e if isinstance(v, int)]
    size = n if n is not None else (max(ids) + 1 if ids else 0)
    if size < 2:
        raise ZenswarmError("the graph needs at least 2 agents")
    return Graph(size, tuple(as_edges(raw, size)))


@dataclass(frozen=True)
class HSIStructure:
    """H(x, v) with its closed loop f_H (eqs. 12-14). Linear structures carry A, B (f_H = A x + B v).

    For the single integrators of eq. 15, f(x, u) = u, so H and f_H are the same map (eq. 19);
    ``f_h`` is what is stored and what the sparsity check of eq. 13 differentiates.
    """

    name: str
    graph: Graph
    f_h: Callable[[np.ndarray, np.ndarray], np.ndarray]
    input_dim: int
    a: np.ndarray | None = None
    b: np.ndarray | None = None

    @property
    def linear(self) -> bool:
        return self.a is not None


def linear_structure(name: str, graph: Graph, a, b) -> HSIStructure:
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    b = b.reshape(-1, 1) if b.ndim == 1 else b
    if a.shape != (graph.n, graph.n) or b.shape[0] != graph.n:
        raise ZenswarmError(f"structure '{name}': A must be {graph.n}x{graph.n} and B have {graph.n} rows, "
                            f"got {a.shape} and {b.shape}")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ZenswarmError(f"structure '{name}': A and B must be finite")
    return HSIStructure(name, graph, lambda x, v: a @ x + b @ v, b.shape[1], a, b)


def _require_connected(graph: Graph, what: str) -> None:
    if not graph.connected():
        raise ZenswarmError(f"{what} needs a connected graph; this one is disconnected")


def single_leader(graph: Graph, leader: int) -> HSIStructure:
    """Eqs. 16-19: followers run consensus (16), the leader follows the user (17): A = -L_f, B = e_leader."""
    return multi_leader(graph, [leader], name="single-leader")


def multi_leader(graph: Graph, leaders: Sequence[int], name: str = "multi-leader") -> HSIStructure:
    leaders = as_leaders(leaders, graph.n)
    _require_connected(graph, name)
    a = 0.0 - graph.laplacian()
    a[leaders, :] = 0.0
    b = np.zeros((graph.n, len(leaders)))
    for k, leader in enumerate(leaders):
        b[leader, k] = 1.0
    return linear_structure(name, graph, a, b)


def broadcast(graph: Graph) -> HSIStructure:
    """Everyone runs consensus and hears the same input: A = -L, B = 1."""
    _require_connected(graph, "broadcast")
    return linear_structure("broadcast", graph, 0.0 - graph.laplacian(), np.ones((graph.n, 1)))


def sparsity_violations(structure: HSIStructure, samples: int = 3, seed: int = 0,
                        tol: float = 1e-7) -> list[tuple[int, int]]:
    """Pairs (i, j), j not in N̄(i), where f_H,i depends on x_j (eqs. 11, 13); [] when sparse.

    Exact for linear structures (the entries of A); otherwise central differences at random (x, v).
    """
    g = structure.graph
    allowed = [g.neighbours(i) | {i} for i in range(g.n)]
    if structure.linear:
        dep = np.abs(structure.a) > 0
    else:
        rng = np.random.default_rng(seed)
        dep = np.zeros((g.n, g.n), dtype=bool)
        h = 1e-6
        for _ in range(samples):
            x, v = rng.normal(size=g.n), rng.normal(size=structure.input_dim)
            for j in range(g.n):
                e = np.zeros(g.n)
                e[j] = h
                dep[:, j] |= np.abs(structure.f_h(x + e, v) - structure.f_h(x - e, v)) / (2 * h) > tol
    return [(i, j) for i in range(g.n) for j in range(g.n) if dep[i, j] and j not in allowed[i]]


class StructureFile(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    """An HSI structure in TOML: a shipped kind with its leaders, or kind = "linear" with A and B."""

    kind: str
    leaders: list[int] = []
    A: list[list[float]] = []
    B: list[list[float]] = []


def structure_from_spec(spec: str, graph: Graph, leaders: Sequence[int]) -> HSIStructure:
    """'single-leader' | 'multi-leader' | 'broadcast' | a TOML file (see ``StructureFile``)."""
    if spec == "single-leader":
        if len(leaders) != 1:
            raise ZenswarmError(f"single-leader needs exactly one leader id, got {list(leaders)}")
        return single_leader(graph, leaders[0])
    if spec == "multi-leader":
        return multi_leader(graph, leaders)
    if spec == "broadcast":
        return broadcast(graph)
    path = Path(spec)
    if not path.is_file():
        raise ZenswarmError(f"structure must be one of {', '.join(SHIPPED)} or a TOML file, got {spec!r}")
    sf = load_toml(path, StructureFile)
    if sf.kind == "linear":
        s = linear_structure(path.stem, graph, sf.A, sf.B)
        bad = sparsity_violations(s)
        if bad:
            i, j = bad[0]
            raise ZenswarmError(f"{path}: A breaks the graph's sparsity (eq. 13): agent {i} uses agent {j}, "
                                f"not a neighbour ({len(bad)} such pairs)")
        return s
    if sf.kind in SHIPPED:
        return structure_from_spec(sf.kind, graph, sf.leaders or leaders)
    raise ZenswarmError(f"{path}: kind must be one of {', '.join(SHIPPED)}, linear; got {sf.kind!r}")
