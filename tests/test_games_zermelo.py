"""Zermelo navigation: closed forms against brute force and independent integration."""

import math

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wind import REPORT_VORTICES, AffineWind, UniformWind, wind_from_dict
from zenswarm.games import zermelo as z
from zenswarm.games import zermelo_shoot as zs

REPORT_WIND = UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))


def quad_displacement(wind, t0, t1):
    return np.array([quad(lambda s, k=k: wind.at(s)[k], t0, t1, epsabs=1e-13, epsrel=1e-13)[0] for k in range(2)])


def brute_force_constant_wind(own, target, w, v, vt, n=200001):
    """Search every heading: relative position d0 + (vt - w - v e) t; its miss and time of closest approach."""
    theta = np.linspace(-np.pi, np.pi, n)
    e = np.stack([np.cos(theta), np.sin(theta)], axis=1)
    d0 = np.asarray(target, float) - own
    rel = np.asarray(vt, float) - w - v * e
    t = np.maximum(-(rel @ d0) / np.einsum("ij,ij->i", rel, rel), 0.0)
    miss = np.linalg.norm(d0 + t[:, None] * rel, axis=1)
    ok = miss < 1e-3
    return t[ok].min() if ok.any() else math.inf


@pytest.mark.parametrize("seed", range(6))
def test_constant_wind_closed_form_matches_brute_force_heading_search(seed):
    rng = np.random.default_rng(seed)
    own, target = rng.uniform(-5, 5, 2), rng.uniform(-5, 5, 2)
    w = rng.uniform(-0.5, 0.5, 2)
    vt = rng.uniform(-0.5, 0.5, 2) if seed % 2 else np.zeros(2)
    T = z.time_to_reach(own, target, UniformWind(tuple(w)), 0.0, 1.0, vt if seed % 2 else None)
    assert T == pytest.approx(brute_force_constant_wind(own, target, w, 1.0, vt), abs=2e-3)


def test_target_faster_than_pursuer_is_unreachable_or_head_on():
    wind = UniformWind((0.0, 0.0))
    assert z.time_to_reach([0, 0], [1, 0], wind, 0.0, 1.0, [2.0, 0.0]) == math.inf
    assert z.time_to_reach([0, 0], [3, 0], wind, 0.0, 1.0, [-2.0, 0.0]) == pytest.approx(1.0)


@pytest.mark.parametrize("vt", [None, [-0.4, -0.5]])
@pytest.mark.parametrize("t0", [0.0, 1.3, 4.0])
def test_time_varying_wind_heading_lands_on_target_and_is_first(vt, t0):
    own, target = np.array([1.0, -2.0]), np.array([-3.0, 2.5])
    T = z.time_to_reach(own, target, REPORT_WIND, t0, 1.0, vt)
    u = z.pursuit_command(own, target, REPORT_WIND, t0, 1.0, vt)
    assert np.linalg.norm(u) == pytest.approx(1.0)
    moved = np.zeros(2) if vt is None else np.asarray(vt) * T
    landing = own + u * T + quad_displacement(REPORT_WIND, t0, t0 + T)  # constant heading is optimal in w(t)
    np.testing.assert_allclose(landing, target + moved, atol=1e-9)
    # minimality: slightly earlier the reachable disk (radius v T') does not hold the target
    for Tp in np.linspace(0.05, T - 1e-4, 40):
        gap = np.linalg.norm(target + (0 if vt is None else np.asarray(vt) * Tp) - own
                             - quad_displacement(REPORT_WIND, t0, t0 + Tp))
        assert gap > Tp


def test_displacement_matches_adaptive_quadrature():
    for T in (0.1, 2.6, 7.5, 31.0):
        np.testing.assert_allclose(z.displacement(REPORT_WIND, 0.4, T), quad_displacement(REPORT_WIND, 0.4, 0.4 + T),
                                   atol=1e-12)


def test_wind_at_or_above_airspeed_is_an_error_naming_the_condition():
    with pytest.raises(ZenswarmError, match="not below the airspeed"):
        z.time_to_reach([0, 0], [1, 1], UniformWind((1.0, 0.0)), 0.0, 1.0)
    with pytest.raises(ZenswarmError, match="not below the airspeed"):
        z.pursuit_command([0, 0], [5, 5], UniformWind(("1.2*cos(t)", "0")), 0.0, 1.0)
    with pytest.raises(ZenswarmError, match="airspeed must be a positive"):
        z.pursuit_command([0, 0], [5, 5], UniformWind((0.1, 0.0)), 0.0, 0.0)


