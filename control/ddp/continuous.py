"""Continuous-time GT-DDP (report section 3.6, eqs. 137-149), integrated with scipy.

Backward: along the nominal ``(xbar, ubar, vbar)`` the value expansion ``V_x(t)``, ``V_xx(t)``
obeys (derived from the HJBI equation 137; the report's ``2 V_xx F_x`` is the symmetric form
``F_x'V_xx + V_xx F_x`` written as a quadratic form)

    Q_x = L_x + F_x'V_x,  Q_w = L_w + F_w'V_x,  Q_xx = L_xx + F_x'V_xx + V_xx F_x,
    Q_ww = L_ww,  Q_wx = L_wx + F_w'V_xx,           w = [u, v]   (eq. 143)
    [l, K] = -Q_ww^-1 [Q_w, Q_wx]                                    (eqs. 144-148)
    -dV_x/dt  = Q_x + K'Q_w + Q_wx'l + K'Q_ww l
    -dV_xx/dt = Q_xx + K'Q_wx + Q_wx'K + K'Q_ww K                      (eq. 149)

with ``V_x(t_f) = phi_x``, ``V_xx(t_f) = phi_xx``; two scalars collect the predicted change
``int l'Q_w dt`` and ``int 1/2 l'Q_ww l dt``. Here ``Q_uu = L_uu`` and ``Q_vv = L_vv`` are the
user's weights, so the saddle condition is checked once and cannot fail later (the report's point
about continuous GT-DDP's stability).

Forward: ``dx/dt = F(x, ubar + gamma l_u + K_u (x - xbar), vbar + gamma l_v + K_v (x - xbar))``
with the cost integrated alongside by classical RK4 on the grid (scipy's adaptive RK45 took ~30x
more evaluations on the quadrotor's stiff closed loop for no visible gain); ``gamma`` is the report's multiplier (0.8 for the pendulum).
Nominal quantities are linear in time between grid points.
"""

from __future__ import annotations

import logging
import time

import numpy as np
from scipy.integrate import solve_ivp

from zenswarm.control.ddp.backward import saddle_eigs
from zenswarm.control.ddp.derivatives import compare, expand
from zenswarm.control.ddp.problem import GameProblem
from zenswarm.control.ddp.settings import DDPResult, DDPSettings, iterations_to_converge
from zenswarm.core.errors import ZenswarmError

log = logging.getLogger(__name__)


class _Grid:
    """Piecewise-linear interpolation of arrays given on the uniform grid ``k dt``."""

    def __init__(self, dt: float, values: np.ndarray):
        self.dt, self.values, self.last = dt, values, values.shape[0] - 1

    def __call__(self, t: float) -> np.ndarray:
        s = min(max(t / self.dt, 0.0), float(self.last))
        k = min(int(s), self.last - 1) if self.last else 0
        w = s - k
        return self.values[k] * (1 - w) + self.values[k + 1] * w if self.last else self.values[0]


