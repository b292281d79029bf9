"""One backward sweep of discrete GT-DDP: the game's Q-function expansion and both players' gains.

Eq. 152 builds the quadratic model of ``Q = L + V(x_{k+1})`` from ``A = F_x``, ``B_u = F_u``,
``B_v = F_v``. Eqs. 151/153-157 solve its stationarity conditions; here the two players' controls
are stacked as ``w = [u, v]`` and one linear system ``Q_ww [l, K] = -[Q_w, Q_wx]`` is solved,
which equals the report's Schur-complement forms 154-157 whenever they exist (tests check this)
and is better conditioned. The value update is the exact substitution of ``dw = l + K dx`` into
the model (the report's eq. 158 is garbled in the source):

    dV  += l' Q_w + 1/2 l' Q_ww l
    V_x  = Q_x + K' Q_w + Q_wx' l + K' Q_ww l
    V_xx = Q_xx + K' Q_wx + Q_wx' K + K' Q_ww K

The saddle condition is ``Q_uu > 0`` and ``Q_vv < 0`` (together they also make the minimiser's
reduced Hessian ``Q_uu - Q_uv Q_vv^-1 Q_vu`` positive definite). ``mu`` shifts both towards it
(``Q_uu + mu I``, ``Q_vv - mu I``); when the condition still fails, :class:`SaddleFailure` names
the step and the offending eigenvalue.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.control.ddp.derivatives import Expansion
from zenswarm.core.errors import ZenswarmError


class SaddleFailure(ZenswarmError):
    """The saddle-point condition Q_uu > 0, Q_vv < 0 fails at some step."""

    def __init__(self, step: int, min_eig_uu: float, max_eig_vv: float, mu: float):
        self.step, self.min_eig_uu, self.max_eig_vv, self.mu = step, min_eig_uu, max_eig_vv, mu
        super().__init__(
            f"saddle-point condition fails at step {step}: min eig Q_uu = {min_eig_uu:.3g} (needs > 0), "
            f"max eig Q_vv = {max_eig_vv:.3g} (needs < 0) with regularisation mu = {mu:.3g}"
        )


@dataclass(frozen=True)
class Gains:
    """Feed-forward ``l`` (N, m+q) and feedback ``K`` (N, m+q, n) for ``w = [u, v]``, and the
    predicted cost change ``dV = (sum l'Q_w, sum 1/2 l'Q_ww l)`` for a unit step."""

    l: np.ndarray
    K: np.ndarray
    dV: tuple[float, float]
    Vx0: np.ndarray
    Vxx0: np.ndarray
    n_u: int

    @property
    def l_u(self):
        return self.l[:, : self.n_u]

    @property
    def l_v(self):
        return self.l[:, self.n_u:]

    @property
    def K_u(self):
        return self.K[:, : self.n_u]

    @property
    def K_v(self):
        return self.K[:, self.n_u:]


def saddle_eigs(Q_ww: np.ndarray, m: int) -> tuple[float, float]:
    """(min eigenvalue of Q_uu, max eigenvalue of Q_vv); +inf / -inf for an absent player."""
    e_u = np.linalg.eigvalsh(Q_ww[:m, :m]).min() if m else np.inf
    e_v = np.linalg.eigvalsh(Q_ww[m:, m:]).max() if Q_ww.shape[0] > m else -np.inf
    return float(e_u), float(e_v)


def backward_pass(exp: Expansion, mu: float = 0.0, tol: float = 1e-12) -> Gains:
    """Eqs. 152-159 backward from ``V_x(N) = phi_x``, ``V_xx(N) = phi_xx``."""
    N, n, m = exp.fu.shape[0], exp.fx.shape[1], exp.fu.shape[2]
    q = exp.fv.shape[2]
    sign = np.concatenate([np.ones(m), -np.ones(q)])
    Bw = np.concatenate([exp.fu, exp.fv], axis=2)
    lw = np.concatenate([exp.lu, exp.lv], axis=1)
    lww = np.block([[exp.luu, exp.luv], [np.swapaxes(exp.luv, 1, 2), exp.lvv]])
    lwx = np.concatenate([exp.lux, exp.lvx], axis=1)
    l = np.zeros((N, m + q))
    K = np.zeros((N, m + q, n))
    Vx, Vxx = exp.phi_x.copy(), exp.phi_xx.copy()
    d1 = d2 = 0.0
    for k in range(N - 1, -1, -1):
        A, B = exp.fx[k], Bw[k]
        Q_x = exp.lx[k] + A.T @ Vx
        Q_w = lw[k] + B.T @ Vx
        VA, VB = Vxx @ A, Vxx @ B
        Q_xx = exp.lxx[k] + A.T @ VA
        Q_ww = lww[k] + B.T @ VB
        Q_wx = lwx[k] + B.T @ VA
        Q_reg = Q_ww + mu * np.diag(sign)
        e_u, e_v = saddle_eigs(Q_reg, m)
        if not (e_u > tol and e_v < -tol):
            raise SaddleFailure(k, e_u, e_v, mu)
        sol = np.linalg.solve(Q_reg, -np.concatenate([Q_w[:, None], Q_wx], axis=1))
        lk, Kk = sol[:, 0], sol[:, 1:]
        l[k], K[k] = lk, Kk
        d1 += lk @ Q_w
        d2 += 0.5 * lk @ Q_ww @ lk
        Vx = Q_x + Kk.T @ Q_w + Q_wx.T @ lk + Kk.T @ Q_ww @ lk
        Vxx = Q_xx + Kk.T @ Q_wx + Q_wx.T @ Kk + Kk.T @ Q_ww @ Kk
        Vxx = 0.5 * (Vxx + Vxx.T)
    return Gains(l=l, K=K, dV=(float(d1), float(d2)), Vx0=Vx, Vxx0=Vxx, n_u=m)


def report_gains(Q_u, Q_v, Q_uu, Q_vv, Q_uv, Q_ux, Q_vx):
    """The report's Schur-complement gains, eqs. 154-157 (used only to check :func:`backward_pass`)."""
    inv = np.linalg.inv
    Su = Q_uu - Q_uv @ inv(Q_vv) @ Q_uv.T
    Sv = Q_vv - Q_uv.T @ inv(Q_uu) @ Q_uv
    l_u = -inv(Su) @ (Q_u - Q_uv @ inv(Q_vv) @ Q_v)
    l_v = -inv(Sv) @ (Q_v - Q_uv.T @ inv(Q_uu) @ Q_u)
    K_u = -inv(Su) @ (Q_ux - Q_uv @ inv(Q_vv) @ Q_vx)
    K_v = -inv(Sv) @ (Q_vx - Q_uv.T @ inv(Q_uu) @ Q_ux)
    return l_u, l_v, K_u, K_v