def test_navigation_formula_is_the_costate_heading():
    """eq. 56 against lambda' = -J^T lambda, heading = -lambda/|lambda|, integrated along the same path."""
    wind = wind_from_dict(REPORT_VORTICES)

    def rhs(t, y):
        x, phi, lam = y[:2], y[2], y[3:]
        vel = np.array([math.cos(phi), math.sin(phi)]) + wind.velocity(x, t)
        J = wind.jacobian(x, t)
        return np.concatenate([vel, [zs.heading_rate(phi, J)], -J.T @ lam])

    phi0 = 0.7
    sol = solve_ivp(rhs, (0, 6), [1.0, 0.5, phi0, -math.cos(phi0), -math.sin(phi0)], rtol=1e-11, atol=1e-12)
    phi, lam = sol.y[2, -1], sol.y[3:, -1]
    assert math.cos(phi) == pytest.approx(-lam[0] / np.linalg.norm(lam), abs=1e-7)
    assert math.sin(phi) == pytest.approx(-lam[1] / np.linalg.norm(lam), abs=1e-7)


def test_shooting_in_uniform_wind_equals_the_closed_form():
    wind = UniformWind((0.3, -0.2))
    path = zs.zermelo_shoot([0, 0], [3, 1], wind, 0.0, 1.0)
    assert path.time == pytest.approx(z.time_to_reach([0, 0], [3, 1], wind, 0.0, 1.0), abs=1e-8)


def test_shooting_in_affine_wind_matches_direct_transcription():
    """An independent optimiser (piecewise-constant headings, RK4, SLSQP) finds the same minimum time."""
    from scipy.optimize import minimize

    wind = AffineWind([[0.0, 0.3], [-0.2, 0.0]], [0.1, 0.0])
    goal = np.array([3.0, 1.0])
    path = zs.zermelo_shoot([0, 0], goal, wind, 0.0, 1.0)
    np.testing.assert_allclose(path.states[-1], goal, atol=1e-7)
    N, sub = 24, 8

    def end(p):
        T, th = p[0], p[1:]
        x, h = np.zeros(2), T / (N * sub)
        f = lambda x, k: np.array([math.cos(th[k]), math.sin(th[k])]) + wind.velocity(x, 0.0)  # noqa: E731
        for k in range(N):
            for _ in range(sub):
                k1 = f(x, k); k2 = f(x + h / 2 * k1, k); k3 = f(x + h / 2 * k2, k); k4 = f(x + h * k3, k)  # noqa: E702
                x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x - goal

    th0 = math.atan2(goal[1], goal[0])
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        res = minimize(lambda p: p[0], np.r_[4.0, np.full(N, th0)], method="SLSQP",
                       constraints={"type": "eq", "fun": end}, options={"maxiter": 300, "ftol": 1e-12})
    assert res.success and np.linalg.norm(end(res.x)) < 1e-7
    assert path.time == pytest.approx(res.x[0], abs=2e-3)
    assert path.time <= res.x[0] + 1e-6  # the continuous optimum is never beaten by a discretised one


def test_zermelo_beats_pure_pursuit_in_crosswind():
    wind = UniformWind((0.0, 0.6))
    target = np.array([6.0, 0.0])

    def run(law):
        x, t, dt = np.zeros(2), 0.0, 0.002
        while np.linalg.norm(target - x) > 0.01 and t < 50:
            x = x + dt * (law(x) + wind.at(t))
            t += dt
        return t

    t_zermelo = run(lambda x: z.pursuit_command(x, target, wind, 0.0, 1.0))
    t_pure = run(lambda x: z.pure_pursuit_command(x, target, 1.0))
    assert t_zermelo == pytest.approx(z.time_to_reach([0, 0], target, wind, 0.0, 1.0), abs=0.02)
    assert t_pure > t_zermelo + 0.2


def test_frozen_method_for_non_uniform_wind_is_the_local_closed_form():
    wind = wind_from_dict(REPORT_VORTICES)
    own, target = np.array([1.0, 0.5]), np.array([3.0, 1.0])
    local = UniformWind(tuple(float(c) for c in wind.velocity(own, 0.0)))
    np.testing.assert_allclose(z.pursuit_command(own, target, wind, 0.0, 1.0, method="frozen"),
                               z.pursuit_command(own, target, local, 0.0, 1.0))
    with pytest.raises(ZenswarmError, match="unknown method 'fast'"):
        z.pursuit_command(own, target, wind, 0.0, 1.0, method="fast")


def test_outrunning_target_falls_back_to_the_stroboscopic_law():
    own, target, fast = np.array([0.0, 0.0]), np.array([2.0, 1.0]), np.array([3.0, 0.0])
    assert z.time_to_reach(own, target, REPORT_WIND, 0.5, 1.0, fast) == math.inf
    np.testing.assert_allclose(z.pursuit_command(own, target, REPORT_WIND, 0.5, 1.0, fast),
                               z.pursuit_command(own, target, REPORT_WIND, 0.5, 1.0))
    np.testing.assert_allclose(z.pursuit_command(target, target, REPORT_WIND, 0.5, 1.0), [0.0, 0.0])
