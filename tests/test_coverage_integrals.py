"""Integrals and centroid derivatives: closed forms, an independent adaptive integrator, central differences."""

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import erf

from zenswarm.core.density import Density, density_from_dict
from zenswarm.coverage.integrals import (
    centroid,
    delaunay_candidates,
    global_quantities,
    local_quantities,
    locational_cost,
)
from zenswarm.coverage.quadrature import fan_triangles

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
MIXTURE = density_from_dict({"floor": 0.05, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [0.3, 0.4], "sigma": 0.12, "velocity": [0.05, 0.02]},
    {"name": "b", "weight": 0.6, "sigma": 0.09, "orbit": {"center": [0.6, 0.6], "radius": 0.15, "omega": 0.7}},
    {"name": "c", "weight": 0.4, "cov": [[0.02, 0.006], [0.006, 0.01]], "mean": [0.75, 0.25]},
]})
ISOTROPIC = MIXTURE.without("c")
T = 0.8


def interval_moments(mu, s):
    """∫_0^1 N(x; mu, s) dx and ∫_0^1 x N(x; mu, s) dx in closed form."""
    a, b = (0 - mu) / s, (1 - mu) / s
    m0 = 0.5 * (erf(b / math.sqrt(2)) - erf(a / math.sqrt(2)))
    pdf = lambda z: math.exp(-z * z / 2) / math.sqrt(2 * math.pi)  # noqa: E731
    return m0, mu * m0 - s * (pdf(b) - pdf(a))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cells_sum_to_closed_form_mass_and_moment(seed):
    positions = np.random.default_rng(seed).uniform(0, 1, size=(15, 2))
    qs = global_quantities(SQUARE, positions, ISOTROPIC, T, tol=1e-12)
    mass, moment = ISOTROPIC.floor, ISOTROPIC.floor * np.array([0.5, 0.5])
    for c in ISOTROPIC.components:
        s = math.sqrt(c.cov[0][0])
        (mx0, mx1), (my0, my1) = (interval_moments(m, s) for m in c.mean(T))
        w = c.weight_at(T)
        mass += w * mx0 * my0
        moment += w * np.array([mx1 * my0, mx0 * my1])
    assert sum(q.mass for q in qs) == pytest.approx(mass, rel=1e-12)
    assert np.allclose(sum(q.mass * q.centroid for q in qs), moment, rtol=1e-12, atol=0)


def test_mass_centroid_and_dcdt_match_an_independent_adaptive_integrator():
    rng = np.random.default_rng(4)
    positions = rng.uniform(0, 1, size=(10, 2))
    for i in (0, 3):
        q = local_quantities(SQUARE, positions[i], {j: positions[j] for j in range(10) if j != i}, MIXTURE, T, 1e-10)
        totals = np.zeros(5)
        for a, b, c in fan_triangles(q.cell.polygon):
            for k, f in enumerate([lambda x: MIXTURE.phi(x, T), lambda x: x[0] * MIXTURE.phi(x, T),
                                   lambda x: x[1] * MIXTURE.phi(x, T), lambda x: (x[0] - q.centroid[0]) * MIXTURE.dphi_dt(x, T),
                                   lambda x: (x[1] - q.centroid[1]) * MIXTURE.dphi_dt(x, T)]):
                g = lambda v, u, f=f: f(a + u * (b - a) + v * (1 - u) * (c - a)) * (1 - u)  # noqa: E731
                jac = abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0])
                totals[k] += jac * integrate.dblquad(g, 0, 1, 0, 1, epsabs=1e-14, epsrel=1e-12)[0]
        assert q.mass == pytest.approx(totals[0], rel=1e-10)
        assert np.allclose(q.centroid, totals[1:3] / totals[0], rtol=0, atol=1e-10)
        assert np.allclose(q.dcdt, totals[3:5] / totals[0], rtol=0, atol=1e-10)


