"""FBSDE least-squares Monte Carlo against the scalar game Riccati solution.

Tolerances. The LSMC estimate has two errors: the time-step bias of the explicit scheme, which is
computed exactly by ``riccati.lsmc_limit`` (the M -> infinity limit of eq. 191 with the exact
basis), and the Monte Carlo error, whose standard deviation ``s`` is measured from K independent
seeds. A mean of K replications is then within ``4 s / sqrt(K)`` of the limit with probability
> 0.9999 under a normal approximation (the t-distribution with K-1 = 7 degrees of freedom puts
~0.5 % beyond 4: with fixed seeds the test is deterministic, so this is a one-off risk taken when
the seeds were chosen). The spread shrinks like 1/sqrt(M): from M to 8 M the ratio of sample
standard deviations should be 0.354; with K = 8 each, log(ratio) has standard error ~0.38, so
the test accepts [0.354 e^-1.1, 0.354 e^+0.75] = [0.12, 0.75] (more than 2.5 standard errors).
"""

import math

import numpy as np
import pytest

from zenswarm.control.fbsde.bases import make_basis
from zenswarm.control.fbsde.examples import lqr_coefficients, report_linear
from zenswarm.control.fbsde.game import risk_sensitive, scalar_linear_game
from zenswarm.control.fbsde.lsmc import LSMCSettings, solve_lsmc
from zenswarm.control.fbsde.riccati import lsmc_limit, scalar_riccati
from zenswarm.core.errors import ZenswarmError

# additive adversary, mild terminal weight (the scheme's bias is small and smooth)
A, B, C, SIG, R, Q, G = 0.2, 1.0, 0.5, 0.5, 2.0, 5.0, 4.0
K_REPS = 8


def run(paths, seed, dt=0.01, spread=0.5, game=None):
    game = game or scalar_linear_game(A, B, C, SIG, R, Q, G)
    return solve_lsmc(game, [1.0], make_basis("poly", 1, 2), LSMCSettings(dt=dt, paths=paths, seed=seed,
                                                                         x0_spread=spread))


