"""One-sided (upwind) first derivatives: first order, ENO2 and WENO5.

Every scheme takes values ``P`` that already carry ``GHOST`` = 3 ghost nodes on both ends of the
last two (spatial) axes -- any leading axes are a batch, e.g. narrow-band tiles -- and returns the
pair (D-phi, D+phi) along ``axis`` (-2 for x, -1 for y) on the interior nodes only. ``pad_linear``
fills the ghosts of a whole grid by linear extrapolation (outflow: fronts leave the box undisturbed).
WENO5 is Jiang & Shu's fifth-order scheme in the Hamilton-Jacobi form of Osher & Fedkiw, *Level Set
Methods* (2003), eqs. 3.25-3.35; ENO2 their second-order ENO taking the smaller second difference.
These numpy forms serve reinitialisation (``reinit``) and are the references that the compiled
front solver (``kernels``, the same schemes fused with the Hamiltonian) is tested against.

    >>> import numpy as np
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> P = pad_linear(np.tile(x**2, (11, 1)).T)
    >>> m, p = SCHEMES["weno5"](P, 0.1, axis=-2)
    >>> bool(np.allclose(m[3:-3], 2 * x[3:-3, None]) and np.allclose(p[3:-3], 2 * x[3:-3, None]))
    True
    >>> get_scheme("weno7")
    Traceback (most recent call last):
    ...
    ValueError: unknown upwind scheme 'weno7' (expected one of: first, eno2, weno5)
"""

from __future__ import annotations

import numpy as np

GHOST = 3


def pad_linear(phi: np.ndarray, k: int = GHOST) -> np.ndarray:
    """``phi`` (..., nx, ny) with k ghost nodes on each side of both last axes, linearly extrapolated."""
    dtype = phi.dtype if phi.dtype.kind == "f" else np.dtype(float)  # float32 stays float32
    nx, ny = phi.shape[-2:]
    out = np.empty(phi.shape[:-2] + (nx + 2 * k, ny + 2 * k), dtype=dtype)
    out[..., k:-k, k:-k] = phi
    up = np.arange(k, 0, -1, dtype=dtype)  # k, ..., 1: distance of each ghost from the edge
    inner = out[..., :, k:-k]
    for ghost, edge, nxt, dist in ((slice(0, k), k, k + 1, up), (slice(nx + k, None), nx + k - 1, nx + k - 2, up[::-1])):
        e = inner[..., edge: edge + 1, :]
        np.multiply(dist[:, None], e - inner[..., nxt: nxt + 1, :], out=inner[..., ghost, :])
        inner[..., ghost, :] += e
    for ghost, edge, nxt, dist in ((slice(0, k), k, k + 1, up), (slice(ny + k, None), ny + k - 1, ny + k - 2, up[::-1])):
        e = out[..., edge: edge + 1]
        np.multiply(dist, e - out[..., nxt: nxt + 1], out=out[..., ghost])
        out[..., ghost] += e
    return out


def _slab(P, axis, start, length):
    """Slice ``length`` nodes from ``start`` along ``axis`` and the interior along the other axis."""
    other = -1 if axis == -2 else -2
    index = [slice(None)] * P.ndim
    index[axis] = slice(start, start + length)
    index[other] = slice(GHOST, P.shape[other] - GHOST)
    return P[tuple(index)]


def _diffs(P, dx, axis):
    """D_m = (P_{m+1} - P_m)/dx along axis (interior of the other axis); node i <-> m = i + GHOST."""
    n = P.shape[axis] - 2 * GHOST
    a = _slab(P, axis, 0, n + 2 * GHOST)
    d = _take(a, axis, 1, n + 2 * GHOST - 1) - _take(a, axis, 0, n + 2 * GHOST - 1)
    d *= 1.0 / dx
    return d, n


def _take(a, axis, start, n):
    index = [slice(None)] * a.ndim
    index[axis] = slice(start, start + n)
    return a[tuple(index)]


