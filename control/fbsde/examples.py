"""The report's two FBSDE examples (section 3.7, "Simulation Results").

Linear: ``dx = (0.2 x + u + 0.5 x v) dt + 0.5 dW``, ``R = 2``, ``x(0) = 1``, ``T = 1``,
``g = 40 x_T^2``, basis ``[1, x, x^2]``, 2000 paths, ``dt = 0.004``, ``Q`` from 5 to 50,000; at
large ``Q`` the coefficients approach the LQR's ``[r(t), 0, p(t)]`` (``riccati`` with c = 0).
Nonlinear: the drift ``0.2 x`` becomes ``4 cos x`` (Fig. 32, Q = 5).
"""

from __future__ import annotations

import numpy as np

from zenswarm.control.fbsde.bases import make_basis
from zenswarm.control.fbsde.game import scalar_linear_game
from zenswarm.control.fbsde.lsmc import LSMCResult, LSMCSettings, solve_lsmc, solve_lsmc_iterated
from zenswarm.control.fbsde.riccati import scalar_riccati

REPORT = {"a": 0.2, "b": 1.0, "c": 0.5, "sigma": 0.5, "R": 2.0, "terminal_weight": 40.0, "x0": 1.0,
          "horizon": 1.0, "paths": 2000, "dt": 0.004}


def report_linear(Q: float, paths: int = 2000, dt: float = 0.004, seed: int = 0, x0_spread: float = 0.0,
                  nonlinear: bool = False, passes: int = 1) -> LSMCResult:
    """The report's example; ``passes > 1`` adds importance-sampled passes (``solve_lsmc_iterated``),
    which the nonlinear example needs (one pass scatters from 0.5 to 20 across seeds; see docs)."""
    r = REPORT
    drift = (lambda t, x: 4.0 * np.cos(x)) if nonlinear else None
    game = scalar_linear_game(r["a"], r["b"], r["c"], r["sigma"], r["R"], Q, r["terminal_weight"],
                              state_dependent_adversary=True, drift=drift,
                              name="nonlinear" if nonlinear else "linear")
    settings = LSMCSettings(horizon=r["horizon"], dt=dt, paths=paths, seed=seed, x0_spread=x0_spread)
    if passes > 1:
        return solve_lsmc_iterated(game, [r["x0"]], make_basis("poly", 1, 2), settings, passes)[-1]
    return solve_lsmc(game, [r["x0"]], make_basis("poly", 1, 2), settings)


def lqr_coefficients(ts) -> np.ndarray:
    """LQR value coefficients on ``[1, x, x^2]`` (the report's black dashed lines)."""
    r = REPORT
    p, rr = scalar_riccati(r["a"], r["b"], 0.0, r["sigma"], r["R"], float("inf"), r["terminal_weight"], ts,
                           r["horizon"])
    return np.stack([rr, np.zeros_like(p), p], axis=1)