def replicate(paths, first_seed=0, **kw):
    """(K, 4): value at x0 and the three coefficients at t = 0.5."""
    out = []
    for seed in range(first_seed, first_seed + K_REPS):
        r = run(paths, seed, **kw)
        out.append([r.value_at_x0, *r.alphas[len(r.ts) // 2]])
    return np.array(out)


def test_scheme_limit_converges_to_riccati_at_first_order():
    p, r = scalar_riccati(A, B, C, SIG, R, Q, G, [0.0])
    errs = [abs(lsmc_limit(A, B, C, SIG, R, Q, G, 1.0, n)[0][0] - p[0]) for n in (100, 200, 400)]
    assert errs[0] / errs[1] == pytest.approx(2, rel=0.1) and errs[1] / errs[2] == pytest.approx(2, rel=0.1)


def test_closed_form_riccati_solves_the_ode():
    ts = np.linspace(0, 1, 11)
    p, r = scalar_riccati(A, B, C, SIG, R, Q, G, ts)
    h = 1e-6
    p2, r2 = scalar_riccati(A, B, C, SIG, R, Q, G, ts[1:-1] + h)
    p1, r1 = scalar_riccati(A, B, C, SIG, R, Q, G, ts[1:-1] - h)
    k = B**2 / R - C**2 / Q
    np.testing.assert_allclose((p2 - p1) / (2 * h), -2 * A * p[1:-1] + 2 * p[1:-1] ** 2 * k, rtol=1e-6)
    np.testing.assert_allclose((r2 - r1) / (2 * h), -SIG**2 * p[1:-1], rtol=1e-6)
    assert p[-1] == G and r[-1] == 0


def test_lsmc_matches_riccati_within_monte_carlo_tolerance():
    est = replicate(4000)
    mean, s = est.mean(0), est.std(0, ddof=1)
    pl, rl = lsmc_limit(A, B, C, SIG, R, Q, G, 1.0, 100)
    limit = np.array([pl[0] + rl[0], rl[50], 0.0, pl[50]])
    assert np.all(np.abs(mean - limit) <= 4 * s / math.sqrt(K_REPS)), (mean, limit, s)
    # against the continuous Riccati solution: add the scheme's (known) time-step bias
    p, r = scalar_riccati(A, B, C, SIG, R, Q, G, [0.0, 0.5])
    exact = np.array([p[0] + r[0], r[1], 0.0, p[1]])
    assert np.all(np.abs(mean - exact) <= 4 * s / math.sqrt(K_REPS) + np.abs(limit - exact) + 1e-12)
    assert s[0] < 0.02 * exact[0]  # and the estimate is useful: 2 % per run at 4000 paths


def test_monte_carlo_error_shrinks_like_one_over_sqrt_paths():
    small, large = replicate(500, 100), replicate(4000, 200)
    ratio = large.std(0, ddof=1) / small.std(0, ddof=1)
    assert np.all((0.12 <= ratio) & (ratio <= 0.75)), ratio


def test_fixed_seed_is_reproducible():
    a, b, c = run(500, 7), run(500, 7), run(500, 8)
    assert np.array_equal(a.alphas, b.alphas) and np.array_equal(a.X, b.X)
    assert not np.array_equal(a.alphas, c.alphas)


def test_report_example_at_large_Q_matches_lqr():
    """Q = 50,000 with the report's state-dependent adversary: on the same paths it equals Q = inf
    (LQR) to < 0.1 % (the adversary's weight c^2 x^2 / Q is ~1e-5 of b^2 / R), and the LQR
    coefficients match the closed form within Monte Carlo tolerance (as above, K seeds)."""
    big = report_linear(50_000.0, paths=4000, dt=0.004, seed=1, x0_spread=0.5)
    lqr = report_linear(math.inf, paths=4000, dt=0.004, seed=1, x0_spread=0.5)
    np.testing.assert_allclose(big.alphas, lqr.alphas, rtol=1e-3, atol=1e-3 * np.abs(lqr.alphas).max())
    est = np.array([report_linear(math.inf, paths=4000, dt=0.004, seed=s, x0_spread=0.5).alphas[[0, 125, 225]]
                    for s in range(K_REPS)])  # (K, 3 times, 3 coefficients)
    mean, s = est.mean(0), est.std(0, ddof=1)
    pl, rl = lsmc_limit(0.2, 1.0, 0.0, 0.5, 2.0, math.inf, 40.0, 1.0, 250)
    limit = np.stack([rl[[0, 125, 225]], np.zeros(3), pl[[0, 125, 225]]], axis=1)
    assert np.all(np.abs(mean - limit) <= 4 * s / math.sqrt(K_REPS) + 1e-9)
    ref = lqr_coefficients(np.array([0.0, 0.5, 0.9]))
    assert np.all(np.abs(mean - ref) <= 4 * s / math.sqrt(K_REPS) + np.abs(limit - ref) + 1e-9)


def test_feedback_laws_and_isaacs_saddle():
    game = scalar_linear_game(A, B, C, SIG, R, Q, G)
    rng = np.random.default_rng(0)
    x, vx = rng.normal(size=(5, 1)), rng.normal(size=(5, 1))
    u, v = game.controls(0.0, x, vx)
    np.testing.assert_allclose(u, -B * vx / R)
    np.testing.assert_allclose(v, C * vx / Q)
    H = game.hamiltonian(0.0, x, vx, u, v)
    for du in (-0.1, 0.1):  # min over u, max over v at the saddle
        assert np.all(game.hamiltonian(0.0, x, vx, u + du, v) > H)
        assert np.all(game.hamiltonian(0.0, x, vx, u, v + du) < H)
    # the driver is the Hamiltonian at the saddle minus the drift term (eq. 177 vs eq. 168)
    np.testing.assert_allclose(game.driver(0.0, x, vx), H - (vx * game.f(0.0, x)).sum(-1))


def test_risk_sensitive_matches_exponential_closed_form():
    """No control (b = 0): V(0, x0) = eps ln E exp(g x_T^2 / eps) with x_T Gaussian. The game with
    L = Sigma and Q = eps reproduces it (the report's 'Q = I/eps' would not)."""
    a, sig, g, eps, x0, T = 0.2, 0.5, 1.0, 10.0, 1.0, 1.0
    mu, var = x0 * math.exp(a * T), sig**2 * (math.exp(2 * a * T) - 1) / (2 * a)
    theta = g / eps
    closed = eps * (-0.5 * math.log(1 - 2 * theta * var) + theta * mu**2 / (1 - 2 * theta * var))
    p, r = scalar_riccati(a, 0.0, sig, sig, 1.0, eps, g, [0.0])
    assert p[0] * x0**2 + r[0] == pytest.approx(closed, rel=1e-9)
    with pytest.raises(ZenswarmError, match="escapes to infinity"):  # the report's Q = I/eps: no finite value
        scalar_riccati(a, 0.0, sig, sig, 1.0, 1.0 / eps, g, [0.0])
    game = risk_sensitive(scalar_linear_game(a, 0.0, 0.0, sig, 1.0, math.inf, g), eps)
    est = np.array([run(4000, s, game=game).value_at_x0 for s in range(K_REPS)])
    pl, rl = lsmc_limit(a, 0.0, sig, sig, 1.0, eps, g, 1.0, 100)
    assert abs(est.mean() - (pl[0] + rl[0])) <= 4 * est.std(ddof=1) / math.sqrt(K_REPS)
    assert abs(pl[0] + rl[0] - closed) < 0.01 * closed


def test_rbf_basis_also_recovers_the_value():
    game = scalar_linear_game(A, B, C, SIG, R, Q, G)
    basis = make_basis("rbf", 1, centers=np.linspace(-2, 4, 7), width=1.0)  # covers the paths
    r = solve_lsmc(game, [1.0], basis, LSMCSettings(dt=0.01, paths=4000, seed=0, x0_spread=0.5, solver="normal"))
    p, rr = scalar_riccati(A, B, C, SIG, R, Q, G, [0.0])
    assert r.value_at_x0 == pytest.approx(p[0] + rr[0], rel=0.05)  # ~2 % MC + basis error


@pytest.mark.parametrize("kwargs, message", [
    ({"sigma": 0.0}, "sigma must be finite and > 0"),
    ({"R": -1.0}, "R must be finite and > 0"),
    ({"Q": 0.0}, "Q must be > 0"),
    ({"a": float("nan")}, "a must be finite"),
    ({"terminal_weight": -1.0}, "terminal-weight must be finite and >= 0"),
])
def test_bad_games_are_clear_errors(kwargs, message):
    args = dict(a=A, b=B, c=C, sigma=SIG, R=R, Q=Q, terminal_weight=G) | kwargs
    with pytest.raises(ZenswarmError, match=message):
        scalar_linear_game(**args)


def test_bad_settings_and_escape():
    with pytest.raises(ZenswarmError, match="horizon must be finite and > 0"):
        LSMCSettings(horizon=0.0)
    with pytest.raises(ZenswarmError, match="dt must be finite"):
        LSMCSettings(dt=float("nan"))
    with pytest.raises(ZenswarmError, match="escapes to infinity"):
        scalar_riccati(0.0, 1.0, 3.0, 0.5, 2.0, 1.0, 40.0, [0.0])


def test_cole_hopf_reference_matches_riccati():
    from zenswarm.control.fbsde.reference import cole_hopf_value

    for g in (4.0, 40.0):
        p, r = scalar_riccati(A, B, C, SIG, R, Q, g, [0.0])
        k = B**2 / R - C**2 / Q
        assert cole_hopf_value(lambda x: A * x, SIG, k, lambda x: g * x**2, 1.0, 1.0) == pytest.approx(
            p[0] + r[0], rel=2e-5)


def test_importance_sampled_lsmc_matches_pde_on_the_nonlinear_drift():
    """dx = (4 cos x + u + 0.5 v) dt + 0.5 dW, Q = 5, g = 40 x^2. The plain scheme (pass 1) scatters
    by several units across seeds here (uncontrolled paths crowd near pi/2, far from where the
    equilibrium goes); resampling along the feedback (passes 2-3) fixes it. Tolerance: 4 sd / sqrt(K)
    plus 2.5 % for the time step (pass 3 sits 1.5 % above the PDE at dt = 0.01, 1.2 % at 0.004)."""
    from zenswarm.control.fbsde.lsmc import solve_lsmc_iterated
    from zenswarm.control.fbsde.reference import cole_hopf_value

    game = scalar_linear_game(4.0, B, C, SIG, R, Q, 40.0, drift=lambda t, x: 4.0 * np.cos(x))
    runs = [solve_lsmc_iterated(game, [1.0], make_basis("poly", 1, 2), LSMCSettings(dt=0.01, paths=2000, seed=s), 3)
            for s in range(4)]
    values = np.array([[r.value_at_x0 for r in passes] for passes in runs])  # (K, passes)
    exact = cole_hopf_value(lambda x: 4.0 * np.cos(x), SIG, B**2 / R - C**2 / Q, lambda x: 40.0 * x**2, 1.0, 1.0)
    last = values[:, -1]
    assert abs(last.mean() - exact) <= 4 * last.std(ddof=1) / 2 + 0.025 * exact, (values, exact)
    assert last.std(ddof=1) < 0.25 * values[:, 0].std(ddof=1)


def test_two_dimensional_game_matches_matrix_riccati():
    """n = 2 with a 6-function quadratic basis against the continuous game Riccati equation shared
    with GT-DDP (V = 1/2 x'P x + r, P(T) = 2 G, r' = -1/2 tr(Sigma Sigma' P)). Tolerance: 4 sd/sqrt(K)
    plus 3 % for the time step (the scalar analogue's bias at dt = 0.01 is 1.5 %)."""
    from scipy.integrate import trapezoid

    from zenswarm.control.ddp.riccati import continuous_game_riccati
    from zenswarm.control.fbsde.game import linear_game

    A2, B2, C2 = np.array([[0.0, 1.0], [-0.5, -0.2]]), np.array([[0.0], [1.0]]), np.array([[0.3], [0.5]])
    S2, R2, Q2, G2, x0 = 0.5 * np.eye(2), np.array([[1.0]]), np.array([[5.0]]), np.diag([2.0, 1.0]), np.array([1.0, 0.5])
    ts = np.linspace(0, 1, 401)
    P = continuous_game_riccati(A2, B2, C2, np.zeros((2, 2)), R2, Q2, 2 * G2, 1.0, ts)
    exact = 0.5 * x0 @ P[0] @ x0 + 0.5 * trapezoid([np.trace(S2 @ S2.T @ p) for p in P], ts)
    game = linear_game(A2, B2, C2, S2, R2, Q2, G2)
    basis = make_basis("poly", 2, 2)
    vals = np.array([solve_lsmc(game, x0, basis, LSMCSettings(dt=0.01, paths=4000, seed=s, x0_spread=0.5,
                                                              solver="normal")).value_at_x0 for s in range(4)])
    assert abs(vals.mean() - exact) <= 4 * vals.std(ddof=1) / 2 + 0.03 * exact, (vals, exact)
    u, v = solve_lsmc(game, x0, basis, LSMCSettings(dt=0.01, paths=4000, seed=0, x0_spread=0.5,
                                                     solver="normal")).feedback(0, x0[None])
    np.testing.assert_allclose(u[0], -np.linalg.solve(R2, B2.T @ P[0] @ x0), rtol=0.15)  # MC + bias


def test_normal_equation_solver_agrees_with_svd():
    game = scalar_linear_game(A, B, C, SIG, R, Q, G)
    for spread in (0.0, 0.5):  # spread 0: the rank-deficient t = 0 step falls back to the SVD
        a = run(2000, 0, spread=spread, game=game)
        b = solve_lsmc(game, [1.0], make_basis("poly", 1, 2), LSMCSettings(dt=0.01, paths=2000, seed=0,
                                                                           x0_spread=spread, solver="normal"))
        np.testing.assert_allclose(b.alphas, a.alphas, rtol=1e-7, atol=1e-8)
    with pytest.raises(ZenswarmError, match="unknown regression solver 'qr'"):
        LSMCSettings(solver="qr")
