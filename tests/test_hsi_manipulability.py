"""Manipulability (eqs. 1-4): analytic cases, the bound 0 <= M~ <= N_f, and the follower law."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zenswarm.core.errors import ZenswarmError
from zenswarm.hsi import manipulability as m
from zenswarm.hsi.followers import desired_lengths, team_velocity
from zenswarm.hsi.rigidity import is_connected

TRIANGLE = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, 0.8]])
TRI_EDGES = [(0, 1), (1, 2), (0, 2)]


def test_translation_towards_followers_gives_n_f_and_sideways_the_swing_formula():
    # the least-norm rigid response to a push along leader -> followers' centroid is a translation
    assert m.approximate(TRIANGLE, TRI_EDGES, [2], [0.0, -1.0]) == pytest.approx(2.0, abs=1e-12)
    # sideways: translation u minus its projection on the rotation about the leader, w
    rel = TRIANGLE[:2] - TRIANGLE[2]
    w = np.stack([-rel[:, 1], rel[:, 0]], axis=1).reshape(-1)
    u = np.tile([1.0, 0.0], 2)
    expected = u @ u - (u @ w) ** 2 / (w @ w)
    assert m.approximate(TRIANGLE, TRI_EDGES, [2], [1.0, 0.0]) == pytest.approx(expected, rel=1e-12)
    assert expected == pytest.approx(0.561797752, rel=1e-8)


def test_m_tilde_is_the_least_norm_rigid_response():
    """Any follower velocity keeping every length (here: a pure translation) is at least as fast."""
    j = m.jacobian(TRIANGLE, TRI_EDGES, [2])
    for angle in np.linspace(0, np.pi, 7):
        v = np.array([np.cos(angle), np.sin(angle)])
        translation_ratio = m.exact_ratio(np.tile(v, 2), v)
        assert translation_ratio == pytest.approx(2.0)
        assert m.approximate_from_jacobian(j, v) <= translation_ratio + 1e-12


@pytest.mark.parametrize("d", [2, 3])
def test_bounds_on_random_graphs(d):
    rng = np.random.default_rng(10 + d)
    checked = 0
    while checked < 25:
        n = int(rng.integers(3, 8))
        x = rng.normal(size=(n, d))
        edges = [(i, j) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.5]
        if not edges or not is_connected(n, edges):
            continue
        leader = int(rng.integers(n))
        j = m.jacobian(x, edges, [leader])
        dirs = m.push_directions(j)
        assert -1e-12 <= dirs.m_min <= dirs.m_max <= n - 1 + 1e-9
        for _ in range(5):
            v = rng.normal(size=d)
            value = m.approximate_from_jacobian(j, v)
            assert dirs.m_min - 1e-9 <= value <= dirs.m_max + 1e-9
        assert m.approximate_from_jacobian(j, dirs.best) == pytest.approx(dirs.m_max, abs=1e-9)
        assert m.approximate_from_jacobian(j, dirs.worst) == pytest.approx(dirs.m_min, abs=1e-9)
        checked += 1


def test_several_leaders_stay_within_eigen_bounds():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(6, 2))
    edges = [(i, j) for i in range(6) for j in range(i + 1, 6)]
    j = m.jacobian(x, edges, [1, 4])
    assert j.shape == (8, 4)
    lo, hi = m.bounds(x, edges, [1, 4])
    for _ in range(20):
        assert lo - 1e-9 <= m.approximate_from_jacobian(j, rng.normal(size=4)) <= hi + 1e-9


def _settled_ratio(gain, v_l):
    x0 = np.array([[0.0, 0.0], [0.4, 0.0], [0.2, 0.3], [0.6, 0.3], [0.8, 0.0]])
    edges = [(0, 1), (0, 2), (1, 2), (1, 3), (2, 3), (1, 4), (3, 4)]
    lengths = desired_lengths(x0, edges)
    rhs = lambda t, y: team_velocity(y.reshape(5, 2), edges, lengths, [4], v_l, gain).reshape(-1)  # noqa: E731
    sol = solve_ivp(rhs, (0, 0.6), x0.reshape(-1), rtol=1e-9, atol=1e-12, method="LSODA")
    x_t = sol.y[:, -1].reshape(5, 2)
    v = team_velocity(x_t, edges, lengths, [4], v_l, gain)
    return m.exact_ratio(v[:4], v_l), m.approximate(x_t, edges, [4], v_l)


@pytest.mark.parametrize("v_l", [[0.05, 0.0], [0.0, 0.05], [-0.03, 0.04]])
def test_simulated_gradient_law_realises_m_tilde(v_l):
    """Eq. 1 measured on the distance-keeping followers tends to eq. 4 as the gain grows (error ~ 1/k)."""
    errors = []
    for gain in (200.0, 2000.0):
        exact, approx = _settled_ratio(gain, v_l)
        errors.append(abs(exact - approx))
    assert errors[1] < 1e-3 * approx
    assert errors[1] < 0.3 * errors[0]


def test_zero_velocity_is_an_error():
    with pytest.raises(ZenswarmError, match="zero"):
        m.approximate(TRIANGLE, TRI_EDGES, [2], [0.0, 0.0])
    with pytest.raises(ZenswarmError, match="components"):
        m.approximate(TRIANGLE, TRI_EDGES, [2], [1.0, 0.0, 0.0])
