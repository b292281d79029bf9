"""Quadratic expansions of a game along a trajectory (the ingredients of eqs. 143 and 152).

Three ways to get them, chosen by name (an unknown name is an error that echoes it):

- ``"complex-step"`` (default): first derivatives as ``Im f(z + i h e_j) / h`` with ``h = 1e-20``,
  exact to rounding (no subtractive cancellation); Hessians by central differences of those
  complex-step gradients (error ``O(h^2)``, about 1e-8 relative with ``h = 1e-4 * scale``);
- ``"finite-difference"``: central differences for both (about 1e-7 / 1e-5 relative);
- ``"analytic"``: the problem's own ``expansion`` function.

All are vectorised over the time steps: ``z = [x, u, v]`` of shape ``(N, n + m + q)`` is
perturbed in one batch, so the user functions run a handful of times per expansion, not N times.
As in the report, second derivatives of the dynamics are dropped (Gauss-Newton form).

    >>> import numpy as np
    >>> jac = jacobian(lambda z: np.sin(z), np.array([[0.0, 1.0]]), "complex-step")
    >>> np.allclose(jac[0], np.diag(np.cos([0.0, 1.0])), atol=1e-15)
    True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from zenswarm.core.errors import ZenswarmError

METHODS = ("complex-step", "finite-difference", "analytic")
_CS_STEP = 1e-20


def check_method(method: str) -> str:
    if method not in METHODS:
        raise ZenswarmError(f"unknown derivative method {method!r}; choose one of {', '.join(METHODS)}")
    return method


@dataclass(frozen=True)
class Expansion:
    """Derivatives at N points: dynamics Jacobians and cost gradients/Hessians, plus terminal terms."""

    fx: np.ndarray  # (N, n, n)
    fu: np.ndarray  # (N, n, m)
    fv: np.ndarray  # (N, n, q)
    lx: np.ndarray  # (N, n)
    lu: np.ndarray  # (N, m)
    lv: np.ndarray  # (N, q)
    lxx: np.ndarray  # (N, n, n)
    luu: np.ndarray  # (N, m, m)
    lvv: np.ndarray  # (N, q, q)
    lux: np.ndarray  # (N, m, n)
    lvx: np.ndarray  # (N, q, n)
    luv: np.ndarray  # (N, m, q)
    phi_x: np.ndarray  # (n,)
    phi_xx: np.ndarray  # (n, n)

    def fields(self) -> dict[str, np.ndarray]:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def _steps(z: np.ndarray) -> np.ndarray:
    return 1e-4 * np.maximum(1.0, np.abs(z))  # (N, d) relative step for real differences


def jacobian(fun: Callable, z: np.ndarray, method: str) -> np.ndarray:
    """Jacobian of a vector function ``fun(z) -> (N, p)`` at ``z`` (N, d): returns (N, p, d)."""
    d = z.shape[1]
    eye = np.eye(d)
    if method == "complex-step":
        out = fun(z[:, None, :] + 1j * _CS_STEP * eye[None])  # (N, d, p)
        return np.moveaxis(np.imag(out) / _CS_STEP, 1, 2)
    h = _steps(z)[:, :, None] * eye[None]  # (N, d, d)
    plus, minus = fun(z[:, None, :] + h), fun(z[:, None, :] - h)
    return np.moveaxis((plus - minus) / (2 * np.diagonal(h, axis1=1, axis2=2))[:, :, None], 1, 2)


def gradient(fun: Callable, z: np.ndarray, method: str) -> np.ndarray:
    """Gradient of a scalar function ``fun(z) -> (N,)``: returns (N, d)."""
    return jacobian(lambda w: fun(w)[..., None], z, method)[:, 0, :]


def hessian(fun: Callable, z: np.ndarray, method: str) -> np.ndarray:
    """Hessian of a scalar function: central differences of its gradient, symmetrised (N, d, d)."""
    n_pts, d = z.shape
    h = _steps(z) * (10.0 if method == "finite-difference" else 1.0)
    shifts = h[:, :, None] * np.eye(d)[None]  # (N, d, d): row j = h_j e_j
    grad = lambda w: gradient(fun, w, method)  # noqa: E731
    plus = grad((z[:, None, :] + shifts).reshape(-1, d)).reshape(n_pts, d, d)
    minus = grad((z[:, None, :] - shifts).reshape(-1, d)).reshape(n_pts, d, d)
    hess = (plus - minus) / (2 * h[:, :, None])  # row j = d grad / d z_j
    return 0.5 * (hess + np.swapaxes(hess, 1, 2))


def expand(step: Callable, cost: Callable, terminal: Callable, xs: np.ndarray, us: np.ndarray,
           vs: np.ndarray, method: str = "complex-step") -> Expansion:
    """Numerical expansion of ``step`` (or ``f``) and ``cost`` at the N points ``(xs[:N], us, vs)``
    and of ``terminal`` at ``xs[-1]`` (``xs`` has N + 1 rows)."""
    check_method(method)
    if method == "analytic":
        raise ZenswarmError("analytic derivatives need the problem's own expansion function")
    n, m = xs.shape[1], us.shape[1]
    q = vs.shape[1]
    z = np.concatenate([xs[: len(us)], us, vs], axis=1)

    def split(w):
        return w[..., :n], w[..., n:n + m], w[..., n + m:]

    jac = jacobian(lambda w: step(*split(w)), z, method)
    hess = hessian(lambda w: cost(*split(w)), z, method)
    grad = gradient(lambda w: cost(*split(w)), z, method)
    xT = xs[-1:]
    phi_x = gradient(terminal, xT, method)[0]
    phi_xx = hessian(terminal, xT, method)[0]
    iu, iv = slice(n, n + m), slice(n + m, n + m + q)
    return Expansion(
        fx=jac[:, :, :n], fu=jac[:, :, iu], fv=jac[:, :, iv],
        lx=grad[:, :n], lu=grad[:, iu], lv=grad[:, iv],
        lxx=hess[:, :n, :n], luu=hess[:, iu, iu], lvv=hess[:, iv, iv],
        lux=hess[:, iu, :n], lvx=hess[:, iv, :n], luv=hess[:, iu, iv],
        phi_x=phi_x, phi_xx=phi_xx,
    )


def compare(a: Expansion, b: Expansion) -> dict[str, float]:
    """Largest relative difference per field, ``max|a - b| / max(1, max|b|)`` (the check mode)."""
    out = {}
    for name, value in a.fields().items():
        other = getattr(b, name)
        if value.shape != other.shape:
            raise ZenswarmError(f"derivative check: {name} has shape {value.shape}, expected {other.shape}")
        scale = max(1.0, float(np.max(np.abs(other), initial=0.0)))
        out[name] = float(np.max(np.abs(value - other), initial=0.0)) / scale
    return out
