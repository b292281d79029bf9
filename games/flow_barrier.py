r"""Barriers and optimal trajectories of the affine-flow game (report section 3.3, eqs. 99-114).

Along the barrier both players head along its normal nu (u = v = nu/|nu|), and in retrograde time
tau the path equations (99) are

    x° = (v_P - v_E) nu/|nu| - A x,        nu° = A^T nu,

started at a BUP point x(0) = l n, nu(0) = n, n = (cos s, sin s). Their solution is (100)-(101):
nu(tau) = e^{A^T tau} n and

    x(tau) = e^{-A tau} [ l n + (v_P - v_E) int_0^tau e^{A xi} e^{A^T xi} n / |e^{A^T xi} n| d xi ].

The report prints the kernel of (102) and (114) as e^{(A + A^T) xi}; that equals e^{A xi} e^{A^T xi}
only when A is normal (A A^T = A^T A: case 3, not cases 1 and 2). The product form is the solution
of (99) -- tests/test_flow_barrier.py checks it against solve_ivp and shows the printed one is off.

The game-of-degree characteristics (108)-(114) are the same curves started from any s of the usable
part: the costate V_x = delta e^{A^T tau} n only enters normalised, so delta = 1/eta(s) scales out,
and tau is the time-to-capture along the curve (V = tau).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import cumulative_simpson, solve_ivp
from scipy.linalg import expm

from zenswarm.games.flow_game import FlowGame, is_usable, terminal_surface


@dataclass(frozen=True)
class Barrier:
    """One retrogressive path from a BUP point: taus (m,), points (m, 2), kept up to re-entry of C."""

    s: float
    taus: np.ndarray
    points: np.ndarray
    valid: bool
    reason: str


def closed_form_path(game: FlowGame, s: float, tau_max: float, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """x(tau) on [0, tau_max] by the (corrected) closed form (101)-(102); the integral by Simpson."""
    taus = np.linspace(0.0, float(tau_max), int(n))
    n0 = np.array([np.cos(s), np.sin(s)])
    eA = expm_grid(game.A, taus)  # (m, 2, 2)
    nu = np.einsum("mji,j->mi", eA, n0)  # e^{A^T tau} n0 = (e^{A tau})^T n0
    kernel = np.einsum("mij,mj->mi", eA, nu) / np.linalg.norm(nu, axis=1)[:, None]
    integral = cumulative_simpson(kernel, x=taus, axis=0, initial=0.0)
    inner = game.capture_radius * n0 + (game.pursuer_speed - game.evader_speed) * integral
    emA = np.linalg.inv(eA)  # e^{-A tau}
    return taus, np.einsum("mij,mj->mi", emA, inner)


def expm_grid(A: np.ndarray, taus: np.ndarray) -> np.ndarray:
    """e^{A tau_k} on an evenly spaced grid tau_k = k h, as powers of e^{A h} (one expm, not m)."""
    m = len(taus)
    out = np.empty((m, 2, 2))
    out[0] = np.eye(2)
    if m > 1:
        step = expm((taus[1] - taus[0]) * A)
        for k in range(1, m):
            out[k] = out[k - 1] @ step
    return out


def _retrograde_rhs(game: FlowGame):
    A, dv = game.A, game.pursuer_speed - game.evader_speed

    def rhs(_tau, z):
        x, nu = z[:2], z[2:]
        return np.concatenate([dv * nu / np.linalg.norm(nu) - A @ x, A.T @ nu])

    return rhs


def integrated_path(game: FlowGame, s: float, tau_max: float, n: int = 2001) -> tuple[np.ndarray, np.ndarray]:
    """x(tau) by integrating (99) with solve_ivp (DOP853, rtol 1e-11) from x = l n, nu = n."""
    taus = np.linspace(0.0, float(tau_max), int(n))
    n0 = np.array([np.cos(s), np.sin(s)])
    sol = solve_ivp(_retrograde_rhs(game), (0.0, taus[-1]), np.concatenate([game.capture_radius * n0, n0]),
                    method="DOP853", t_eval=taus, rtol=1e-11, atol=1e-13)
    return taus, sol.y[:2].T


def _keep(game: FlowGame, s: float, taus, points) -> Barrier:
    """Discard a path that starts into the ball B; cut a valid one where it re-enters C."""
    r = np.linalg.norm(points, axis=1) - game.capture_radius
    scale = game.capture_radius * 1e-9
    away = np.nonzero(np.abs(r[1:]) > scale)[0]
    if away.size == 0:
        return Barrier(s, taus[:1], points[:1], False, "stays on C")
    first = away[0] + 1
    if r[first] < 0:
        return Barrier(s, taus[:1], points[:1], False, "enters the capture ball B (not in the state space)")
    back = np.nonzero(r[first:] <= 0)[0]
    if back.size:
        stop = first + back[0]
        return Barrier(s, taus[:stop + 1], points[:stop + 1], True, f"cut where it meets C at tau={taus[stop]:.4g}")
    return Barrier(s, taus, points, True, "valid")


def barriers(game: FlowGame, tau_max: float, method: str = "closed-form", n: int = 2001) -> list[Barrier]:
    """The four candidate barriers from s_1..s_4 (empty when the BUP is empty)."""
    paths = {"closed-form": closed_form_path, "integrated": integrated_path}
    if method not in paths:
        raise ValueError(f"unknown barrier method {method!r} (expected one of: {', '.join(paths)})")
    ts = terminal_surface(game)
    return [_keep(game, s, *paths[method](game, s, tau_max, n)) for s in ts.bup]


def optimal_trajectories(game: FlowGame, tau_max: float, count: int = 24, n: int = 801) -> list[Barrier]:
    """Game-of-degree characteristics (114) from ``count`` points of the usable part; V = tau on each."""
    s = np.linspace(0.0, 2 * np.pi, 4 * count, endpoint=False)
    s = s[is_usable(game, s)][:: 4] if is_usable(game, s).any() else s[:0]
    return [_keep(game, float(si), *closed_form_path(game, float(si), tau_max, n)) for si in s]
