"""GT-DDP against closed forms: game Riccati (discrete and continuous), a brute-force saddle point,
LQR without the maximiser, the report's Schur-complement gains, and the report's examples."""

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from zenswarm.control.ddp.backward import SaddleFailure, backward_pass, report_gains
from zenswarm.control.ddp.continuous import solve_continuous
from zenswarm.control.ddp.derivatives import Expansion, compare, expand
from zenswarm.control.ddp.discrete import rollout, solve_discrete
from zenswarm.control.ddp.problem import discretize
from zenswarm.control.ddp.riccati import continuous_game_riccati, discrete_game_riccati
from zenswarm.control.ddp.settings import DDPSettings
from zenswarm.control.ddp.systems.lq import (
    lq_continuous_reference,
    lq_discrete,
    lq_discrete_reference,
    lq_from_toml_text,
    lq_problem,
)
from zenswarm.control.ddp.systems.pendulum import pendulum
from zenswarm.control.ddp.systems.quadrotor import quadrotor
from zenswarm.core.errors import ScenarioError, ZenswarmError

LQ = """
A = [[0.0, 1.0], [-1.0, 0.1]]
B = [[0.0], [1.0]]
C = [[0.3], [0.5]]
Q_x = [[1.0, 0.0], [0.0, 1.0]]
R_u = [[1.0]]
R_v = [[4.0]]
Q_f = [[10.0, 0.0], [0.0, 10.0]]
x0 = [1.0, 0.0]
N = {N}
dt = {dt}
"""


def lq(N=50, dt=0.02, **replace):
    text = LQ.format(N=N, dt=dt)
    for key, value in replace.items():
        text = "\n".join(f"{key} = {value}" if line.startswith(f"{key} ") else line for line in text.splitlines())
    return lq_from_toml_text(text)


@pytest.mark.parametrize("method", ["analytic", "complex-step", "finite-difference"])
def test_lq_game_one_iteration_matches_discrete_riccati(method):
    spec = lq()
    P, K_u, K_v = lq_discrete_reference(spec)
    r = solve_discrete(lq_discrete(spec), DDPSettings(derivatives=method))
    tol = 1e-8 if method == "finite-difference" else 1e-10
    assert r.converged and r.iterations_to_converge == 1 and r.iterations == 1
    x0 = spec.matrices()["x0"]
    assert r.costs[-1] == pytest.approx(0.5 * x0 @ P[0] @ x0, rel=tol)
    np.testing.assert_allclose(r.K_u, K_u, atol=tol * 100)
    np.testing.assert_allclose(r.K_v, K_v, atol=tol * 100)
    np.testing.assert_allclose(r.Vxx0, P[0], atol=tol * 100)


def test_lq_game_matches_brute_force_saddle_point():
    """Stack all controls: the open-loop saddle of the quadratic in (U, V) (zero-sum LQ games have
    the same equilibrium trajectory and value in open loop and feedback)."""
    spec = lq(N=6, dt=0.1)
    M, N, dt, n = spec.matrices(), 6, 0.1, 2
    Ad, Bd, Cd = np.eye(n) + M["A"] * dt, M["B"] * dt, M["C"] * dt
    S = np.vstack([np.linalg.matrix_power(Ad, k) for k in range(N + 1)])
    T = np.zeros(((N + 1) * n, 2 * N))
    for k in range(N + 1):
        for j in range(k):
            Pk = np.linalg.matrix_power(Ad, k - 1 - j)
            T[k * n:(k + 1) * n, j], T[k * n:(k + 1) * n, N + j] = (Pk @ Bd)[:, 0], (Pk @ Cd)[:, 0]
    Qb = np.zeros(((N + 1) * n,) * 2)
    for k in range(N):
        Qb[k * n:(k + 1) * n, k * n:(k + 1) * n] = M["Q_x"] * dt
    Qb[N * n:, N * n:] = M["Q_f"]
    Rb = np.diag([M["R_u"][0, 0] * dt] * N + [-M["R_v"][0, 0] * dt] * N)
    W = -np.linalg.solve(T.T @ Qb @ T + Rb, T.T @ Qb @ S @ M["x0"])
    X = S @ M["x0"] + T @ W
    r = solve_discrete(lq_discrete(spec))
    assert r.costs[-1] == pytest.approx(0.5 * X @ Qb @ X + 0.5 * W @ Rb @ W, rel=1e-12)
    np.testing.assert_allclose(r.us[:, 0], W[:N], atol=1e-10)
    np.testing.assert_allclose(r.vs[:, 0], W[N:], atol=1e-10)