def rollout(problem: GameProblem, ts, xbar, ubar, vbar, l=None, K=None, gamma=1.0, settings=DDPSettings()):
    """Integrate the closed-loop dynamics and the running cost; returns (xs, us, vs, cost) on ``ts``."""
    n, m = problem.n_x, problem.n_u
    if l is None:
        l = np.zeros((len(ts), m + problem.n_v))
        K = np.zeros((len(ts), m + problem.n_v, n))
    packed = np.concatenate([xbar, np.concatenate([ubar, vbar], 1) + gamma * l, K.reshape(len(ts), -1)], 1)
    grid = _Grid(problem.dt, packed)

    def control(t, x):
        p = grid(t)
        return p[n:n + l.shape[1]] + p[n + l.shape[1]:].reshape(K.shape[1:]) @ (x - p[:n])

    def rhs(t, y):
        x = y[:n]
        w = control(t, x)
        return np.concatenate([problem.f(x, w[:m], w[m:]), [problem.running_cost(x, w[:m], w[m:])]])

    # classical RK4 on the grid (the nominal is piecewise linear in t, so steps align with its kinks)
    h = problem.dt
    ys = np.empty((len(ts), n + 1))
    ys[0] = np.concatenate([problem.x0, [0.0]])
    with np.errstate(all="ignore"):
        for k in range(len(ts) - 1):
            t, y = ts[k], ys[k]
            k1 = rhs(t, y)
            k2 = rhs(t + h / 2, y + h / 2 * k1)
            k3 = rhs(t + h / 2, y + h / 2 * k2)
            k4 = rhs(t + h, y + h * k3)
            ys[k + 1] = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if not np.all(np.isfinite(ys[k + 1])):
                return None
    xs = ys[:, :n]
    ws = np.array([control(t, x) for t, x in zip(ts, xs)])
    cost = float(ys[-1, n] + problem.terminal_cost(xs[-1]))
    return xs, ws[:, :m], ws[:, m:], cost


def backward(problem: GameProblem, ts, exp, settings: DDPSettings):
    """Integrate eq. 149 from ``t_f`` to 0; returns gains ``l`` (N+1, m+q), ``K`` and the values."""
    n, m = problem.n_x, problem.n_u
    lww = np.block([[exp.luu, exp.luv], [np.swapaxes(exp.luv, 1, 2), exp.lvv]])
    for k in range(len(ts)):
        e_u, e_v = saddle_eigs(lww[k], m)
        if not (e_u > 0 and e_v < 0):
            raise ZenswarmError(f"{problem.name}: continuous GT-DDP needs L_uu > 0 and L_vv < 0; at t = {ts[k]:.4g} "
                                f"min eig L_uu = {e_u:.3g}, max eig L_vv = {e_v:.3g}")
    Fw = np.concatenate([exp.fu, exp.fv], axis=2)
    lw = np.concatenate([exp.lu, exp.lv], axis=1)
    lwx = np.concatenate([exp.lux, exp.lvx], axis=1)
    N1, p = len(ts), m + problem.n_v
    parts = [exp.fx.reshape(N1, -1), Fw.reshape(N1, -1), exp.lx, lw, exp.lxx.reshape(N1, -1),
             lww.reshape(N1, -1), lwx.reshape(N1, -1)]
    sizes = np.cumsum([0] + [a.shape[1] for a in parts])
    grid = _Grid(problem.dt, np.concatenate(parts, axis=1))

    def terms(t, Vx, Vxx):
        g = grid(t)
        fx, Fw_, lx, lw_, lxx, lww_, lwx_ = (g[sizes[i]:sizes[i + 1]] for i in range(7))
        fx, Fw_, lxx = fx.reshape(n, n), Fw_.reshape(n, p), lxx.reshape(n, n)
        lww_, lwx_ = lww_.reshape(p, p), lwx_.reshape(p, n)
        Q_x, Q_w = lx + fx.T @ Vx, lw_ + Fw_.T @ Vx
        Q_xx = lxx + fx.T @ Vxx + Vxx @ fx
        Q_wx = lwx_ + Fw_.T @ Vxx
        sol = np.linalg.solve(lww_, -np.concatenate([Q_w[:, None], Q_wx], axis=1))
        return Q_x, Q_w, Q_xx, lww_, Q_wx, sol[:, 0], sol[:, 1:]

    def rhs(t, y):
        Vx, Vxx = y[:n], y[n:n + n * n].reshape(n, n)
        Q_x, Q_w, Q_xx, Q_ww, Q_wx, l, K = terms(t, Vx, Vxx)
        dVx = Q_x + K.T @ Q_w + Q_wx.T @ l + K.T @ Q_ww @ l
        dVxx = Q_xx + K.T @ Q_wx + Q_wx.T @ K + K.T @ Q_ww @ K
        dVxx = 0.5 * (dVxx + dVxx.T)
        return -np.concatenate([dVx, dVxx.ravel(), [l @ Q_w, 0.5 * l @ Q_ww @ l]])

    y_T = np.concatenate([exp.phi_x, exp.phi_xx.ravel(), [0.0, 0.0]])
    sol = solve_ivp(rhs, (ts[-1], 0.0), y_T, t_eval=ts[::-1], rtol=settings.rtol, atol=settings.atol,
                    max_step=4 * problem.dt)
    if not sol.success or not np.all(np.isfinite(sol.y)):
        raise ZenswarmError(f"{problem.name}: backward value equations diverged ({sol.message})")
    Y = sol.y.T[::-1]
    l = np.empty((N1, p))
    K = np.empty((N1, p, n))
    for k, t in enumerate(ts):
        *_, l[k], K[k] = terms(t, Y[k, :n], Y[k, n:n + n * n].reshape(n, n))
    # the two scalars accumulate forward-in-sign: y(0) = int_0^T (...) dt
    return l, K, Y[0, :n], Y[0, n:n + n * n].reshape(n, n), (float(Y[0, -2]), float(Y[0, -1]))


