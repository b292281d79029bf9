"""Closed-form references for linear-quadratic games (the tests' ground truth).

Game: ``dx/dt = A x + B u + C v``, cost ``1/2 x_T' Q_f x_T + 1/2 int x'Q_x x + u'R_u u - v'R_v v dt``.

Discrete (the report's Euler form, ``A_d = I + A dt``, ``B_d = B dt``, ``C_d = C dt``, stage cost
times ``dt``): the game Riccati recursion from ``P_N = Q_f``

    H = [[R_u dt + B_d'P B_d, B_d'P C_d], [C_d'P B_d, -R_v dt + C_d'P C_d]],  G = [B_d; C_d]' P A_d
    [K_u; K_v] = -H^-1 G,   P_k = Q_x dt + A_d'P A_d - G'H^-1 G,

value ``1/2 x0'P_0 x0``; a saddle needs ``H_uu > 0`` and ``H_vv < 0`` at every step.

Continuous: ``-P' = A'P + P A + Q_x - P (B R_u^-1 B' - C R_v^-1 C') P``, ``P(T) = Q_f``, with
``u = -R_u^-1 B'P x``, ``v = R_v^-1 C'P x``.

    >>> import numpy as np
    >>> P, Ku, Kv = discrete_game_riccati(np.zeros((1, 1)), np.ones((1, 1)), np.zeros((1, 0)),
    ...     np.zeros((1, 1)), np.ones((1, 1)), np.ones((0, 0)), np.ones((1, 1)), dt=1.0, steps=1)
    >>> float(P[0][0, 0]), float(Ku[0][0, 0])   # min_u 1/2 u^2 + 1/2 (1 + u)^2: u = -1/2, value 1/4
    (0.5, -0.5)
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from zenswarm.core.errors import ZenswarmError


def discrete_game_riccati(A, B, C, Q_x, R_u, R_v, Q_f, dt: float, steps: int):
    """Return ``P`` (steps+1, n, n), ``K_u`` (steps, m, n), ``K_v`` (steps, q, n)."""
    n, m, q = A.shape[0], B.shape[1], C.shape[1]
    Ad, Bd, Cd = np.eye(n) + A * dt, B * dt, C * dt
    Bw = np.concatenate([Bd, Cd], axis=1)
    Rw = np.zeros((m + q, m + q))
    Rw[:m, :m], Rw[m:, m:] = R_u * dt, -R_v * dt
    P = np.empty((steps + 1, n, n))
    K = np.empty((steps, m + q, n))
    P[steps] = Q_f
    for k in range(steps - 1, -1, -1):
        Pn = P[k + 1]
        H = Rw + Bw.T @ Pn @ Bw
        if m and np.linalg.eigvalsh(H[:m, :m]).min() <= 0 or q and np.linalg.eigvalsh(H[m:, m:]).max() >= 0:
            raise ZenswarmError(f"linear-quadratic game has no saddle point at step {k} (H_uu or H_vv indefinite)")
        G = Bw.T @ Pn @ Ad
        K[k] = -np.linalg.solve(H, G)
        Pk = Q_x * dt + Ad.T @ Pn @ Ad + G.T @ K[k]
        P[k] = 0.5 * (Pk + Pk.T)
    return P, K[:, :m], K[:, m:]


def continuous_game_riccati(A, B, C, Q_x, R_u, R_v, Q_f, horizon: float, ts=None, rtol=1e-10, atol=1e-12):
    """``P(t)`` at times ``ts`` (default ``[0]``), integrated backward with scipy (RK45)."""
    n = A.shape[0]
    S = B @ np.linalg.solve(R_u, B.T) - (C @ np.linalg.solve(R_v, C.T) if C.shape[1] else 0.0)

    def rhs(t, p):
        P = p.reshape(n, n)
        return -(A.T @ P + P @ A + Q_x - P @ S @ P).ravel()

    ts = np.atleast_1d(np.asarray([0.0] if ts is None else ts, dtype=float))
    sol = solve_ivp(rhs, (horizon, 0.0), np.asarray(Q_f, float).ravel(), t_eval=np.sort(ts)[::-1],
                    rtol=rtol, atol=atol)
    if not sol.success:
        raise ZenswarmError(f"continuous game Riccati equation did not integrate: {sol.message}")
    P = sol.y.T.reshape(-1, n, n)[::-1]
    return P
