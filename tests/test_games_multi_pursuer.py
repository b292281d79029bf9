"""Multi-pursuer evasion: eq. 67, 71, the sets A and B, and the Sigma rule against simulation."""

import math

import numpy as np
import pytest
from matplotlib.path import Path

from zenswarm.core.errors import ZenswarmError
from zenswarm.games import multi_pursuer as M

G = M.MultiPursuerGame(speed=1.0, turn_radius=0.7)


def test_tau_m_is_the_first_return_to_the_x_axis():
    tm = G.tau_m()
    assert G.turn_radius * math.sin(G.c * tm) == pytest.approx(G.speed * tm * math.cos(G.c * tm), abs=1e-12)
    y = G.s1(np.linspace(0.01, tm, 400)[:-1])[:, 1]
    assert np.all(y > 0) and G.s1(tm)[0] < 0


def test_rho_is_the_distance_along_s1():
    tau = np.linspace(0, G.tau_m(), 100)
    np.testing.assert_allclose(G.rho(tau), np.hypot(*G.s1(tau).T), atol=1e-12)


def test_polar_set_A_equals_the_region_between_s1_and_the_x_axis():
    region = Path(np.vstack([G.s1(np.linspace(0, G.tau_m(), 3000)), [[0.0, 0.0]]]))
    rng = np.random.default_rng(2)
    pts = rng.uniform([-4.5, 0.01], [4.5, 3.5], size=(3000, 2))
    ours, ref = G.in_A(pts), region.contains_points(pts)
    assert np.mean(ours == ref) > 0.998  # disagreements only within a hair of the curve
    np.testing.assert_array_equal(G.in_B(pts), G.in_A(pts * [-1, 1]))


def test_sigma_rule_agrees_with_simulation_on_random_configurations():
    rng = np.random.default_rng(0)
    outcomes = set()
    for _ in range(16):
        n = int(rng.integers(1, 4))
        P = np.c_[rng.uniform(-3, 3, n), rng.uniform(0.1, 3, n)]
        tau = np.linspace(0, G.tau_m(), 2000)
        near = min(np.min(np.hypot(*(G.s1(tau) * [s, 1] - p).T)) for p in P for s in (1, -1))
        if near < 0.05:
            continue  # too close to a barrier for a discretised simulation to decide
        escapes = G.evader_escapes(P)
        assert (M.simulate(P, G, dt=5e-3, t_max=15).outcome == "escape") == escapes
        outcomes.add(escapes)
    assert outcomes == {True, False}


def test_pursuer_in_both_sets_captures():
    p = np.array([[0.0, 1.0]])
    assert G.in_A(p)[0] and G.in_B(p)[0] and G.sigma(p) == 2
    assert M.simulate(p, G, dt=2e-3).outcome == "capture"


def test_assumption_1_is_enforced():
    with pytest.raises(ZenswarmError, match="upper half plane"):
        G.evader_escapes([[1.0, -0.5]])
