"""Time to capture by set inclusion (Proposition 3, Remark 2), Theorem 3, backtracked paths."""

import math

import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wind import REPORT_VORTICES, UniformWind, wind_from_dict
from zenswarm.reach.capture import Player, ReachGame, _drift, solve_capture
from zenswarm.reach.grid import Grid
from zenswarm.reach.paths import optimal_paths
from zenswarm.reach.solver import SolverSettings

P0, E0 = (-2.0, -1.0), (1.0, 1.0)
EXACT = math.dist(P0, E0) / 0.5  # |X_E0 - X_P0| / (u - v), whatever the uniform wind


def _game(wind, n=61, box=8.0, u=1.0, v=0.5, **kw):
    return ReachGame(Grid.box((-box, box), (-box, box), n), wind, Player(P0, u), Player(E0, v), **kw)


@pytest.mark.parametrize("wind", [UniformWind((0.2, -0.1)), UniformWind(("0.3*sin(t)", "-0.2 + 0.1*cos(2*t)"))],
                         ids=["constant", "w(t)"])
def test_uniform_wind_time_to_capture_is_analytic(wind):
    r = solve_capture(_game(wind))
    assert r.captured
    assert r.time_to_capture == pytest.approx(EXACT, abs=6e-3)  # 61 nodes: start kink at 2.5 cells (capture.py)
    # capture point: the evader runs straight away from the pursuer, both carried by the same wind
    d = np.subtract(E0, P0) / math.dist(P0, E0)
    xf = np.array(E0) + wind.displacement(0.0, EXACT) + 0.5 * EXACT * d
    assert np.linalg.norm(r.capture_point - xf) < 0.05


@pytest.mark.parametrize("preset,order", [("low", 1.0), ("medium", 2.0)])
def test_time_to_capture_converges_at_the_scheme_order(preset, order):
    """Fixed start time (so the start set is the same on every grid); error ratios on 51 -> 101 nodes."""
    errors = []
    for n in (51, 101):
        r = solve_capture(_game(UniformWind((0.2, -0.1)), n=n), SolverSettings.preset(preset), keep_history=False,
                          start_time=2.0)
        errors.append(abs(r.time_to_capture - EXACT))
    assert math.log2(errors[0] / errors[1]) > order - 0.3


def test_high_order_scheme_is_accurate_on_coarse_grids():
    r = solve_capture(_game(UniformWind((0.2, -0.1)), n=51), keep_history=False, start_time=2.0)
    assert abs(r.time_to_capture - EXACT) < 5e-4


def test_faster_evader_uses_eq128_and_is_not_caught():
    r = solve_capture(_game(UniformWind((0.1, 0.0)), n=41, box=6.0, u=0.5, v=0.6, t_max=4.0), keep_history=False)
    assert not r.captured and r.time_to_capture is None


def test_capture_radius_shortens_the_game():
    r = solve_capture(_game(UniformWind((0.0, 0.0)), capture_radius=0.8), keep_history=False)
    assert r.time_to_capture == pytest.approx((math.dist(P0, E0) - 0.8) / 0.5, abs=5e-3)


def test_evader_reaching_the_edge_is_an_error():
    with pytest.raises(ZenswarmError, match="edge of the domain"):
        solve_capture(_game(UniformWind((0.3, 0.0)), n=41, box=4.0), keep_history=False)


@pytest.fixture(scope="module")
def vortex():
    wind = wind_from_dict(REPORT_VORTICES)
    game = ReachGame(Grid.box((-10, 10), (-10, 10), 61), wind, Player((-4.0, -3.0), 1.0), Player((1.0, 1.0), 0.5))
    result = solve_capture(game)
    return game, result, optimal_paths(game, result)


def test_theorem3_upper_bound_holds_in_the_vortex_field(vortex):
    game, result, _ = vortex
    lam = float(np.max(np.linalg.norm(game.wind.velocity(Grid.box((-10, 10), (-10, 10), 401).states, 0.0), axis=-1)))
    assert lam < 0.5
    d = math.dist(game.pursuer.start, game.evader.start)
    assert result.captured
    assert 0 < result.time_to_capture <= d / (1.0 - 0.5 - lam)  # eq. (124)


def test_backtracked_paths_meet_at_capture_and_obey_speed_limits(vortex):
    game, result, (pp, ep) = vortex
    h = max(game.grid.spacing)
    for path, player in ((pp, game.pursuer), (ep, game.evader)):
        assert np.allclose(path.points[-1], result.capture_point)  # both end at X_f at T
        assert path.times[-1] == pytest.approx(result.time_to_capture)
        assert np.allclose(path.points[0], player.start)
        # at t0 the path lies on the start set's boundary (the drifted circle of radius speed * t0)
        c = _drift(game.wind, np.array(player.start), path.times[1])
        assert abs(np.linalg.norm(path.points[1] - c) - player.speed * path.times[1]) < 2 * h
        mid = 0.5 * (path.points[1:] + path.points[:-1])
        air = np.diff(path.points, axis=0) / np.diff(path.times)[:, None] - game.wind.velocity(mid, 0.0)
        assert np.linalg.norm(air[1:], axis=1).max() <= player.speed * (1 + 1e-3)
        assert np.allclose(np.linalg.norm(path.controls[1:], axis=1), player.speed)  # eq. (132)


def test_band_and_separate_front_steps_match_the_whole_grid_in_lockstep():
    """The narrow band (clipped at each front's flat bottom) and the fronts' own CFL steps between
    syncs move the time to capture by a tenth of its error (2e-4 here; a 12 / 8 cell band moves it
    by 7e-5)."""
    game = _game(UniformWind((0.2, "-0.1*cos(t)")), n=101)
    ref = solve_capture(game, SolverSettings(band=None, own_steps=False), keep_history=False, start_time=2.0)
    fast = solve_capture(game, keep_history=False, start_time=2.0)
    assert abs(ref.time_to_capture - EXACT) < 3e-4
    assert abs(fast.time_to_capture - ref.time_to_capture) < 3e-5
