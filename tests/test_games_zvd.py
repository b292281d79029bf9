"""Zermelo-Voronoi diagram, Algorithm 1 and the relay: against Qhull, brute force and the report."""

import math

import numpy as np
import pytest
from scipy.spatial import Delaunay

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wind import UniformWind
from zenswarm.games import zvd as Z
from zenswarm.games.delaunay import DelaunayTriangulation
from zenswarm.games.problems import DATA, load_zvd_problem
from zenswarm.games.relay import RelaySettings, check_assignment, simulate_relay
from zenswarm.games.zermelo import displacement  # noqa: F401

WIND = UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))


def qhull_edges(dt):
    """Real-real edges of Qhull's triangulation of the same points (dummies included)."""
    ids = sorted(dt.pts)
    simplices = Delaunay(np.array([dt.pts[i] for i in ids])).simplices
    edges = set()
    for s in simplices:
        for a, b in ((0, 1), (1, 2), (2, 0)):
            i, j = ids[s[a]], ids[s[b]]
            if i >= 0 and j >= 0:
                edges.add((min(i, j), max(i, j)))
    return edges


def test_build_delete_insert_match_qhull():
    rng = np.random.default_rng(3)
    for _ in range(20):
        P = rng.uniform(-5, 5, (12, 2))
        dt = DelaunayTriangulation.build(P)
        assert dt.edges() == qhull_edges(dt)
        # and, away from the far dummies, the plain Delaunay triangulation of the generators
        plain = {tuple(sorted((int(s[a]), int(s[b])))) for s in Delaunay(P).simplices for a, b in ((0, 1), (1, 2), (0, 2))}
        assert dt.edges() <= plain
        for k in rng.permutation(12)[:4]:
            dt.delete(int(k))
            assert dt.edges() == qhull_edges(dt)
            dt.insert(int(k), P[k])
            assert dt.edges() == qhull_edges(dt)


def test_algorithm1_equals_from_scratch_after_every_update():
    rng = np.random.default_rng(7)
    P = rng.uniform(-5, 5, (12, 2))
    zvd = Z.build_zvd(P, WIND, 0.0, 1.0)
    removed = flips = 0
    for step in range(150):
        P = P + WIND.at(step * 0.05) * 0.05  # every pursuer drifts ...
        a = step % 12
        P[a] += rng.normal(0, 0.8 if step % 5 == 0 else 0.05, 2)  # ... and one flies, sometimes far
        zvd, stats = Z.update_zvd(zvd, P, step * 0.05, order=[a])
        removed += len(stats["removed"])
        flips += stats["flips"]
        ref = Z.build_zvd(P, WIND, step * 0.05, 1.0)
        assert zvd.triangulation.edges() == ref.triangulation.edges()
    assert removed > 0 and flips > 0  # both branches of Algorithm 1 were exercised


def test_algorithm1_with_several_generators_moving_at_once():
    rng = np.random.default_rng(21)
    P = rng.uniform(-5, 5, (15, 2))
    zvd = Z.build_zvd(P, WIND, 0.0, 1.0)
    removed = 0
    for step in range(60):
        movers = rng.choice(15, size=4, replace=False)
        P = P.copy()
        P[movers] += rng.normal(0, 1.0, (4, 2))
        zvd, stats = Z.update_zvd(zvd, P, 0.1 * step)
        removed += len(stats["removed"])
        assert zvd.triangulation.edges() == Z.build_zvd(P, WIND, 0.1 * step, 1.0).triangulation.edges()
        assert all(o > 0 for o in (_orient(zvd, tri) for tri in zvd.triangulation.triangles()))
    assert removed > 10


def _orient(zvd, tri):
    from zenswarm.games.delaunay import orient

    P = zvd.triangulation.pts
    return orient(P[tri[0]], P[tri[1]], P[tri[2]])


def test_locate_on_the_diagram_equals_direct_minimum_time():
    rng = np.random.default_rng(11)
    P = rng.uniform(-5, 5, (12, 2))
    for t in (0.0, 1.0, 2.5):
        zvd = Z.build_zvd(P, WIND, t, 1.0)
        for X in rng.uniform(-7, 7, (40, 2)):
            assert zvd.locate(X) == Z.active_pursuer(P, X, WIND, t, 1.0)


