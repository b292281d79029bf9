"""The stochastic differential game of eqs. 163-164, its Isaacs Hamiltonian and the FBSDE driver.

    dx = (f + G u + L v) dt + Sigma dW,   P = E[g(x_T) + int q + 1/2 u'R u - 1/2 v'Q v dt]

Isaacs (eq. 165, with the 1/2 of eq. 163 on ``u'R u``; the report drops it in 165): the
Hamiltonian ``V_x'(f + G u + L v) + q + 1/2 u'R u - 1/2 v'Q v`` is convex in ``u`` and concave
in ``v`` and separable, so min-max = max-min and its stationary point is the saddle

    u* = -R^-1 G' V_x   (eq. 166),        v* = Q^-1 L' V_x   (eq. 167)

Substituting gives eq. 168. Under Assumption 2 (``G = Sigma Gamma``, ``L = Sigma B``) the driver of
the BSDE is eq. 177, ``h = q - 1/2 z'(Gamma R^-1 Gamma' - B Q^-1 B') z`` with ``z = Sigma' V_x``;
since ``Gamma' z = G' V_x`` and ``B' z = L' V_x`` it is evaluated from ``V_x`` directly.
``Q = inf`` (``Q_inv = 0``) removes the maximiser (plain stochastic optimal control).

    >>> import numpy as np
    >>> g = scalar_linear_game(a=0.2, b=1.0, c=0.5, sigma=0.5, R=2.0, Q=5.0, terminal_weight=40.0)
    >>> u, v = g.controls(0.0, np.array([[1.0]]), np.array([[80.0]]))
    >>> float(u[0, 0]), float(v[0, 0])
    (-40.0, 8.0)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Callable

import numpy as np

from zenswarm.core.errors import ZenswarmError


@dataclass(frozen=True)
class StochasticGame:
    """All functions are vectorised over M points: ``x`` (M, n); matrices come back (M, n, .)."""

    f: Callable  # (t, x) -> (M, n)
    G: Callable  # (t, x) -> (M, n, nu)
    L: Callable  # (t, x) -> (M, n, mu)
    Sigma: Callable  # (t, x) -> (M, n, p)
    q: Callable  # (t, x) -> (M,)
    g: Callable  # (x) -> (M,)
    g_x: Callable  # (x) -> (M, n)
    R_inv: np.ndarray  # (nu, nu)
    Q_inv: np.ndarray  # (mu, mu); zeros for Q = inf
    name: str = "game"

    def controls(self, t, x, vx):
        """Feedback laws u*(t, x), v*(t, x) from the value gradient (eqs. 166-167)."""
        u = -np.einsum("ij,mnj,mn->mi", self.R_inv, self.G(t, x), vx)
        v = np.einsum("ij,mnj,mn->mi", self.Q_inv, self.L(t, x), vx)
        return u, v

    def hamiltonian(self, t, x, vx, u, v):
        """The bracket of eq. 165 (without the trace term), for checks of the saddle property."""
        R, Q = np.linalg.inv(self.R_inv), _pinv(self.Q_inv)
        drift = self.f(t, x) + np.einsum("mnj,mj->mn", self.G(t, x), u) + np.einsum("mnj,mj->mn", self.L(t, x), v)
        return ((vx * drift).sum(-1) + self.q(t, x) + 0.5 * np.einsum("mi,ij,mj->m", u, R, u)
                - 0.5 * np.einsum("mi,ij,mj->m", v, Q, v))

    def driver(self, t, x, vx):
        """h of eq. 177 at (t, x) with z = Sigma' V_x."""
        gv = np.einsum("mnj,mn->mj", self.G(t, x), vx)
        lv = np.einsum("mnj,mn->mj", self.L(t, x), vx)
        return (self.q(t, x) - 0.5 * np.einsum("mi,ij,mj->m", gv, self.R_inv, gv)
                + 0.5 * np.einsum("mi,ij,mj->m", lv, self.Q_inv, lv))

    def check_assumption_2(self, t, x, tol=1e-9) -> None:
        """G and L must lie in the range of Sigma (else no FBSDE representation with eq. 169)."""
        S = self.Sigma(t, x)
        for name, M in (("G", self.G(t, x)), ("L", self.L(t, x))):
            if M.shape[-1] == 0:
                continue
            proj = np.einsum("mnp,mpk->mnk", S, np.linalg.pinv(S)) @ M
            if np.abs(proj - M).max() > tol * (1 + np.abs(M).max()):
                raise ZenswarmError(f"Assumption 2 fails: {name} is not in the range of Sigma (a control "
                                    "channel without noise); the FBSDE scheme of eq. 169 does not apply")


