"""Affine-flow game: terminal surface, usable part and BUP (report section 3.3, eqs. 94-98)."""

import math

import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.games.flow_game import (
    REPORT_CASES,
    FlowGame,
    is_usable,
    rdot_star,
    report_case,
    terminal_surface,
)


def test_report_case_1_values():
    ts = terminal_surface(report_case("center"))
    assert ts.usable == "partial"
    assert ts.sigma == pytest.approx(5.0) and ts.zeta == pytest.approx(0.4)
    assert np.round(ts.bup, 4).tolist() == [0.2058, 1.3650, 3.3474, 4.5066]  # as printed in the report


def test_report_case_2_values():
    ts = terminal_surface(report_case("unstable-spiral"))
    assert round(ts.sigma, 4) == 0.7431 and round(ts.zeta, 4) == -0.2390
    assert np.round(ts.bup, 4).tolist() == [5.6612, 1.1901, 2.5196, 4.3317]


def test_report_case_3_values():
    ts = terminal_surface(report_case("saddle"))
    assert ts.sigma == pytest.approx(4.0) and ts.zeta == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(ts.bup, [0.0, np.pi / 2, np.pi, 3 * np.pi / 2], atol=1e-12)


def _brute_rdot(game, s, n=721):
    """min over phi of max over psi of r' on C, by brute force over headings (eq. 95)."""
    x = game.capture_radius * np.array([np.cos(s), np.sin(s)])
    h = np.linspace(-np.pi, np.pi, n)
    P, E = np.meshgrid(h, h, indexing="ij")
    rdot = game.relative_velocity(np.broadcast_to(x, P.shape + (2,)), P, E) @ (x / np.linalg.norm(x))
    return rdot.max(axis=1).min()


@pytest.mark.parametrize("name", list(REPORT_CASES))
def test_eq96_against_brute_force_and_sigma_theta_form(name):
    game = report_case(name)
    ts = terminal_surface(game)
    (a1, b1), (a2, b2) = game.A
    for s in np.linspace(0, 2 * np.pi, 13):
        closed = game.evader_speed - game.pursuer_speed + 0.05 * (a1 + b2) + 0.05 * ts.sigma * math.sin(ts.theta + 2 * s)
        assert rdot_star(game, s) == pytest.approx(closed, abs=1e-12)  # (96) == (97)
        assert rdot_star(game, s) == pytest.approx(_brute_rdot(game, s), abs=2e-4)


@pytest.mark.parametrize("name", list(REPORT_CASES))
def test_bup_points_separate_usable_from_nonusable(name):
    game = report_case(name)
    ts = terminal_surface(game)
    assert np.allclose(rdot_star(game, np.array(ts.bup)), 0.0, atol=1e-12)
    for s in ts.bup:  # the usable part changes side at every BUP point
        assert is_usable(game, s - 1e-6) != is_usable(game, s + 1e-6)


def test_classification_all_and_none():
    # zeta >= 1: slow rotation, everything usable
    assert terminal_surface(FlowGame([[0, 1], [-0.5, 0]], 0.1, 1.0, 0.9)).usable == "all"
    # zeta < -1: a strong source makes the whole circle non-usable
    ts = terminal_surface(FlowGame([[5, 1], [0, 4]], 0.1, 1.0, 0.9))
    assert ts.usable == "none" and ts.zeta < -1 and ts.bup == ()
    # sigma = 0: the sign of v_E - v_P + l (a1 + b2)/2 decides
    assert terminal_surface(FlowGame([[0.5, 2], [-2, 0.5]], 0.1, 1.0, 0.9)).usable == "all"
    assert terminal_surface(FlowGame([[3, 2], [-2, 3]], 0.1, 1.0, 0.9)).usable == "none"


def test_bad_games_are_errors():
    with pytest.raises(ZenswarmError, match="pursuer_speed > evader_speed"):
        FlowGame([[0, 1], [1, 0]], 0.1, 0.9, 1.0)
    with pytest.raises(ZenswarmError, match="capture_radius must be > 0"):
        FlowGame([[0, 1], [1, 0]], 0.0)
    with pytest.raises(ZenswarmError, match="2x2"):
        FlowGame([1, 2, 3])
    with pytest.raises(ZenswarmError, match="unknown case 'spiral'"):
        report_case("spiral")
