"""Scalar linear-quadratic game references for the FBSDE tests (issue item 7).

For ``dx = (a x + b u + c v) dt + sigma dW``, cost ``g x_T^2 + int 1/2 R u^2 - 1/2 Q v^2 dt``,
the value is ``V(t, x) = p(t) x^2 + r(t)`` with (substitute into eq. 168)

    p' = -2 a p + 2 p^2 k,   k = b^2/R - c^2/Q,   p(T) = g;     r' = -sigma^2 p,   r(T) = 0.

With ``w = 1/p`` the Riccati equation is linear, ``w' = 2 a w - 2 k``, so
``w(t) = (w_T - k/a) e^{2a(t-T)} + k/a`` (``w_T + 2k(T-t)`` for ``a = 0``); ``r`` is a quadrature.
The LQR of the report (no maximiser) is ``c = 0`` or ``Q = inf``.

:func:`lsmc_limit` is the same game after the scheme's time discretisation: the M -> infinity
limit of eq. 191 with the exact basis ``[1, x, x^2]``,

    p_i = (1 + a dt)^2 (p_{i+1} - 2 dt k p_{i+1}^2),   r_i = r_{i+1} + sigma^2 dt (p_{i+1} - 2 dt k p_{i+1}^2)

so Monte Carlo error and time-step bias can be told apart.

    >>> p, r = scalar_riccati(0.0, 1.0, 0.0, 1.0, 1.0, float("inf"), 1.0, [0.0])
    >>> round(float(p[0]), 12), round(float(r[0]), 6)   # w = 1 + 2 (1 - t): p(0) = 1/3, r = ln(3)/2
    (0.333333333333, 0.549306)
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import quad

from zenswarm.core.errors import ZenswarmError


def _k(b, c, R, Q):
    return b * b / R - (0.0 if math.isinf(Q) else c * c / Q)


def scalar_riccati(a, b, c, sigma, R, Q, g, ts, T=1.0):
    """p(t), r(t) at times ``ts`` (closed-form p, r by adaptive quadrature)."""
    k = _k(b, c, R, Q)

    def w(t):
        if g == 0:
            return math.inf
        if abs(a) < 1e-12:
            return 1 / g + 2 * k * (T - t)
        return (1 / g - k / a) * math.exp(2 * a * (t - T)) + k / a

    def p(t):
        wt = w(t)
        if wt <= 0:
            raise ZenswarmError(f"the game Riccati equation escapes to infinity before t = {t:.4g} "
                                "(the maximiser is too cheap: c^2/Q > b^2/R)")
        return 1 / wt

    ps = np.array([p(t) for t in ts])
    rs = np.array([sigma**2 * quad(p, t, T, epsabs=1e-13, epsrel=1e-12)[0] for t in ts])
    return ps, rs


def lsmc_limit(a, b, c, sigma, R, Q, g, T, steps):
    """The discretised recursion (see module docstring) on ``steps + 1`` grid points."""
    k, dt = _k(b, c, R, Q), T / steps
    p, r = np.empty(steps + 1), np.empty(steps + 1)
    p[-1], r[-1] = g, 0.0
    for i in range(steps - 1, -1, -1):
        m = p[i + 1] - 2 * dt * k * p[i + 1] ** 2
        p[i] = (1 + a * dt) ** 2 * m
        r[i] = r[i + 1] + sigma**2 * dt * m
    return p, r