def test_uniform_density_on_a_square_closed_form():
    d = Density(2.0)
    one = local_quantities(SQUARE, [0.3, 0.8], {}, d, 0.0)
    assert one.mass == pytest.approx(2.0, rel=1e-14) and np.allclose(one.centroid, [0.5, 0.5], atol=1e-14)
    assert np.allclose(one.dcdt, 0) and one.cost == pytest.approx(2.0 * (1 / 6 + 0.2 ** 2 + 0.3 ** 2), rel=1e-13)
    a, b, y0 = 0.2, 0.6, 0.3
    s, dist = (a + b) / 2, b - a
    q = local_quantities(SQUARE, [a, y0], {9: [b, y0]}, d, 0.0)
    assert q.mass == pytest.approx(2.0 * s, rel=1e-14) and np.allclose(q.centroid, [s / 2, 0.5], atol=1e-14)
    assert np.allclose(q.dcdp[9], [[0.25, -(0.5 - y0) / (2 * dist)], [0.0, -1 / (12 * s * dist)]], atol=1e-13)
    assert np.allclose(q.dcdp_self, [[0.25, (0.5 - y0) / (2 * dist)], [0.0, 1 / (12 * s * dist)]], atol=1e-13)


def fd_jacobian(positions, i, j, neighbors, h=1e-5):
    out = np.zeros((2, 2))
    for b in range(2):
        cs = []
        for sign in (1, -1):
            p = positions.copy()
            p[j, b] += sign * h
            cs.append(centroid(SQUARE, p[i], {k: p[k] for k in neighbors}, MIXTURE, T, tol=1e-13))
        out[:, b] = (cs[0] - cs[1]) / (2 * h)
    return out


@pytest.mark.parametrize("seed", [3, 8, 21])
def test_dcdp_and_dcdt_match_central_differences(seed):
    positions = np.random.default_rng(seed).uniform(0, 1, size=(9, 2))
    cand = delaunay_candidates(positions)
    boundary_cells = 0
    for i in range(0, 9, 2):
        nb = {j: positions[j] for j in cand[i]}
        q = local_quantities(SQUARE, positions[i], nb, MIXTURE, T, tol=1e-13)
        boundary_cells += len(q.cell.polygon) > len(q.cell.neighbors)
        for j, block in [(i, q.dcdp_self), *q.dcdp.items()]:
            fd = fd_jacobian(positions, i, j, cand[i])
            assert np.abs(fd - block).max() <= 1e-5 * max(np.abs(block).max(), 1e-3), (i, j)
        for j in set(cand[i]) - set(q.dcdp):                                 # Lemma 4: no face, no block
            assert np.abs(fd_jacobian(positions, i, j, cand[i])).max() < 1e-8
        h = 1e-5
        fd_t = (local_quantities(SQUARE, positions[i], nb, MIXTURE, T + h, 1e-13).centroid
                - local_quantities(SQUARE, positions[i], nb, MIXTURE, T - h, 1e-13).centroid) / (2 * h)
        assert np.abs(fd_t - q.dcdt).max() <= 1e-5 * max(np.abs(q.dcdt).max(), 1e-3)
    assert boundary_cells >= 2


def test_locational_cost_gradient_is_eq_28():
    """dH/dp_i = 2 m_i (p_i - c_i)^T (eq. 28): the boundary terms of Leibniz' rule cancel."""
    positions = np.random.default_rng(5).uniform(0.1, 0.9, size=(6, 2))
    qs = global_quantities(SQUARE, positions, MIXTURE, T, 1e-13)
    assert locational_cost(SQUARE, positions, MIXTURE, T, 1e-13) == pytest.approx(sum(q.cost for q in qs), rel=1e-14)
    h = 1e-5
    for i in (0, 4):
        grad = np.zeros(2)
        for b in range(2):
            p, m = positions.copy(), positions.copy()
            p[i, b] += h
            m[i, b] -= h
            grad[b] = (locational_cost(SQUARE, p, MIXTURE, T, 1e-13) - locational_cost(SQUARE, m, MIXTURE, T, 1e-13)) / (2 * h)
        expected = 2 * qs[i].mass * (positions[i] - qs[i].centroid)
        assert np.allclose(grad, expected, rtol=1e-6, atol=1e-9)
