"""Laws: Theorem 2's exponential rate, tracking a moving density, k-hop -> TVD-C, the distributed rounds."""

from dataclasses import replace

import numpy as np
import pytest

from zenswarm.core.density import density_from_dict
from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage.integrals import global_quantities
from zenswarm.coverage.laws import jacobian, khop_round, lloyd, saturate, tvd_c, tvd_d1_error, velocities
from zenswarm.coverage.simulate import simulate

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
MOVING = density_from_dict({"floor": 0.1, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [0.35, 0.4], "sigma": 0.15, "velocity": [0.06, 0.03]},
    {"name": "b", "weight": 0.5, "sigma": 0.12, "orbit": {"center": [0.5, 0.5], "radius": 0.2, "omega": 0.5}}]})


@pytest.fixture(scope="module")
def cvt():
    """A CVT of the density frozen at t = 0 (Lloyd's algorithm: Euler with dt = 1/kappa is p <- c)."""
    start = np.random.default_rng(1).uniform(0.1, 0.9, size=(8, 2))
    run = simulate(SQUARE, start, MOVING.frozen(0.0), law="lloyd", kappa=1.0, dt=1.0, duration=120, integrator="euler")
    assert run.centroid_error[-1] < 1e-5
    return run.positions[-1]


SLOW = density_from_dict({"floor": 0.2, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [0.4, 0.45], "sigma": 0.2, "velocity": [0.04, 0.02]}]})


@pytest.mark.parametrize("seed", [2, 5])
def test_tvd_c_error_decays_at_rate_kappa(seed):
    """Theorem 2: ||p - c|| = exp(-kappa (t - t0)) ||p(t0) - c(t0)|| from a non-CVT start, density moving.

    The theorem needs 1 not in eig(dc/dp) along the way; the test checks that hypothesis (bounded
    condition number of I - dc/dp). Larger starts with 8 agents cross eigenvalue 1, where p' has a
    pole and no fixed step can follow (measured, see docs/coverage.md).
    """
    kappa = 1.5
    start = np.random.default_rng(1).uniform(0.1, 0.9, size=(6, 2))
    cvt6 = simulate(SQUARE, start, SLOW.frozen(0.0), law="lloyd", dt=1.0, duration=120, integrator="euler").positions[-1]
    start = cvt6 + np.random.default_rng(seed).normal(0, 0.012, cvt6.shape)
    run = simulate(SQUARE, start, SLOW, law="tvd-c", kappa=kappa, dt=0.05, duration=2.0)
    conds = [np.linalg.cond(np.eye(12) - jacobian(global_quantities(SQUARE, p, SLOW, t)))
             for p, t in zip(run.positions[::8], run.t[::8])]
    assert run.projections == 0 and max(conds) < 100 and run.centroid_error[0] > 0.01
    slope = np.polyfit(run.t, np.log(run.centroid_error), 1)[0]
    assert slope == pytest.approx(-kappa, rel=0.02)
    assert np.allclose(np.log(run.centroid_error / run.centroid_error[0]), -kappa * run.t, atol=0.01)


def test_distributed_laws_track_a_moving_density_better_than_lloyd(cvt):
    mean_error = {}
    for law in ("lloyd", "tvd-d1", "khop"):
        run = simulate(SQUARE, cvt, MOVING, law=law, kappa=1.0, dt=0.1, duration=3.0, hops=3)
        assert run.projections == 0
        mean_error[law] = float(np.mean(run.centroid_error))
    assert mean_error["tvd-d1"] < 0.6 * mean_error["lloyd"]
    assert mean_error["khop"] < mean_error["tvd-d1"]