def test_without_maximiser_equals_lqr():
    spec = lq(N=2000, dt=0.01, C="[]", R_v="[]")
    M = spec.matrices()
    r = solve_discrete(lq_discrete(spec), DDPSettings(derivatives="analytic"))
    dt = spec.dt
    P_inf = solve_discrete_are(np.eye(2) + M["A"] * dt, M["B"] * dt, M["Q_x"] * dt, M["R_u"] * dt)
    np.testing.assert_allclose(r.Vxx0, P_inf, rtol=1e-6)
    K_inf = -np.linalg.solve(M["R_u"] * dt + dt**2 * M["B"].T @ P_inf @ M["B"],
                             dt * M["B"].T @ P_inf @ (np.eye(2) + M["A"] * dt))
    np.testing.assert_allclose(r.K_u[0], K_inf, rtol=1e-6)
    assert r.vs.shape == (2000, 0)
    # a very expensive maximiser approaches the same LQR solution
    costly = solve_discrete(lq_discrete(lq(N=2000, dt=0.01, R_v="[[1e9]]")), DDPSettings(derivatives="analytic"))
    np.testing.assert_allclose(costly.Vxx0, P_inf, rtol=1e-6)


def test_backward_pass_equals_report_schur_gains():
    rng = np.random.default_rng(3)
    n, m, q = 3, 2, 2
    def sym(k, shift):
        a = rng.normal(size=(k, k))
        return a @ a.T + shift * np.eye(k)
    exp = Expansion(fx=rng.normal(size=(1, n, n)), fu=rng.normal(size=(1, n, m)), fv=rng.normal(size=(1, n, q)),
                    lx=rng.normal(size=(1, n)), lu=rng.normal(size=(1, m)), lv=rng.normal(size=(1, q)),
                    lxx=sym(n, 1)[None], luu=sym(m, 5)[None], lvv=-sym(q, 50)[None],
                    lux=rng.normal(size=(1, m, n)), lvx=rng.normal(size=(1, q, n)), luv=rng.normal(size=(1, m, q)),
                    phi_x=rng.normal(size=n), phi_xx=0.1 * sym(n, 0))
    g = backward_pass(exp)
    A, Bu, Bv, V, Vx = exp.fx[0], exp.fu[0], exp.fv[0], exp.phi_xx, exp.phi_x
    l_u, l_v, K_u, K_v = report_gains(  # eq. 152 then eqs. 154-157
        exp.lu[0] + Bu.T @ Vx, exp.lv[0] + Bv.T @ Vx, exp.luu[0] + Bu.T @ V @ Bu, exp.lvv[0] + Bv.T @ V @ Bv,
        exp.luv[0] + Bu.T @ V @ Bv, exp.lux[0] + Bu.T @ V @ A, exp.lvx[0] + Bv.T @ V @ A)
    np.testing.assert_allclose(g.l_u[0], l_u, atol=1e-12)
    np.testing.assert_allclose(g.l_v[0], l_v, atol=1e-12)
    np.testing.assert_allclose(g.K_u[0], K_u, atol=1e-12)
    np.testing.assert_allclose(g.K_v[0], K_v, atol=1e-12)


