"""Relay-pursuit evasion: frame M, the analytic strategy, and direct collocation."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zenswarm.core.errors import ZenswarmError
from zenswarm.games import relay_evasion as RE
from zenswarm.games.problems import DATA, load_relay_evasion_problem

U, V = 1.0, 0.7


def test_frame_m_dynamics_match_the_inertial_motion():
    """(79)-(81) against E, P (pure pursuit) and a fixed G integrated in the plane."""
    G = np.array([2.0, 1.5])
    psi = lambda t: 0.3 + 0.8 * math.sin(1.7 * t)  # noqa: E731  any evader heading history

    def inertial(t, z):
        E, P = z[:2], z[2:]
        los = E - P
        return np.r_[V * math.cos(psi(t)), V * math.sin(psi(t)), U * los / np.linalg.norm(los)]

    E0, P0 = np.array([1.0, 0.2]), np.array([0.0, 0.0])
    ts = np.linspace(0, 1.5, 7)
    sol = solve_ivp(inertial, (0, 1.5), np.r_[E0, P0], t_eval=ts, rtol=1e-11, atol=1e-12)

    def frame_m(t, xi):
        E, P = sol_dense.sol(t)[:2], sol_dense.sol(t)[2:]
        phi_p = math.atan2(*(E - P)[::-1])
        return RE.frame_m_rhs(xi, psi(t) - phi_p, U, V)

    sol_dense = solve_ivp(inertial, (0, 1.5), np.r_[E0, P0], rtol=1e-11, atol=1e-12, dense_output=True)
    xi = solve_ivp(frame_m, (0, 1.5), RE.to_frame_m(E0, P0, G), t_eval=ts, rtol=1e-10, atol=1e-12)
    for k in range(len(ts)):
        expected = RE.to_frame_m(sol.y[:2, k], sol.y[2:, k], G)
        np.testing.assert_allclose(xi.y[:, k], expected, atol=1e-7)


def test_boundary_heading_is_the_reports_tan_formula():
    rng = np.random.default_rng(4)
    for _ in range(50):
        chi = rng.uniform(0.3, 2.0)
        p, q = rng.uniform(1.05, 2.0), rng.uniform(-1.5, 1.5)
        eta, zeta = p * U * chi / V, q * U * chi / V
        # evader on the bisector of P = 0 and G = (eta, zeta) in frame M: choose E = (chi, 0) there
        # (the constraint only needs to be active; put G so that |E - G| = |E - P|)
        E, P = np.array([chi, 0.0]), np.zeros(2)
        d = np.array([eta, zeta])
        e = RE.suboptimal_heading(E, P, [d], U, V, tol=np.inf)  # treat the constraint as active
        sigma = np.sign(q)
        r = math.sqrt(p * p + q * q - 1)
        tan = (q - sigma * p * r) / (p + sigma * q * r)
        assert e[1] / e[0] == pytest.approx(tan, rel=1e-9)
        assert e @ d == pytest.approx(U * chi / V, rel=1e-9)  # S' = 0: it slides along the boundary


def test_suboptimal_run_respects_the_cell_and_leaves_it_at_eq84():
    E, P, G = [1.0, 0.0], [0.0, 0.0], [[2.71, 0.04]]
    run = RE.simulate_suboptimal(E, P, G, U, V, dt=5e-4)
    assert run.max_violation < 1e-3  # explicit steps leak O(dt) across a curved boundary
    S = np.array([RE.constraint(e, p, G)[0] / np.sum((e - p) ** 2) for e, p in zip(run.evader, run.pursuer)])
    on = np.nonzero(S > -1e-4)[0]
    assert len(on) > 10  # it did slide along the boundary
    # the first instant after the slide where the heading is the LoS again: v eta = u chi (84)
    k = next(k for k in range(on[0], len(run.times))
             if RE.suboptimal_heading(run.evader[k], run.pursuer[k], G, U, V, tol=1e-4) @
             (run.evader[k] - run.pursuer[k]) / np.linalg.norm(run.evader[k] - run.pursuer[k]) > 1 - 1e-12)
    chi, eta, _ = RE.to_frame_m(run.evader[k], run.pursuer[k], G[0])
    assert V * eta - U * chi == pytest.approx(0.0, abs=1e-3)


def test_without_guards_the_line_of_sight_is_optimal_and_exact():
    run = RE.simulate_suboptimal([1.0, 0.0], [0.0, 0.0], [], U, V, capture_radius=0.05)
    assert run.time_to_capture == pytest.approx((1.0 - 0.05) / (U - V), abs=1e-9)


def test_grouped_jacobian_equals_dense_finite_differences():
    N = 5
    rng = np.random.default_rng(0)
    z = rng.normal(size=1 + 6 * N + 5)

    def F(z):  # any function with the collocation dependency pattern
        T, X = z[0], z[1:1 + 4 * (N + 1)].reshape(N + 1, 4)
        pn, pm = z[1 + 4 * (N + 1):1 + 5 * (N + 1)], z[1 + 5 * (N + 1):]
        d = np.sin(X[1:] * X[:-1]) + T * np.cos(pn[1:] - pm)[:, None] + pn[:-1, None] ** 2
        return np.r_[d.ravel(), X[0] ** 3, [X[-1] @ X[-1]]]

    lo = np.r_[np.repeat(np.arange(N), 4), np.zeros(4, int), [N]]
    J = RE._grouped_jacobian(F, z, lo, N)
    dense = np.array([(F(z + 1e-7 * np.eye(len(z))[j]) - F(z)) / 1e-7 for j in range(len(z))]).T
    np.testing.assert_allclose(J, dense, atol=1e-6)


def test_figure20_like_case_optimal_is_never_worse_than_suboptimal():
    prob = load_relay_evasion_problem(DATA / "relay_fig20.toml")
    P, G = prob.pursuers[0], prob.pursuers[1:]
    sub = RE.simulate_suboptimal(prob.evader.position, P, G, U, V, prob.capture_radius)
    opt = RE.optimal_evasion(prob.evader.position, P, G, U, V, prob.capture_radius,
                             RE.CollocationSettings(nodes=prob.nodes))
    assert opt.time_to_capture >= sub.time_to_capture
    assert opt.time_to_capture == pytest.approx(3.1525, abs=2e-3)  # report: 3.1530 (and 3.1366 suboptimal)
    assert sub.time_to_capture == pytest.approx(3.0593, abs=2e-3)
    assert opt.max_violation < 3e-3  # between collocation points the optimum grazes the cell boundary
    assert abs(opt.time_to_capture - opt.collocation_time) < 1e-4


def test_speed_conditions_are_enforced():
    with pytest.raises(ZenswarmError, match="u > evader speed v > u/2"):
        RE.simulate_suboptimal([1, 0], [0, 0], [], 1.0, 0.4)
    with pytest.raises(ZenswarmError, match="u > evader speed v > u/2"):
        RE.optimal_evasion([1, 0], [0, 0], [], 1.0, 1.0)
    with pytest.raises(ZenswarmError, match="capture_radius must be > 0"):
        RE.simulate_suboptimal([1, 0], [0, 0], [], 1.0, 0.7, capture_radius=0.0)


@pytest.mark.parametrize("v, guards", [
    (0.79, [[2.27, -0.38], [0.86, 1.86]]),  # two cases of benchmarks/games_relay_evasion.py (seed 2)
    (0.64, [[2.16, 0.38], [0.23, -2.15]]),
])
def test_random_cases_optimal_is_never_worse(v, guards):
    sub = RE.simulate_suboptimal([1.0, 0.0], [0.0, 0.0], guards, U, v)
    opt = RE.optimal_evasion([1.0, 0.0], [0.0, 0.0], guards, U, v, guess=sub,
                             settings=RE.CollocationSettings(nodes=16))
    assert opt.time_to_capture >= sub.time_to_capture - 1e-9
    assert opt.time_to_capture <= (1.0 - 0.05) / (U - v) + 1e-6  # never beyond the unconstrained LoS dash