def test_khop_with_many_hops_equals_tvd_c_where_neumann_converges(cvt):
    qs = global_quantities(SQUARE, cvt, MOVING, 0.0, 1e-12)
    rho = max(abs(np.linalg.eigvals(jacobian(qs))))
    assert rho < 0.99                                         # the Neumann series (eq. 37) converges
    hops = int(np.ceil(np.log(1e-12) / np.log(rho)))
    exact = tvd_c(qs, cvt, 1.0)
    assert np.allclose(velocities("khop", qs, cvt, 1.0, hops=hops), exact, rtol=0, atol=1e-10 * np.abs(exact).max())
    assert not np.allclose(velocities("khop", qs, cvt, 1.0, hops=2), exact, atol=1e-4)


def test_rounds_are_the_horner_form_of_eq_39():
    positions = np.random.default_rng(3).uniform(0.05, 0.95, size=(7, 2))
    qs = global_quantities(SQUARE, positions, MOVING, 0.4)
    J = jacobian(qs)
    e = np.concatenate([tvd_d1_error(q, positions[i], 0.7) for i, q in enumerate(qs)])
    for k in (1, 2, 4):
        expected = sum(np.linalg.matrix_power(J, l) @ e for l in range(k + 1)).reshape(-1, 2)
        law = "tvd-d1" if k == 1 else "khop"
        assert np.allclose(velocities(law, qs, positions, 0.7, hops=k), expected, atol=1e-13)
    q0 = qs[0]
    e0 = tvd_d1_error(q0, positions[0], 0.7)
    assert np.allclose(tvd_d1_error(q0, positions[0], 0.7), q0.dcdt + 0.7 * (q0.centroid - positions[0]))
    assert np.allclose(lloyd(q0, positions[0], 0.7), 0.7 * (q0.centroid - positions[0]))
    full = khop_round(q0, e0, e0, {j: e[2 * j:2 * j + 2] for j in q0.dcdp})
    some = khop_round(q0, e0, e0, {})                           # neighbours silent: their terms drop out
    assert np.allclose(some, e0 + q0.dcdp_self @ e0)
    assert np.allclose(full, (e + J @ e)[:2])


def test_tvd_c_refuses_a_singular_system():
    positions = np.array([[0.3, 0.5], [0.7, 0.5]])
    qs = global_quantities(SQUARE, positions, MOVING, 0.0)
    broken = [replace(qs[0], dcdp_self=np.eye(2), dcdp={1: np.zeros((2, 2))}), qs[1]]
    with pytest.raises(ZenswarmError, match="tvd-c: I - dc/dp is singular or ill-conditioned"):
        tvd_c(broken, positions, 1.0)
    with pytest.raises(ZenswarmError, match="unknown coverage law 'tvd'"):
        velocities("tvd", qs, positions, 1.0)


def test_saturation_keeps_direction():
    assert np.allclose(saturate([0.3, 0.4], 0.1), [0.06, 0.08])
    assert np.allclose(saturate([0.03, 0.04], 0.1), [0.03, 0.04]) and np.allclose(saturate([3, 4], None), [3, 4])
    positions = np.random.default_rng(4).uniform(0.05, 0.95, size=(5, 2))
    qs = global_quantities(SQUARE, positions, MOVING, 0.0)
    v = velocities("tvd-d1", qs, positions, 5.0, vmax=0.05)
    assert np.all(np.hypot(*v.T) <= 0.05 + 1e-15)


def test_simulation_is_deterministic_and_integrators_agree(cvt):
    a = simulate(SQUARE, cvt, MOVING, law="tvd-d1", dt=0.05, duration=0.5)
    b = simulate(SQUARE, cvt, MOVING, law="tvd-d1", dt=0.05, duration=0.5)
    assert np.array_equal(a.positions, b.positions)
    fine = simulate(SQUARE, cvt, MOVING, law="tvd-d1", dt=0.01, duration=0.5, integrator="euler")
    assert np.abs(fine.positions[-1] - a.positions[-1]).max() < 1e-3       # Euler O(dt) against RK4
    with pytest.raises(ZenswarmError, match="not a whole number of steps"):
        simulate(SQUARE, cvt, MOVING, dt=0.3, duration=1.0)
