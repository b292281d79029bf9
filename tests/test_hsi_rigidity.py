"""Rigidity matrix (eq. 2) against finite differences of the squared-edge-length map."""

import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi.rigidity import (
    edge_lengths_squared,
    is_connected,
    is_infinitesimally_rigid,
    rigidity_matrix,
    split,
)


@pytest.mark.parametrize("d", [2, 3])
def test_rigidity_matrix_is_half_the_jacobian_of_squared_lengths(d):
    rng = np.random.default_rng(d)
    n = 6
    x = rng.normal(size=(n, d))
    edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.6]
    r = rigidity_matrix(x, edges)
    h = 1e-6
    fd = np.zeros_like(r)
    flat = x.reshape(-1)
    for k in range(n * d):
        e = np.zeros(n * d)
        e[k] = h
        fd[:, k] = (edge_lengths_squared((flat + e).reshape(n, d), edges)
                    - edge_lengths_squared((flat - e).reshape(n, d), edges)) / (2 * h)
    assert r.shape == (len(edges), n * d)
    np.testing.assert_allclose(r, fd / 2, atol=1e-8)


def test_rigid_motions_are_in_the_kernel_and_rank_counts_them():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(4, 2))
    full = [(i, j) for i in range(4) for j in range(i + 1, 4)]
    r = rigidity_matrix(x, full)
    translation = np.tile([1.0, 0.0], 4)
    rotation = np.stack([-x[:, 1], x[:, 0]], axis=1).reshape(-1)
    np.testing.assert_allclose(r @ translation, 0, atol=1e-12)
    np.testing.assert_allclose(r @ rotation, 0, atol=1e-12)
    assert is_infinitesimally_rigid(x, full)
    assert not is_infinitesimally_rigid(x, [(0, 1), (1, 2), (2, 3)])      # a chain folds
    collinear = np.array([[0.0, 0], [1, 0], [2, 0]])
    assert not is_infinitesimally_rigid(collinear, [(0, 1), (1, 2), (0, 2)])  # flat triangle flexes


def test_split_picks_leader_and_follower_columns():
    x = np.arange(8.0).reshape(4, 2) ** 2
    edges = [(0, 1), (1, 2), (2, 3), (0, 3)]
    r = rigidity_matrix(x, edges)
    r_f, r_l = split(r, 4, 2, [2])
    np.testing.assert_array_equal(r_l, r[:, 4:6])
    np.testing.assert_array_equal(r_f, r[:, [0, 1, 2, 3, 6, 7]])
    # one leader: translations keep lengths, so R_l = -R_f (1 ⊗ I_d) (the report's step to M~ <= N_f)
    np.testing.assert_allclose(r_l, -r_f @ np.kron(np.ones((3, 1)), np.eye(2)), atol=1e-12)


@pytest.mark.parametrize("edges, message", [
    ([(0, 5)], "outside"), ([(1, 1)], "self-loop"), ([(0, 1), (1, 0)], "twice"), ([(0,)], "pair"),
])
def test_bad_edges_are_named(edges, message):
    with pytest.raises(ZenswarmError, match=message):
        rigidity_matrix(np.zeros((3, 2)), edges)


def test_bad_positions_and_leaders():
    with pytest.raises(ZenswarmError, match="finite"):
        rigidity_matrix([[0.0, np.nan], [1.0, 0.0]], [(0, 1)])
    with pytest.raises(ZenswarmError, match="dimension 2 or 3"):
        rigidity_matrix([[0.0], [1.0]], [(0, 1)])
    r = rigidity_matrix(np.eye(3)[:, :2], [(0, 1)])
    with pytest.raises(ZenswarmError, match="not an agent"):
        split(r, 3, 2, [3])
    with pytest.raises(ZenswarmError, match="no followers"):
        split(r, 3, 2, [0, 1, 2])
    assert is_connected(3, [(0, 1), (1, 2)]) and not is_connected(3, [(0, 1)])