def solve_continuous(problem: GameProblem, settings: DDPSettings = DDPSettings(), progress=None) -> DDPResult:
    """Continuous GT-DDP with a fixed multiplier ``gamma`` (halved if a rollout blows up);
    ``progress(iterations done)`` if given."""
    gamma = settings.gamma if settings.gamma is not None else problem.gamma
    ts = np.arange(problem.steps + 1) * problem.dt
    us, vs = problem.initial_controls()
    first = rollout(problem, ts, np.zeros((len(ts), problem.n_x)), us, vs, settings=settings)
    if first is None:
        raise ZenswarmError(f"{problem.name}: the initial rollout is not finite")
    xs, us, vs, cost = first
    costs, converged, info = [cost], False, {"gamma": [], "seconds": []}
    l = K = Vx0 = Vxx0 = None
    for done in range(settings.max_iterations):
        if progress is not None:
            progress(done)
        started = time.perf_counter()
        points = (problem.f, problem.running_cost, problem.terminal_cost, np.concatenate([xs, xs[-1:]]), us, vs)
        if settings.derivatives == "analytic":
            raise ZenswarmError(f"{problem.name}: the continuous solver differentiates numerically; "
                                "use complex-step or finite-difference")
        exp = expand(*points, settings.derivatives)
        if settings.check_derivatives:
            other = "finite-difference" if settings.derivatives == "complex-step" else "complex-step"
            info["derivative_check"] = {"against": other, **compare(exp, expand(*points, other))}
        l, K, Vx0, Vxx0, dV = backward(problem, ts, exp, settings)
        if abs(dV[0]) + abs(dV[1]) < settings.tolerance * (1 + abs(cost)):
            converged = True
            break
        g = gamma
        while (trial := rollout(problem, ts, xs, us, vs, l, K, g, settings)) is None:
            g *= 0.5
            if g < 1e-6:
                raise ZenswarmError(f"{problem.name}: forward rollout diverges even with gamma = {g:.2g}")
        info["gamma"].append(g)
        info["seconds"].append(time.perf_counter() - started)
        xs, us, vs, new_cost = trial
        change, cost = abs(new_cost - cost), new_cost
        costs.append(cost)
        log.debug("iteration %d: cost %.10g gamma %.3g", len(costs) - 1, cost, g)
        if change < settings.tolerance * (1 + abs(cost)):
            converged = True
            break
    m = problem.n_u
    return DDPResult(
        ts=ts, xs=xs, us=us, vs=vs, costs=costs, converged=converged,
        iterations_to_converge=iterations_to_converge(costs, settings.tolerance),
        K_u=K[:, :m], K_v=K[:, m:], l_u=l[:, :m], l_v=l[:, m:], Vx0=Vx0, Vxx0=Vxx0, mode="continuous", info=info,
    )
