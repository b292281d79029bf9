"""Barriers of the affine-flow game: closed form (100)-(102) vs integration of (99)."""

import numpy as np
import pytest
from scipy.integrate import cumulative_simpson
from scipy.linalg import expm

from zenswarm.games.flow_barrier import barriers, closed_form_path, integrated_path
from zenswarm.games.flow_game import REPORT_CASES, report_case, terminal_surface


@pytest.mark.parametrize("name", list(REPORT_CASES))
def test_closed_form_equals_integrated(name):
    game = report_case(name)
    for s in terminal_surface(game).bup:
        _, a = closed_form_path(game, s, 1.0, 801)
        _, b = integrated_path(game, s, 1.0, 801)
        assert np.abs(a - b).max() < 1e-8


def _printed_eq102(game, s, tau_max, n=801):
    """Eq. (102) exactly as printed, with the kernel e^{(A + A^T) xi}."""
    taus = np.linspace(0, tau_max, n)
    n0 = np.array([np.cos(s), np.sin(s)])
    nu = np.array([expm(t * game.A.T) @ n0 for t in taus])
    k = np.array([expm(t * (game.A + game.A.T)) @ n0 for t in taus]) / np.linalg.norm(nu, axis=1)[:, None]
    inner = game.capture_radius * n0 + 0.1 * cumulative_simpson(k, x=taus, axis=0, initial=0.0)
    return np.array([expm(-t * game.A) @ v for t, v in zip(taus, inner)])


def test_printed_kernel_holds_only_for_normal_A():
    saddle, center = report_case("saddle"), report_case("center")  # A symmetric / A A^T != A^T A
    s = terminal_surface(saddle).bup[0]
    assert np.abs(_printed_eq102(saddle, s, 1.0) - closed_form_path(saddle, s, 1.0, 801)[1]).max() < 1e-8
    s = terminal_surface(center).bup[1]
    assert np.abs(_printed_eq102(center, s, 1.0) - closed_form_path(center, s, 1.0, 801)[1]).max() > 1e-2


def test_validity_matches_the_report():
    valid = lambda name: [b.valid for b in barriers(report_case(name), 2.0)]  # noqa: E731
    assert valid("center") == [False, True, False, True]  # P1, P3 run into B
    assert valid("unstable-spiral") == [True, False, True, False]  # P2, P4 run into B
    assert valid("saddle") == [True, True, True, True]
    cut = [b for b in barriers(report_case("unstable-spiral"), 2.0) if b.valid]
    assert all("meets C" in b.reason for b in cut)  # P1, P3 come back to C: the capture zone is closed
    for b in cut:
        assert abs(np.linalg.norm(b.points[-1]) - 0.1) < 1e-3


@pytest.mark.parametrize("name", list(REPORT_CASES))
def test_barrier_is_neutral_and_tangent(name):
    """Along a barrier min_u max_v nu . f = (v_E - v_P)|nu| + nu . A x stays 0; it leaves C tangentially."""
    game = report_case(name)
    for s in terminal_surface(game).bup:
        taus, pts = closed_form_path(game, s, 1.0, 401)
        nu = np.array([expm(t * game.A.T) @ [np.cos(s), np.sin(s)] for t in taus])
        h = (game.evader_speed - game.pursuer_speed) * np.linalg.norm(nu, axis=1) + np.einsum("ki,ij,kj->k", nu, game.A, pts)
        assert np.abs(h).max() < 1e-7
        r = np.linalg.norm(pts[:4], axis=1) - 0.1  # |x| - l = O(tau^2)
        assert abs(r[1]) < 10 * taus[1] ** 2
