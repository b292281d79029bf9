"""HSI structures (eqs. 11-19) and achievability (eqs. 20-21) against brute-force simulation."""

import numpy as np
import pytest
from scipy.integrate import quad_vec, solve_ivp
from scipy.linalg import expm

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi import achievability as ach
from zenswarm.hsi.structures import (
    Graph,
    HSIStructure,
    broadcast,
    cycle_graph,
    graph_from_spec,
    multi_leader,
    path_graph,
    single_leader,
    sparsity_violations,
    star_graph,
    structure_from_spec,
)


def test_shipped_structures_respect_sparsity_and_a_dense_one_does_not():
    g = cycle_graph(5)
    for s in (single_leader(g, 0), multi_leader(g, [0, 2]), broadcast(g)):
        assert sparsity_violations(s) == []
    # a nonlinear structure checked by finite differences: agent 0 reads agent 2, not its neighbour
    p = path_graph(4)
    f = lambda x, v: np.array([np.sin(x[1] - x[0]) + 0.1 * x[2] ** 2, x[0] - x[1], x[3] - x[2], v[0]])  # noqa: E731
    assert sparsity_violations(HSIStructure("bad", p, f, 1)) == [(0, 2)]
    g_ok = lambda x, v: np.array([np.sin(x[1] - x[0]), x[0] - x[1], x[3] - x[2], v[0]])  # noqa: E731
    assert sparsity_violations(HSIStructure("ok", p, g_ok, 1)) == []


def test_single_leader_is_eq_18():
    s = single_leader(path_graph(4), 3)
    lap = path_graph(4).laplacian()
    expected = -lap.copy()
    expected[3] = 0
    np.testing.assert_array_equal(s.a, expected)
    np.testing.assert_array_equal(s.b[:, 0], [0, 0, 0, 1])
    x, v = np.array([0.0, 1.0, 3.0, 4.0]), np.array([0.5])
    # eq. 16 for the followers, eq. 17 for the leader
    np.testing.assert_allclose(s.f_h(x, v), [1.0, 1.0, -1.0, 0.5])


def test_structure_files(tmp_path):
    good = tmp_path / "chain.toml"
    good.write_text('kind = "linear"\nA = [[-1, 1, 0], [1, -2, 1], [0, 0, 0]]\nB = [[0], [0], [1]]\n')
    s = structure_from_spec(str(good), path_graph(3), [])
    assert s.linear and s.input_dim == 1
    bad = tmp_path / "dense.toml"
    bad.write_text('kind = "linear"\nA = [[-1, 0, 1], [1, -2, 1], [0, 0, 0]]\nB = [[0], [0], [1]]\n')
    with pytest.raises(ZenswarmError, match="agent 0 uses agent 2"):
        structure_from_spec(str(bad), path_graph(3), [])
    typo = tmp_path / "typo.toml"
    typo.write_text('kind = "single-leader"\nleader = [2]\n')
    with pytest.raises(ZenswarmError, match="unknown key 'leader'"):
        structure_from_spec(str(typo), path_graph(3), [])
    with pytest.raises(ZenswarmError, match="disconnected"):
        single_leader(Graph(4, ((0, 1), (2, 3))), 0)
    assert graph_from_spec("[[0,1],[1,2]]", None).n == 3


def test_gramian_against_quadrature():
    s = single_leader(star_graph(4), 1)
    w = ach.gramian(s.a, s.b, 2.0)
    ref, _ = quad_vec(lambda t: expm(s.a * t) @ s.b @ s.b.T @ expm(s.a.T * t), 0, 2.0, epsrel=1e-11)
    np.testing.assert_allclose(w, ref, rtol=1e-8, atol=1e-12)


def _brute_force_dim(a, b, t_final=2.0, pieces=12, seed=0):
    """Rank of end states reached from 0 by random piecewise-constant inputs (solve_ivp, no expm)."""
    rng = np.random.default_rng(seed)
    ends = []
    for _ in range(a.shape[0] + 3):
        u = rng.normal(size=(pieces, b.shape[1]))
        rhs = lambda t, x: a @ x + b @ u[min(int(t / t_final * pieces), pieces - 1)]  # noqa: E731
        ends.append(solve_ivp(rhs, (0, t_final), np.zeros(a.shape[0]), rtol=1e-10, atol=1e-12,
                              max_step=t_final / pieces / 2).y[:, -1])
    sv = np.linalg.svd(np.array(ends), compute_uv=False)
    return int(np.sum(sv > 1e-6 * sv[0]))


CASES = [("path", 4, [3], 4), ("path", 5, [2], 3), ("star", 4, [0], 2), ("star", 5, [1], 3),
         ("cycle", 5, [0], 3), ("cycle", 6, [0], 4)]


@pytest.mark.parametrize("graph, n, leaders, dim", CASES)
def test_controllable_dimension_matches_brute_force(graph, n, leaders, dim):
    s = single_leader(graph_from_spec(graph, n), leaders[0])
    assert ach.controllable_basis(s.a, s.b).shape[1] == dim
    assert _brute_force_dim(s.a, s.b) == dim
    b = broadcast(graph_from_spec(graph, n))
    assert ach.controllable_basis(b.a, b.b).shape[1] == 1   # broadcast can only translate the team