def test_active_pursuer_is_the_argmin_of_individual_zermelo_times():
    """The one-root shortcut (first_arrival) against n separate solves of eq. 118."""
    from zenswarm.games.zermelo import time_to_reach

    rng = np.random.default_rng(12)
    for _ in range(25):
        P = rng.uniform(-6, 6, (8, 2))
        X, t = rng.uniform(-6, 6, 2), float(rng.uniform(0, 6))
        times = [time_to_reach(p, X, WIND, t, 1.0) for p in P]
        T, i = Z.first_arrival(P, X, WIND, t, 1.0)
        assert i == int(np.argmin(times)) == Z.active_pursuer(P, X, WIND, t, 1.0)
        assert T == pytest.approx(min(times), abs=1e-10)


def test_mapped_voronoi_edges_are_equal_time_curves():
    """Phi_t maps each Voronoi edge onto points reached at the same time by both pursuers."""
    P = np.array([[0.0, 0.0], [3.0, 0.5], [1.0, 3.0], [-2.0, 2.0]])
    zvd = Z.build_zvd(P, WIND, 0.7, 1.0)
    window = (-6, 6, -6, 6)
    cell = zvd.voronoi_cell(0, window)
    closed = np.vstack([cell, cell[:1]])
    checked = 0
    for a, b in zip(closed[:-1], closed[1:]):
        for s in np.linspace(0, 1, 40, endpoint=False):
            Y = a + s * (b - a)
            if np.any(np.abs(np.abs(Y) - 6) < 1e-9):
                continue  # on the clipping window, not a Voronoi edge
            X = Y + Z.displacement(WIND, 0.7, np.linalg.norm(Y - P[0]))  # Phi_t(Y), v = 1
            T = np.sort(Z.zermelo_times(P, X, WIND, 0.7, 1.0))
            assert T[1] - T[0] < 1e-7
            checked += 1
    curve = zvd.zermelo_cell(0, window, samples=200)
    assert curve.shape[1] == 2 and len(curve) >= 150
    assert checked > 50


def test_constant_wind_zvd_is_the_shifted_voronoi_diagram_for_equal_times():
    """Sanity check of Phi: with no wind the ZVD is the ordinary Voronoi diagram."""
    P = np.array([[0.0, 0.0], [2.0, 0.0]])
    assert Z.active_pursuer(P, [0.99, 5.0], UniformWind((0.0, 0.0)), 0.0, 1.0) == 0
    assert Z.active_pursuer(P, [1.01, 5.0], UniformWind((0.0, 0.0)), 0.0, 1.0) == 1


def test_wind_at_airspeed_is_rejected():
    with pytest.raises(ZenswarmError, match="needs \\|w\\(t\\)\\| < airspeed"):
        Z.build_zvd([[0, 0], [1, 1]], UniformWind((1.0, 0.0)), 0.0, 1.0)


@pytest.fixture(scope="module")
def report_case():
    problem = load_zvd_problem(DATA / "zvd_report.toml")
    settings = RelaySettings(dt=0.01, t_max=12.0, capture_radius=problem.sim.capture_radius)
    args = (problem.pursuers.positions, problem.target.position, problem.target.velocity,
            problem.wind_model(), problem.pursuers.airspeed)
    return problem, settings, args


def test_report_scenario_switches_and_captures_like_figure_25(report_case):
    problem, settings, args = report_case
    relay = simulate_relay(*args, settings)
    assert relay.active_sequence == [3, 4]  # the report's X_P^4 then X_P^5
    assert relay.switch_times[0] == pytest.approx(2.6, abs=0.1)
    assert relay.capture_time == pytest.approx(5.0, abs=0.1)
    alone = simulate_relay(*args, settings, single=3)
    assert alone.capture_time == pytest.approx(7.5, abs=0.1)
    assert check_assignment(relay, problem.wind_model(), 1.0)


def test_incremental_and_rebuilt_relays_agree(report_case):
    _, settings, args = report_case
    fast = simulate_relay(*args, settings)
    slow = simulate_relay(*args, RelaySettings(dt=0.01, t_max=12.0, capture_radius=0.01, incremental=False))
    assert fast.active_sequence == slow.active_sequence and fast.switch_times == slow.switch_times
    assert fast.capture_time == slow.capture_time
    assert math.isfinite(fast.capture_time)


def test_hold_mode_keeps_idle_pursuers_in_place(report_case):
    _, settings, args = report_case
    res = simulate_relay(*args, RelaySettings(dt=0.05, t_max=3.0, idle="hold"))
    idle = [i for i in range(12) if i not in res.active_sequence]
    np.testing.assert_allclose(res.pursuers[-1, idle], res.pursuers[0, idle])
    with pytest.raises(ZenswarmError, match="unknown idle mode 'float'"):
        RelaySettings(idle="float")
