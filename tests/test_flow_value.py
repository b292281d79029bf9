"""Game of degree (eqs. 103-114): level-set time-to-capture map vs characteristics, optimal play."""

import numpy as np
import pytest

from zenswarm.games.flow_barrier import closed_form_path
from zenswarm.games.flow_game import FlowGame, is_usable, report_case
from zenswarm.games.flow_value import locate_characteristic, play, value_map


def test_value_map_equals_time_along_characteristics():
    game = FlowGame([[0.0, 1.0], [-0.5, 0.0]], capture_radius=0.1, pursuer_speed=1.0, evader_speed=0.5)
    vm = value_map(game, 0.5, 61, t_max=0.6)
    V = np.where(np.isfinite(vm.values), vm.values, 99.0)
    for s in np.linspace(0, 2 * np.pi, 7, endpoint=False):
        assert is_usable(game, s)
        taus, pts = closed_form_path(game, s, 0.5, 6)
        got = vm.grid.interpolate(V, pts[1:])
        assert np.abs(got - taus[1:]).max() < 0.02  # V = tau on every characteristic (114)


def test_escape_zone_stays_uncaptured():
    game = report_case("unstable-spiral")
    vm = value_map(game, 0.25, 41, t_max=0.8)
    assert np.isinf(vm.grid.interpolate(vm.values, [[0.24, 0.24]])[0])  # far out: the evader escapes


@pytest.mark.parametrize("name,p0,e0", [
    ("center", (-0.524, 0.336), (-0.764, 0.337)),
    ("saddle", (1.265, -1.165), (0.951, -0.852)),
])
def test_play_ends_on_the_capture_circle(name, p0, e0):
    game = report_case(name)
    pl = play(game, p0, e0, n=101)
    assert np.allclose(pl.pursuer[0], p0) and np.allclose(pl.evader[0], e0, atol=1e-6)
    assert np.linalg.norm(pl.evader[-1] - pl.pursuer[-1]) == pytest.approx(game.capture_radius, abs=1e-6)
    # each player's own speed through the water is its top speed (eq. 106): check the evader by differences
    dt = np.diff(pl.times)
    mid = 0.5 * (pl.evader[1:] + pl.evader[:-1])
    air = np.diff(pl.evader, axis=0) / dt[:, None] - mid @ game.A.T
    assert np.allclose(np.linalg.norm(air, axis=1), game.evader_speed, rtol=2e-3)
    s, tau = locate_characteristic(game, np.subtract(e0, p0))
    assert tau == pytest.approx(pl.tau)


def test_classification_of_initial_conditions_saddle():
    """Case 3: capture along the flow's stable direction (1, -1), escape along the unstable one (1, 1)."""
    from zenswarm.games.flow_value import classify

    vm = value_map(report_case("saddle"), 0.5, 41, t_max=0.6)
    assert classify(vm, [[0.1, -0.1], [-0.1, 0.1], [0.2, 0.2], [-0.25, -0.25], [0.05, 0.0]]) == [
        "capture", "capture", "escape", "escape", "capture"]
