"""Suicidal pedestrian game: closed forms against integration of the dynamics and closed-loop play."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from zenswarm.core.errors import ZenswarmError
from zenswarm.games import spdg as S

G = S.REPORT  # v_e = 1, v_p = 0.6, R = 0.7, l = 0.5 (figure 10)


def test_bup_and_tau_max_for_the_report_parameters():
    assert S.bup(G) == pytest.approx(math.acos(-0.6), abs=1e-15) == pytest.approx(2.214297435588181)
    tm = S.tau_max(G)
    assert tm == pytest.approx(1.0974379738743802, abs=1e-10)
    x = S.family(S.bup(G), np.linspace(1e-6, tm, 500)[:-1], G)[:, 0]
    assert np.all(x > 0)  # the first root of eq. 53
    lhs = (G.capture_radius + G.pursuer_speed * tm) * math.sin(S.bup(G) - G.c * tm)
    assert lhs == pytest.approx(G.turn_radius - G.turn_radius * math.cos(G.c * tm), abs=1e-12)


def test_usable_part_is_where_the_pursuer_can_penetrate():
    for s in np.linspace(-math.pi, math.pi, 37):
        point = G.capture_radius * np.array([math.sin(s), math.cos(s)])
        normal = point / G.capture_radius
        # min over phi, max over u of n . f  (u drops out on the circle)
        best = min(max(normal @ S.reduced_dynamics(point, phi, u, G) for u in (-1, 0, 1))
                   for phi in np.linspace(-math.pi, math.pi, 181))
        if abs(math.cos(s) + G.alpha) > 2e-2:
            assert (best < 0) == bool(S.is_usable(s, G))


@pytest.mark.parametrize("g", [G, S.SpdgParameters(1.0, 1.0, 0.7, 0.0), S.SpdgParameters(1.3, 0.8, 0.5, 0.2)])
def test_barrier_solves_the_retrograde_path_equations(g):
    """Integrate x and the costate nu backwards from the BUP with u = -1, phi = atan2(nu_x, nu_y)."""
    s_bar = S.bup(g)

    def retro(tau, z):
        x, y, nx, ny = z
        phi, u = math.atan2(nx, ny), -1.0
        f = S.reduced_dynamics([x, y], phi, u, g)
        return [-f[0], -f[1], g.c * u * ny, -g.c * u * nx]  # d/dtau = -d/dt

    start = [g.capture_radius * math.sin(s_bar), g.capture_radius * math.cos(s_bar), math.sin(s_bar), math.cos(s_bar)]
    tau = np.linspace(0, S.tau_max(g), 50)
    sol = solve_ivp(retro, (0, tau[-1]), start, t_eval=tau, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(sol.y[:2].T, S.family(s_bar, tau, g), atol=1e-8)
    for x, y, nx, ny in sol.y.T:  # semipermeable: min_phi max_u nu . f = 0 along it
        phi = math.atan2(nx, ny)
        assert np.array([nx, ny]) @ S.reduced_dynamics([x, y], phi, -1.0, g) == pytest.approx(0.0, abs=1e-8)


def test_znp_family_reaches_the_terminal_point_and_eq70_typo_would_not():
    g = S.SpdgParameters(1.0, 1.0, 0.7, 0.0)  # equal speeds, point capture: eqs. 69-70
    for phi_f in (2.0, 2.6, math.pi, 3.5):
        tau0 = 0.9
        start = S.family(phi_f, tau0, g)
        phi0 = phi_f - g.c * tau0

        def fwd(t, z):
            return S.reduced_dynamics(z, phi0 + g.c * t, -1.0, g)  # eq. 57: phi' = v_e / R

        sol = solve_ivp(fwd, (0, tau0), start, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(sol.y[:, -1], [0.0, 0.0], atol=1e-8)
        typo = np.array([start[0], g.turn_radius * math.sin(g.c * tau0) + tau0 * math.sin(phi_f - g.c * tau0)])
        typo_end = solve_ivp(fwd, (0, tau0), typo, rtol=1e-11, atol=1e-12).y[:, -1]
        if abs(math.sin(phi_f - g.c * tau0) - math.cos(phi_f - g.c * tau0)) > 0.1:
            assert np.linalg.norm(typo_end) > 0.05


def test_time_to_capture_is_reached_by_the_optimal_trajectory():
    for point in ([0.3, 1.0], [0.55, 0.3], [-0.2, 1.2]):
        T = float(S.time_to_capture(np.array(point), G))
        run = S.simulate(point, G, dt=1e-3)
        assert run.outcome == "capture" and run.time == pytest.approx(T, abs=5e-3)


def test_closed_loop_play_confirms_the_barrier():
    bar = S.barrier(G, n=200, both=False)
    for k in (40, 90, 140, 185):
        d = bar[k + 1] - bar[k - 1]
        normal = np.array([d[1], -d[0]]) / np.hypot(*d)  # points out of the capture zone
        for sign, expected in ((-1, "capture"), (+1, "escape")):
            start = bar[k] + sign * 0.03 * normal
            assert S.classify(start, G)[0] == expected
            assert S.simulate(start, G, dt=4e-3).outcome == expected
            mirrored = start * np.array([-1, 1])
            assert S.classify(mirrored, G)[0] == expected


def test_classification_agrees_with_simulation_on_random_points():
    rng = np.random.default_rng(5)
    for point in rng.uniform([-1.2, -0.8], [1.2, 2.0], size=(12, 2)):
        outcome, T = S.classify(point, G)
        assert S.simulate(point, G, dt=4e-3).outcome == outcome


def test_fast_boundary_at_alpha_one_is_the_point_capture_barrier():
    g = S.SpdgParameters(1.0, 1.0, 0.7, 0.0)
    curve, theta_max = S.fast_boundary(1.0, n=200)
    np.testing.assert_allclose(curve * g.turn_radius, S.barrier(g, n=200), atol=1e-9)
    assert theta_max == pytest.approx(g.c * S.tau_max(g))
    fast, _ = S.fast_boundary(2.0)
    assert np.abs(fast).max() > np.abs(curve).max()  # a faster pursuer's turning-capture zone is larger


def test_bad_parameters_name_the_condition():
    with pytest.raises(ZenswarmError, match="only for v_p <= v_e"):
        S.tau_max(S.SpdgParameters(1.0, 1.2, 0.7, 0.5))
    with pytest.raises(ZenswarmError, match="capture_radius must be >= 0"):
        S.SpdgParameters(1.0, 0.6, 0.7, -0.1)
    with pytest.raises(ZenswarmError, match="alpha = v_p/v_e >= 1"):
        S.fast_boundary(0.5)


def test_inertial_helpers_reproduce_the_reduced_game():
    """Play in the plane with the per-tick helpers; the reduced state follows (45)-(46)."""
    E, heading, P = np.array([1.0, 2.0]), 0.4, None
    start = np.array([0.55, 0.3])  # reduced coordinates, inside the capture zone
    c, s = math.cos(heading), math.sin(heading)
    P = E + start[0] * np.array([s, -c]) + start[1] * np.array([c, s])
    np.testing.assert_allclose(S.reduced_state(E, heading, P), start, atol=1e-12)
    dt, t = 1e-3, 0.0
    while np.linalg.norm(P - E) > G.capture_radius and t < 5:
        rate = S.evader_turn_rate(E, heading, P, G)
        phi_p = S.pursuer_inertial_heading(E, heading, P, G)
        E = E + dt * G.evader_speed * np.array([math.cos(heading), math.sin(heading)])
        P = P + dt * G.pursuer_speed * np.array([math.cos(phi_p), math.sin(phi_p)])
        heading += dt * rate
        t += dt
    assert t == pytest.approx(float(S.time_to_capture(start, G)), abs=1e-2)


def test_point_capture_classification_agrees_with_simulation():
    g = S.SpdgParameters(1.0, 1.0, 0.7, 0.0)  # Remark 1: equal speeds, point capture
    rng = np.random.default_rng(9)
    outcomes = []
    for point in rng.uniform([-0.9, -0.3], [0.9, 1.8], size=(10, 2)):
        outcome, _ = S.classify(point, g)
        assert S.simulate(point, g, dt=2e-3).outcome == outcome
        outcomes.append(outcome)
    assert set(outcomes) == {"capture", "escape"}


def test_znp_members_end_on_the_y_axis_and_the_barrier_is_the_phi_f_pi_member():
    g = S.SpdgParameters(1.0, 1.0, 0.7, 0.0)
    members = S.znp_family([2.4, 2.8, math.pi], g)
    for m in members:
        assert m[0] == pytest.approx([0.0, 0.0]) and m[-1][0] == pytest.approx(0.0, abs=1e-10)
    np.testing.assert_allclose(members[-1], S.family(math.pi, np.linspace(0, S.tau_max(g), 100), g), atol=1e-12)
    assert S.member_tau_max(S.bup(G), G) == pytest.approx(S.tau_max(G))
