"""Discrete-time GT-DDP (report section 3.6, eqs. 150-159): the solver loop.

Each iteration expands the game along the nominal trajectory (``derivatives``), runs the backward
sweep (``backward``) and a forward pass

    u_k = u_k + alpha l_u,k + K_u,k (x_k - xbar_k),   v_k = v_k + alpha l_v,k + K_v,k (x_k - xbar_k)

with a line search on ``alpha``. In a min-max game the cost may rise or fall, so a step is accepted
when the actual change agrees with the quadratic model's prediction
``alpha dV_1 + alpha^2 dV_2`` (ratio in ``settings.accept_ratio``); that ratio tends to 1 as
``alpha -> 0`` whenever the gradient is non-zero, so the search ends. On a linear-quadratic game the
model is exact and the first full step lands on the saddle point (one iteration).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from zenswarm.control.ddp.backward import Gains, SaddleFailure, backward_pass
from zenswarm.control.ddp.derivatives import compare, expand
from zenswarm.control.ddp.problem import DiscreteGame
from zenswarm.control.ddp.settings import DDPResult, DDPSettings, iterations_to_converge
from zenswarm.core.errors import ZenswarmError

log = logging.getLogger(__name__)


def rollout(game: DiscreteGame, us: np.ndarray, vs: np.ndarray) -> tuple[np.ndarray, float]:
    """Open-loop rollout: states (N+1, n) and total cost."""
    xs = np.empty((game.steps + 1, game.n_x))
    xs[0] = game.x0
    for k in range(game.steps):
        xs[k + 1] = game.step(xs[k], us[k], vs[k])
    return xs, total_cost(game, xs, us, vs)


def total_cost(game: DiscreteGame, xs, us, vs) -> float:
    return float(np.sum(game.stage_cost(xs[:-1], us, vs)) + game.terminal_cost(xs[-1]))


def forward_pass(game: DiscreteGame, xs, us, vs, gains: Gains, alpha: float):
    """Closed-loop rollout with both players' updated policies (eq. 153)."""
    m = game.n_u
    new_x = np.empty_like(xs)
    new_u, new_v = np.empty_like(us), np.empty_like(vs)
    new_x[0] = game.x0
    for k in range(game.steps):
        dw = alpha * gains.l[k] + gains.K[k] @ (new_x[k] - xs[k])
        new_u[k] = us[k] + dw[:m]
        new_v[k] = vs[k] + dw[m:]
        new_x[k + 1] = game.step(new_x[k], new_u[k], new_v[k])
        if not np.all(np.isfinite(new_x[k + 1])):
            return None
    return new_x, new_u, new_v, total_cost(game, new_x, new_u, new_v)


def expansion_of(game: DiscreteGame, xs, us, vs, settings: DDPSettings, info: dict | None = None):
    if settings.derivatives == "analytic":
        if game.expansion is None:
            raise ZenswarmError(f"{game.name}: derivatives='analytic' but the problem supplies none")
        exp = game.expansion(xs, us, vs)
    else:
        exp = expand(game.step, game.stage_cost, game.terminal_cost, xs, us, vs, settings.derivatives)
    if settings.check_derivatives:
        other = "finite-difference" if settings.derivatives == "complex-step" else "complex-step"
        gap = compare(exp, expand(game.step, game.stage_cost, game.terminal_cost, xs, us, vs, other))
        log.info("derivative check %s vs %s: worst %s = %.2e", settings.derivatives, other,
                 max(gap, key=gap.get), max(gap.values()))
        if info is not None:
            info["derivative_check"] = {"against": other, **gap}
    return exp


def solve_discrete(game: DiscreteGame, settings: DDPSettings = DDPSettings(), progress=None) -> DDPResult:
    """Run discrete GT-DDP from the game's initial controls; ``progress(iterations done)`` if given."""
    us, vs = game.initial_controls()
    xs, cost = rollout(game, us, vs)
    if not np.isfinite(cost):
        raise ZenswarmError(f"{game.name}: the initial rollout is not finite")
    costs, mu, converged = [cost], settings.mu_init, False
    gains = good = None
    info = {"mu": [], "alpha": [], "seconds": []}
    for done in range(settings.max_iterations):
        if progress is not None:
            progress(done)
        started = time.perf_counter()
        exp = expansion_of(game, xs, us, vs, settings, info)
        gains, mu = _backward_with_regularisation(exp, mu, settings)
        if gains is None:
            break
        good = gains
        band = settings.tolerance * (1 + abs(cost))
        if abs(gains.dV[0]) + abs(gains.dV[1]) < band:
            converged = mu <= settings.mu_min  # a tiny step under heavy regularisation is a stall
            info["stalled"] = not converged
            break
        accepted = None
        for alpha in settings.alphas:
            trial = forward_pass(game, xs, us, vs, gains, alpha)
            if trial is None:
                continue
            expected = alpha * gains.dV[0] + alpha**2 * gains.dV[1]
            ratio = (trial[3] - cost) / expected if expected != 0 else 1.0
            if settings.accept_ratio[0] <= ratio <= settings.accept_ratio[1] or abs(trial[3] - cost) < band:
                accepted = (alpha, trial)
                break
        if accepted is None:
            mu = max(settings.mu_min, mu * settings.mu_factor)
            log.info("line search failed; mu -> %.3g", mu)
            if mu > settings.mu_max:
                break
            continue
        alpha, (xs, us, vs, new_cost) = accepted
        mu = 0.0 if mu <= settings.mu_min else mu / settings.mu_factor
        info["mu"].append(mu)
        info["alpha"].append(alpha)
        info["seconds"].append(time.perf_counter() - started)
        change, cost = abs(new_cost - cost), new_cost
        costs.append(cost)
        log.debug("iteration %d: cost %.10g alpha %.3g mu %.3g", len(costs) - 1, cost, alpha, mu)
        if change < settings.tolerance * (1 + abs(cost)) and mu <= settings.mu_min:
            converged = True
            break
    if good is None:
        raise ZenswarmError(f"{game.name}: saddle-point condition Q_uu > 0, Q_vv < 0 cannot be restored "
                            f"by regularisation up to mu = {settings.mu_max:g}")
    gains = good
    return DDPResult(
        ts=np.arange(game.steps + 1) * game.dt, xs=xs, us=us, vs=vs, costs=costs, converged=converged,
        iterations_to_converge=iterations_to_converge(costs, settings.tolerance),
        K_u=gains.K_u, K_v=gains.K_v, l_u=gains.l_u, l_v=gains.l_v, Vx0=gains.Vx0, Vxx0=gains.Vxx0,
        mode="discrete", info=info,
    )


def _backward_with_regularisation(exp, mu: float, settings: DDPSettings):
    while True:
        try:
            return backward_pass(exp, mu), mu
        except SaddleFailure as failure:
            if settings.on_saddle_failure == "raise":
                raise
            mu = max(settings.mu_min, mu * settings.mu_factor)
            if mu > settings.mu_max:
                log.warning("giving up: %s", failure)
                return None, mu