def _pinv(Q_inv):
    return np.linalg.pinv(Q_inv) if Q_inv.size else Q_inv


def scalar_linear_game(a, b, c, sigma, R, Q, terminal_weight, state_dependent_adversary=False,
                       drift: Callable | None = None, name="linear") -> StochasticGame:
    """dx = (a x + b u + c v) dt + sigma dW (``c x v`` with ``state_dependent_adversary``; ``drift``
    replaces ``a x``, e.g. ``4 cos x``), cost ``g x_T^2 + int 1/2 R u^2 - 1/2 Q v^2``."""
    for label, value in (("sigma", sigma), ("R", R)):
        if not (math.isfinite(value) and value > 0):
            raise ZenswarmError(f"{label} must be finite and > 0, got {value}")
    if not (math.isfinite(terminal_weight) and terminal_weight >= 0):
        raise ZenswarmError(f"terminal-weight must be finite and >= 0, got {terminal_weight}")
    if not (Q > 0) or math.isnan(Q):
        raise ZenswarmError(f"Q must be > 0 (inf removes the maximiser), got {Q}")
    for label, value in (("a", a), ("b", b), ("c", c)):
        if not math.isfinite(value):
            raise ZenswarmError(f"{label} must be finite, got {value}")
    f = drift if drift is not None else (lambda t, x: a * x)
    ones = lambda x: np.ones((x.shape[0], 1, 1))  # noqa: E731
    L = (lambda t, x: c * x[:, :, None]) if state_dependent_adversary else (lambda t, x: c * ones(x))
    return StochasticGame(
        f=f, G=lambda t, x: b * ones(x), L=L, Sigma=lambda t, x: sigma * ones(x),
        q=lambda t, x: np.zeros(x.shape[0]), g=lambda x: terminal_weight * x[:, 0] ** 2,
        g_x=lambda x: 2 * terminal_weight * x, R_inv=np.array([[1.0 / R]]),
        Q_inv=np.array([[0.0 if math.isinf(Q) else 1.0 / Q]]), name=name,
    )


def risk_sensitive(base: StochasticGame, epsilon: float, n: int = 1) -> StochasticGame:
    """Risk-sensitive control (eqs. 178-181) as a game: ``L = Sigma`` and ``Q^-1 = I / epsilon``.

    Matching eq. 181's ``-1/2 V_x'(G R^-1 G' - Sigma Sigma' / epsilon) V_x`` with eq. 168 needs
    ``L Q^-1 L' = Sigma Sigma' / epsilon``, i.e. ``Q = epsilon I``; the report's "Q = (1/epsilon) I"
    is its inverse (tests check this against the closed form of ``epsilon ln E exp(g x_T^2 / epsilon)``).
    Any maximiser of ``base`` is replaced."""
    if not (math.isfinite(epsilon) and epsilon > 0):
        raise ZenswarmError(f"epsilon must be finite and > 0, got {epsilon}")
    p = base.Sigma(0.0, np.zeros((1, n))).shape[-1]
    return replace(base, L=base.Sigma, Q_inv=np.eye(p) / epsilon, name=f"{base.name} (risk-sensitive)")


def linear_game(A, B, C, Sigma, R, Q, terminal, name="linear-nd") -> StochasticGame:
    """n-dimensional ``dx = (A x + B u + C v) dt + Sigma dW``, cost ``x_T' terminal x_T +
    int 1/2 u'R u - 1/2 v'Q v``; ``C`` may have zero columns. (Its value is
    ``1/2 x'P x + r`` with ``P`` from ``ddp.riccati.continuous_game_riccati(..., Q_f = 2 terminal)``
    and ``r' = -1/2 tr(Sigma Sigma' P)``.)"""
    A, B, C, Sigma, R, Q, terminal = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, C, Sigma, R, Q, terminal))
    n = A.shape[0]
    C = C.reshape(n, -1)
    for label, M in (("R", R), ("terminal", terminal)):
        if not np.allclose(M, M.T):
            raise ZenswarmError(f"{label} must be symmetric")
    if np.linalg.eigvalsh(R).min() <= 0:
        raise ZenswarmError("R must be positive definite")
    Q_inv = np.linalg.inv(Q) if C.shape[1] else np.zeros((0, 0))

    def rep(M):
        return lambda t, x: np.broadcast_to(M, (x.shape[0], *M.shape))

    return StochasticGame(
        f=lambda t, x: x @ A.T, G=rep(B), L=rep(C), Sigma=rep(Sigma), q=lambda t, x: np.zeros(x.shape[0]),
        g=lambda x: ((x @ terminal) * x).sum(-1), g_x=lambda x: 2 * x @ terminal, R_inv=np.linalg.inv(R),
        Q_inv=Q_inv, name=name,
    )
