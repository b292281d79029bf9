"""A PDE reference for scalar games with constant ``k = b^2/R - c^2/Q > 0`` (additive adversary).

The HJI equation 168 in 1-D with ``q = 0``, ``V_t + 1/2 sigma^2 V_xx + f V_x - 1/2 k V_x^2 = 0``,
is linearised by the Cole-Hopf transform ``V = -lam ln psi`` with ``lam = sigma^2 / k``:

    psi_t + 1/2 sigma^2 psi_xx + f psi_x = 0,   psi(T, x) = exp(-g(x) / lam)

(substitute: the ``psi_x^2`` terms cancel exactly when ``1/2 sigma^2 lam = 1/2 k lam^2``). The
linear equation is solved backward by Crank-Nicolson on a uniform grid with ``psi = 0`` far out
(where ``g`` is large). It needs no regression, so it checks the LSMC scheme on nonlinear drifts
such as the report's ``4 cos x``, and it reproduces the Riccati solution on linear ones (tests).

    >>> import numpy as np
    >>> v = cole_hopf_value(lambda x: 0.2 * x, 0.5, 0.45, lambda x: 4.0 * x**2, 1.0, 1.0)
    >>> round(v, 3)   # the Riccati value V(0, 1) of the same game is 1.5695
    1.569
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_banded

from zenswarm.core.errors import ZenswarmError


def cole_hopf_value(f, sigma: float, k: float, g, horizon: float, x0: float, lo: float = -4.0, hi: float = 5.0,
                    cells: int = 1800, steps: int = 2000) -> float:
    """V(0, x0) of ``dx = (f(x) + b u + c v) dt + sigma dW``, cost ``g(x_T) + int 1/2 R u^2 - 1/2 Q v^2``."""
    if not k > 0:
        raise ZenswarmError(f"the Cole-Hopf reference needs k = b^2/R - c^2/Q > 0, got {k}")
    if not lo < x0 < hi:
        raise ZenswarmError(f"x0 = {x0} must lie inside the grid [{lo}, {hi}]")
    lam = sigma**2 / k
    x = np.linspace(lo, hi, cells + 1)
    h, dt = x[1] - x[0], horizon / steps
    # log-space start: psi = exp(-(g - g_min) / lam) (a constant factor drops out of V via g_min)
    gx = g(x)
    g_min = float(gx.min())
    psi = np.exp(-(gx - g_min) / lam)
    diff, adv = 0.5 * sigma**2 / h**2, f(x) / (2 * h)
    lower, diag, upper = diff - adv, -2 * diff * np.ones_like(x), diff + adv  # operator L psi
    ab = np.zeros((3, len(x)))  # (I - dt/2 L) in banded form, Dirichlet 0 at both ends
    ab[0, 1:] = -0.5 * dt * upper[:-1]
    ab[1] = 1 - 0.5 * dt * diag
    ab[2, :-1] = -0.5 * dt * lower[1:]
    ab[1, 0] = ab[1, -1] = 1.0
    ab[0, 1] = ab[2, -2] = 0.0
    for _ in range(steps):
        rhs = psi + 0.5 * dt * (diag * psi + lower * np.roll(psi, 1) + upper * np.roll(psi, -1))
        rhs[0] = rhs[-1] = 0.0
        psi = solve_banded((1, 1), ab, rhs)
    value = np.interp(x0, x, psi)
    if not value > 0:
        raise ZenswarmError("the Cole-Hopf reference underflowed; widen the grid or check g")
    return float(g_min - lam * np.log(value))