def test_continuous_lq_matches_continuous_riccati():
    spec = lq()
    r = solve_continuous(lq_problem(spec), DDPSettings(tolerance=1e-9))
    P0 = lq_continuous_reference(spec)[0]
    M = spec.matrices()
    np.testing.assert_allclose(r.Vxx0, P0, rtol=1e-5)
    np.testing.assert_allclose(r.K_u[0], -np.linalg.solve(M["R_u"], M["B"].T @ P0), rtol=1e-5)
    np.testing.assert_allclose(r.K_v[0], np.linalg.solve(M["R_v"], M["C"].T @ P0), rtol=1e-5)
    assert r.costs[-1] == pytest.approx(0.5 * M["x0"] @ P0 @ M["x0"], rel=1e-4)


def test_discrete_riccati_converges_to_continuous_at_first_order():
    spec = lq()
    M = spec.matrices()
    P_c = lq_continuous_reference(spec)[0]
    errors = []
    for steps in (50, 100, 200):
        P = discrete_game_riccati(M["A"], M["B"], M["C"], M["Q_x"], M["R_u"], M["R_v"], M["Q_f"], 1.0 / steps, steps)[0]
        errors.append(np.abs(P[0] - P_c).max())
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.1)
    assert errors[1] / errors[2] == pytest.approx(2.0, rel=0.1)


def test_pendulum_both_solvers_converge_to_the_same_game():
    p = pendulum()
    d = solve_discrete(discretize(p), DDPSettings(max_iterations=30))
    c = solve_continuous(p, DDPSettings(max_iterations=30))
    assert d.converged and c.converged
    assert d.iterations_to_converge <= 10 and c.iterations_to_converge <= 6  # report: ~10 and 4
    assert d.costs[-1] < 0.5 * d.costs[0]
    # the two formulations differ by the Euler step: O(dt) (halving dt halves the gap)
    fine = pendulum(steps=200)
    d2, c2 = solve_discrete(discretize(fine)), solve_continuous(fine)
    gap1, gap2 = abs(d.costs[-1] - c.costs[-1]), abs(d2.costs[-1] - c2.costs[-1])
    assert gap2 < 0.6 * gap1
    assert np.abs(d2.xs - c2.xs).max() < 0.6 * np.abs(d.xs - c.xs).max()
    # the maximiser acts against the minimiser: same channel, v = -(R_u / R_v) u at the saddle
    np.testing.assert_allclose(c.vs, -0.01 * c.us, atol=1e-3 * np.abs(c.us).max())


def test_quadrotor_flip_continuous():
    q = quadrotor()
    r = solve_continuous(q, DDPSettings(max_iterations=12))
    assert r.costs[-1] < 0.02 * r.costs[0]
    assert r.xs[-1, 4] == pytest.approx(2 * np.pi, abs=0.05)  # pitch through 2 pi
    assert np.abs(r.xs[-1, :3]).max() < 0.1  # and back near the start position (10 cm)


def test_quadrotor_jacobian_checks():
    q = quadrotor(steps=5)
    rng = np.random.default_rng(0)
    xs, us, vs = rng.normal(size=(6, 16)) * 0.3, rng.normal(size=(5, 4)) * 10, rng.normal(size=(5, 4)) * 10
    cs = expand(q.f, q.running_cost, q.terminal_cost, xs, us, vs, "complex-step")
    fd = expand(q.f, q.running_cost, q.terminal_cost, xs, us, vs, "finite-difference")
    assert max(compare(fd, cs).values()) < 1e-5


def test_saddle_failure_is_named_or_regularised():
    spec = lq(R_v="[[0.01]]")  # a cheap maximiser: no saddle point
    with pytest.raises(ZenswarmError, match="no saddle point"):
        lq_discrete_reference(spec)
    with pytest.raises(SaddleFailure, match=r"saddle-point condition fails at step \d+: .*Q_vv"):
        solve_discrete(lq_discrete(spec), DDPSettings(on_saddle_failure="raise"))
    r = solve_discrete(lq_discrete(spec), DDPSettings(max_iterations=5))
    assert not r.converged
    with pytest.raises(ZenswarmError, match="unknown derivative method 'magic'"):
        DDPSettings(derivatives="magic")


