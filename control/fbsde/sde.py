"""Euler-Maruyama simulation of the forward process (eq. 182), seeded and reproducible.

    X_{i+1} = X_i + b(t_i, X_i) dt + Sigma(t_i, X_i) dW_i,   dW_i ~ N(0, dt I)

    >>> import numpy as np
    >>> X, dW = euler_maruyama(lambda t, x: 0 * x, lambda t, x: np.ones(x.shape + (1,)),
    ...                        np.zeros((4, 1)), np.linspace(0, 1, 11), np.random.default_rng(0))
    >>> X.shape, dW.shape, bool(np.allclose(X[-1], dW.sum(0)))
    ((11, 4, 1), (10, 4, 1), True)
"""

from __future__ import annotations

import numpy as np


def euler_maruyama(drift, diffusion, x0: np.ndarray, ts: np.ndarray, rng: np.random.Generator,
                   control=None, dW: np.ndarray | None = None):
    """Paths ``X`` (N+1, M, n) and increments ``dW`` (N, M, p).

    ``drift(t, x) -> (M, n)``, ``diffusion(t, x) -> (M, n, p)``. ``control(i, t, x) -> (M, n)``
    adds a feedback term (used to replay the controlled system on the same noise ``dW``).
    """
    x = np.array(x0, dtype=float)
    M, n = x.shape
    X = np.empty((len(ts), M, n))
    X[0] = x
    sig0 = diffusion(ts[0], x)
    p = sig0.shape[-1]
    if dW is None:
        dW = rng.normal(size=(len(ts) - 1, M, p)) * np.sqrt(np.diff(ts))[:, None, None]
    for i in range(len(ts) - 1):
        t, h = ts[i], ts[i + 1] - ts[i]
        step = drift(t, x) * h + np.einsum("mnp,mp->mn", diffusion(t, x), dW[i])
        if control is not None:
            step = step + control(i, t, x) * h
        x = x + step
        X[i + 1] = x
    return X, dW