def _brute_force_residual(a, b, target: ach.AffineSet, t_final=2.0, pieces=16, samples=24):
    """min over piecewise-constant inputs on [0, 2T] of sum_k d(x(t_k), S)^2, t_k in [T, 2T]:
    ~0 when S can be reached by T and held after, > 0 otherwise. Each unit pulse simulated once."""
    n, nb = a.shape[0], b.shape[1]
    times = np.linspace(t_final, 2 * t_final, samples)
    p = np.eye(n) - target.directions @ target.directions.T
    width = 2 * t_final / pieces

    def rhs(t, y):                       # all unit pulses at once: column (k, c) is pulse k on input c
        y = y.reshape(n, pieces * nb)
        u = np.zeros((nb, pieces * nb))
        k = min(int(t / width), pieces - 1)
        u[:, k * nb:(k + 1) * nb] = np.eye(nb)
        return (a @ y + b @ u).reshape(-1)

    sol = solve_ivp(rhs, (0, 2 * t_final), np.zeros(n * pieces * nb), t_eval=times, rtol=1e-10, atol=1e-12,
                    max_step=width / 2)
    y = sol.y.reshape(n, pieces * nb, samples)
    columns = [(p @ y[:, j, :]).T.reshape(-1) for j in range(pieces * nb)]
    m = np.array(columns).T
    rhs_vec = np.tile(p @ target.point, samples)
    uu, sv, vt = np.linalg.svd(m, full_matrices=False)
    keep = sv > 1e-8                                   # absolute: a column of zeros moves nothing
    u = vt[keep].T @ ((uu[:, keep].T @ rhs_vec) / sv[keep])
    return float(np.linalg.norm(m @ u - rhs_vec) / np.sqrt(samples))


ONE = lambda n: np.ones((n, 1))  # noqa: E731
TARGETS = [
    # structure, target point, translate?, achievable
    (single_leader(path_graph(4), 3), [1.0, 1, 1, 1], False, True),     # consensus: hold with v = 0
    (single_leader(path_graph(4), 3), [0.0, 1, 2, 3], False, False),    # reachable, drifts away
    (single_leader(path_graph(4), 3), [0.0, 1, 3, 6], True, True),      # chain pulled at speed 1
    (single_leader(path_graph(4), 3), [0.0, 1, 2, 3], True, False),     # evenly spaced: cannot hold
    (single_leader(star_graph(4), 0), [0.0, 1, 2, 3], True, False),     # centre cannot split leaves
    (single_leader(star_graph(4), 0), [0.0, 1, 1, 1], True, True),
    (single_leader(cycle_graph(5), 0), [0.0, 1, 2, 3, 4], False, False),  # mirror symmetry
    (broadcast(cycle_graph(5)), [2.0, 2, 2, 2, 2], False, True),
    (broadcast(cycle_graph(5)), [0.0, 1, 2, 3, 4], True, False),
    (multi_leader(path_graph(4), [0, 3]), [0.0, 1, 2, 3], False, True),  # two ends: any line spacing
]


@pytest.mark.parametrize("k", range(len(TARGETS)))
def test_achievability_against_brute_force(k):
    s, point, translate, expected = TARGETS[k]
    target = ach.affine(point, ONE(s.graph.n) if translate else None)
    pl = ach.plan(s.a, s.b, target)
    assert pl.achievable is expected, pl.reason
    residual = _brute_force_residual(s.a, s.b, target)
    sim = ach.simulate(s.a, s.b, target, pl, np.zeros(s.graph.n), 2.0)
    if expected:
        assert residual < 1e-6
        assert sim.final_distance < 1e-6 and sim.hold_distance < 1e-6
        assert pl.reason is None
    else:
        assert residual > 1e-2
        assert max(sim.final_distance, sim.hold_distance) > 1e-2
        assert pl.reason


def test_star_obstruction_is_explained_and_decays_from_any_start():
    s = single_leader(star_graph(3), 0)
    target = ach.affine([0.0, -1.0, 1.0], ONE(3))
    pl = ach.plan(s.a, s.b, target)
    assert not pl.achievable and "outside the controllable subspace (dim 2 of 3)" in pl.reason
    assert "x1" in pl.reason and "x2" in pl.reason
    # from a start that does separate the leaves, the separation decays whatever the steering
    sim = ach.simulate(s.a, s.b, target, pl, np.array([0.0, -1.0, 1.0]), 4.0)
    assert abs(sim.x_final[1] - sim.x_final[2]) == pytest.approx(2 * np.exp(-4.0), rel=1e-6)


def test_generic_start_converges_and_planar_targets():
    s = single_leader(path_graph(4), 3)
    a, b = np.kron(s.a, np.eye(2)), np.kron(s.b, np.eye(2))
    chain = np.array([[0.0, 0], [1, 0.5], [3, 1.5], [6, 3]])         # pulled along (1, 0.5)
    target = ach.affine(chain.reshape(-1), np.kron(np.ones((4, 1)), np.eye(2)))
    pl = ach.plan(a, b, target, d=2)
    assert pl.achievable and pl.controllable_dim == 8
    x0 = np.random.default_rng(3).normal(size=8)
    sim = ach.simulate(a, b, target, pl, x0, 3.0)
    assert sim.final_distance < 1e-6 and sim.hold_distance < 1e-6
    with pytest.raises(ZenswarmError, match="--time"):
        ach.simulate(a, b, target, pl, x0, 0.0)