def test_continuous_needs_concave_maximiser_cost():
    spec = lq()
    p = lq_problem(spec)
    bad = type(p)(p.name, p.f, lambda x, u, v: p.running_cost(x, u, v) + 10 * (v**2).sum(-1), p.terminal_cost,
                  x0=p.x0, n_u=1, n_v=1, horizon=p.horizon, steps=p.steps)
    with pytest.raises(ZenswarmError, match="L_vv < 0"):
        solve_continuous(bad)


@pytest.mark.parametrize("edit, message", [
    ("R_uu = [[1.0]]", r":\d+: unknown key 'R_uu'"),
    ("R_u = [[-1.0]]", r":6: R_u must be positive definite"),
    ("N = 0", r":10: N must be in 1\.\.100000"),
    ("dt = -0.1", r":11: dt must be > 0"),
    ("dt = nan", r"dt must be > 0"),
    ("Q_f = [[1.0, 0.0], [0.0, nan]]", r"Q_f must be finite"),
    ("B = [[0.0, 1.0], [1.0]]", r"B rows must all have the same length"),
    ("C = [[0.3]]", r"C must have shape \(2, 1\)"),
])
def test_bad_lq_files_are_clear_errors(edit, message):
    key = edit.split()[0]
    text = LQ.format(N=50, dt=0.02)
    lines = [edit if line.startswith(f"{key} ") else line for line in text.splitlines()]
    if key not in [line.split()[0] for line in text.splitlines() if line]:
        lines.append(edit)
    with pytest.raises(ScenarioError, match=message):
        lq_from_toml_text("\n".join(lines), "game.toml")


def test_continuous_riccati_helper_matches_scalar_closed_form():
    # scalar: -p' = 2 a p + q - s p^2 with a = 0, q = 0: p(t) = 1 / (1/pT + s (T - t))
    P = continuous_game_riccati(np.zeros((1, 1)), np.ones((1, 1)), np.ones((1, 1)), np.zeros((1, 1)),
                                np.ones((1, 1)), 4 * np.ones((1, 1)), 2 * np.ones((1, 1)), 1.0)
    assert P[0, 0, 0] == pytest.approx(1 / (0.5 + 0.75), rel=1e-8)


def test_rollout_is_deterministic_and_finite():
    g = discretize(pendulum())
    us, vs = g.initial_controls()
    xs1, c1 = rollout(g, us, vs)
    xs2, c2 = rollout(g, us, vs)
    assert c1 == c2 and np.isfinite(c1)


def test_check_mode_reports_the_gap_between_derivative_methods():
    spec = lq()
    r = solve_discrete(lq_discrete(spec), DDPSettings(derivatives="analytic", check_derivatives=True))
    gap = r.info["derivative_check"]
    assert gap.pop("against") == "complex-step" and max(gap.values()) < 1e-9
    c = solve_continuous(pendulum(steps=20), DDPSettings(max_iterations=1, check_derivatives=True))
    gap = c.info["derivative_check"]
    assert gap.pop("against") == "finite-difference" and 0 < max(gap.values()) < 1e-6


def test_discrete_quadrotor_at_coarse_dt_is_reported_as_stalled():
    """At dt = 0.02 the cheap maximiser breaks Q_vv < 0 (B_v'V_xx B_v ~ dt^2 vs L_vv ~ dt): the
    report's caveat about discrete GT-DDP. The solver must say so, not claim convergence."""
    r = solve_discrete(discretize(quadrotor()), DDPSettings(max_iterations=3))
    assert not r.converged and r.info.get("stalled")
    with pytest.raises(SaddleFailure, match="step 98"):
        solve_discrete(discretize(quadrotor()), DDPSettings(on_saddle_failure="raise"))