def first_order(P: np.ndarray, dx: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    d, n = _diffs(P, dx, axis)  # D-phi_i = d_{i+2}, D+phi_i = d_{i+3}
    return _take(d, axis, GHOST - 1, n), _take(d, axis, GHOST, n)


def eno2(P: np.ndarray, dx: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    d, n = _diffs(P, dx, axis)
    dd = np.diff(d, axis=axis) * 0.5  # dd_m = (d_{m+1} - d_m)/2: second difference at node m + 1 - GHOST
    a = _take(dd, axis, GHOST - 2, n)  # centred at node i - 1
    b = _take(dd, axis, GHOST - 1, n)  # at node i
    c = _take(dd, axis, GHOST, n)  # at node i + 1
    minus = _take(d, axis, GHOST - 1, n) + np.where(np.abs(a) < np.abs(b), a, b)
    plus = _take(d, axis, GHOST, n) - np.where(np.abs(b) < np.abs(c), b, c)
    return minus, plus


def _weno(v1, v2, v3, v4, v5):
    """Jiang-Shu WENO5 combination of five consecutive differences (Osher-Fedkiw 3.28-3.35)."""
    t = v1 - 2 * v2 + v3
    s1 = t * t * (13.0 / 12.0)
    t = v1 - 4 * v2 + 3 * v3
    s1 += 0.25 * t * t
    t = v2 - 2 * v3 + v4
    s2 = t * t * (13.0 / 12.0)
    t = v2 - v4
    s2 += 0.25 * t * t
    t = v3 - 2 * v4 + v5
    s3 = t * t * (13.0 / 12.0)
    t = 3 * v3 - 4 * v4 + v5
    s3 += 0.25 * t * t
    eps = np.maximum(np.maximum(np.maximum(v1 * v1, v2 * v2), np.maximum(v3 * v3, v4 * v4)), v5 * v5)
    eps *= 1e-6
    eps += 1e-99
    s1 += eps
    s2 += eps
    s3 += eps
    a1 = 0.1 / (s1 * s1)
    a2 = 0.6 / (s2 * s2)
    a3 = 0.3 / (s3 * s3)
    q = a1 * (v1 / 3 - 7 * v2 / 6 + 11 * v3 / 6)
    q += a2 * (-v2 / 6 + 5 * v3 / 6 + v4 / 3)
    q += a3 * (v3 / 3 + 5 * v4 / 6 - v5 / 6)
    a1 += a2
    a1 += a3
    q /= a1
    return q


def weno5(P: np.ndarray, dx: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Both one-sided WENO5 derivatives from one pass (Jiang & Peng 2000 form).

    With e_k the second differences of the first differences D, D-phi and D+phi share the centred
    part (-D_{i-1} + 7 D_i + 7 D_{i+1} - D_{i+2})/12 and every smoothness indicator (each is a
    window of the same three arrays, shifted by one node), so the pair costs about half of two
    separate ``_weno`` calls. ``_weno`` stays as the readable reference (tests compare the two).
    The front solver itself uses the compiled form in ``kernels``; this one serves ``reinit``.
    """
    d, n = _diffs(P, dx, axis)  # d_m, m = 0..n+4; node i uses d_i..d_{i+5}
    e = np.diff(d, axis=axis)  # e_m = d_{m+1} - d_m, m = 0..n+3
    e0, e1 = _take(e, axis, 0, n + 3), _take(e, axis, 1, n + 3)  # windows (e_m, e_{m+1})
    t = e0 - e1
    t *= t
    t *= 13.0
    u = e0 - 3.0 * e1
    u *= u
    g = t + 3.0 * u  # 13 (x - y)^2 + 3 (x - 3y)^2  (IS0 of D-, IS2 of D+)
    u = e0 + e1
    u *= u
    f = t + 3.0 * u  # 13 (x - y)^2 + 3 (x + y)^2  (IS1)
    u = 3.0 * e0 - e1
    u *= u
    hh = t + 3.0 * u  # 13 (x - y)^2 + 3 (3x - y)^2  (IS2 of D-, IS0 of D+)
    eps = 12e-6  # Jiang-Shu's 1e-6 on indicators scaled by 12, for O(1) slopes (distance functions)
    alpha_g = g
    alpha_g += eps
    np.square(alpha_g, out=alpha_g)
    np.divide(1.0, alpha_g, out=alpha_g)
    alpha_f = f
    alpha_f += eps
    np.square(alpha_f, out=alpha_f)
    np.divide(1.0, alpha_f, out=alpha_f)
    alpha_h = hh
    alpha_h += eps
    np.square(alpha_h, out=alpha_h)
    np.divide(1.0, alpha_h, out=alpha_h)
    third = _take(e, axis, 0, n + 2) - 2.0 * _take(e, axis, 1, n + 2)
    third += _take(e, axis, 2, n + 2)  # E_m = e_m - 2 e_{m+1} + e_{m+2}
    centre = _take(d, axis, 2, n) + _take(d, axis, 3, n)
    centre *= 7.0
    centre -= _take(d, axis, 1, n)
    centre -= _take(d, axis, 4, n)
    centre *= 1.0 / 12.0

    def phi_weno(a0, a1, a2, ea, eb):  # a_k = 1/(eps + IS_k)^2; linear weights 1, 6, 3
        s = 6.0 * a1
        s += a0
        a2 = 3.0 * a2
        s += a2
        out = a0 * ea
        out *= 1.0 / 3.0
        a2 -= 0.5 * s
        a2 *= eb
        a2 *= 1.0 / 6.0
        out += a2
        out /= s
        return out

    sl = lambda a, m: _take(a, axis, m, n)  # noqa: E731
    minus = centre - phi_weno(sl(alpha_g, 0), sl(alpha_f, 1), sl(alpha_h, 2), sl(third, 0), sl(third, 1))
    plus = centre + phi_weno(sl(alpha_h, 3), sl(alpha_f, 2), sl(alpha_g, 1), sl(third, 2), sl(third, 1))
    return minus, plus


def weno5_reference(P: np.ndarray, dx: float, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """Textbook WENO5 (two separate ``_weno`` calls); the reference for ``weno5``."""
    d, n = _diffs(P, dx, axis)  # D-phi_{i+j} = d_{i+2+j}, D+phi_{i+j} = d_{i+3+j}
    s = [_take(d, axis, m, n) for m in range(6)]
    return _weno(s[0], s[1], s[2], s[3], s[4]), _weno(s[5], s[4], s[3], s[2], s[1])


SCHEMES = {"first": first_order, "eno2": eno2, "weno5": weno5}
#: Spatial order of accuracy of each scheme on smooth data.
ORDER = {"first": 1, "eno2": 2, "weno5": 5}


def get_scheme(name: str):
    """Scheme by name; an unknown name is a ValueError that echoes it."""
    try:
        return SCHEMES[name]
    except KeyError:
        raise ValueError(f"unknown upwind scheme {name!r} (expected one of: {', '.join(SCHEMES)})") from None
