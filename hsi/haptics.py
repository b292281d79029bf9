r"""From manipulability to a force on the operator's hand (report §2.1, eqs. 5-10).

The force resists the operator's motion and is large when M~ is small: the range [0, N_f] of M~
maps onto [0, H] by the linear map (eq. 5) or the inverse-exponential map (eq. 6),

    F_l(M~) = H (1 - M~ / N_f)                                                        (eq. 5)
    F_e(M~) = H (exp(-a M~) - exp(-a N_f)) / (1 - exp(-a N_f))                         (eq. 6)

both with F(0) = H and F(N_f) = 0. F_e is evaluated in a form that cannot overflow for large |a|
and tends to F_l as a -> 0 (the report's formula is 0/0 there). Negative a keeps the force high over
a wider range of M~ (the report's Figure 2).

Rendering (eqs. 7-10): the device's (x, z) deflection gives a magnitude mag and an angle theta, and

    F_x = -sgn(x) F mag |cos theta|,   F_y = 0,   F_z = -sgn(z) F mag |sin theta|     (eqs. 9-10)

with H = 1, so the device never pushes harder than the user's deflection. The report's
theta = arctan(z / x) (eq. 8) loses the quadrant and is undefined at x = 0; here theta = atan2(z, x).
Because eqs. 9-10 take |cos|, |sin| and restore the signs by sgn, the quadrant loss is harmless for
x != 0 (both give exactly F = -F(M~) (x, z), checked in tests/test_hsi_haptics.py); atan2 only fixes
x = 0 (z/0) and the origin (0/0). Saturation: F(M~)/H is clipped to [0, 1] (M~ slightly above N_f
from round-off, or an out-of-range M~ from a stale message, cannot flip or amplify the force) and
an optional ``limit`` caps |F| at the device's maximum force.

    >>> linear_map(0.0, 4), linear_map(4.0, 4), exp_map(0.0, 4, alpha=2.0), exp_map(4.0, 4, alpha=-2.0)
    (1.0, 0.0, 1.0, 0.0)
    >>> [round(c, 12) for c in render(1.0, 0.03, -0.04)]   # full resistance: opposite the deflection
    [-0.03, 0.0, 0.04]
    >>> [round(c, 12) for c in render(0.25, 0.03, -0.04)]
    [-0.0075, 0.0, 0.01]
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.core.errors import ZenswarmError

MAPS = ("linear", "exp")


def _check(m: float, n_f: int, h: float) -> float:
    if not math.isfinite(m):
        raise ZenswarmError(f"manipulability M must be finite, got {m}")
    if m < 0:
        raise ZenswarmError(f"manipulability M must be >= 0 (a ratio of squared norms), got {m}")
    if int(n_f) != n_f or n_f < 1:
        raise ZenswarmError(f"followers N_f must be a positive integer, got {n_f}")
    if not (math.isfinite(h) and h > 0):
        raise ZenswarmError(f"maximum force H must be finite and > 0, got {h}")
    return min(float(m), float(n_f))  # M~ <= N_f for one leader; round-off above it is clipped


def linear_map(m: float, n_f: int, h: float = 1.0) -> float:
    """F_l (eq. 5): H at M~ = 0 down to 0 at M~ = N_f, linearly."""
    m = _check(m, n_f, h)
    return h * (1.0 - m / n_f)


def exp_map(m: float, n_f: int, alpha: float = 1.0, h: float = 1.0) -> float:
    """F_e (eq. 6), overflow-free: both exponentials are divided by the larger one.

    a > 0: e^{-aM} (1 - e^{-a(N-M)}) / (1 - e^{-aN});  a < 0: (e^{a(N-M)} - 1) / (e^{aN} - 1).
    """
    m = _check(m, n_f, h)
    if not math.isfinite(alpha):
        raise ZenswarmError(f"alpha must be finite, got {alpha}")
    if abs(alpha * n_f) < 1e-12:
        return h * (1.0 - m / n_f)  # the a -> 0 limit of eq. 6
    if alpha > 0:
        return h * math.exp(-alpha * m) * math.expm1(-alpha * (n_f - m)) / math.expm1(-alpha * n_f)
    return h * math.expm1(alpha * (n_f - m)) / math.expm1(alpha * n_f)


def force_magnitude(m: float, n_f: int, kind: str = "linear", alpha: float = 1.0, h: float = 1.0) -> float:
    """F(M~) by name: 'linear' (eq. 5) or 'exp' (eq. 6). An unknown name is an error echoing it."""
    if kind == "linear":
        return linear_map(m, n_f, h)
    if kind == "exp":
        return exp_map(m, n_f, alpha, h)
    raise ZenswarmError(f"unknown force map {kind!r}: choose one of {', '.join(MAPS)}")


def render(f: float, x: float, z: float, h: float = 1.0, limit: float | None = None) -> tuple[float, float, float]:
    """(F_x, F_y, F_z) on the device from F(M~) and its deflection (x, z), eqs. 7-10 with atan2.

    The scale F/H is clipped to [0, 1], so |F| <= mag = sqrt(x^2 + z^2); ``limit`` also caps |F|.
    """
    for name, value in (("F", f), ("device x", x), ("device z", z)):
        if not math.isfinite(value):
            raise ZenswarmError(f"{name} must be finite, got {value}")
    scale = min(max(f / h, 0.0), 1.0)
    mag = math.hypot(x, z)                                   # eq. 7
    theta = math.atan2(z, x)                                 # eq. 8, quadrant-correct
    fx = -np.sign(x) * scale * mag * abs(math.cos(theta))    # eq. 9
    fz = -np.sign(z) * scale * mag * abs(math.sin(theta))    # eq. 10
    norm = math.hypot(fx, fz)
    if limit is not None and norm > limit:
        fx, fz = fx * limit / norm, fz * limit / norm
    return (float(fx) + 0.0, 0.0, float(fz) + 0.0)


def render_report_literal(f: float, x: float, z: float) -> tuple[float, float, float]:
    """Eqs. 7-10 exactly as printed (theta = arctan(z/x), H = 1); for comparison in tests only."""
    mag = math.sqrt(z**2 + x**2)
    theta = math.atan(z / x)
    return (-np.sign(x) * f * mag * abs(math.cos(theta)), 0.0, -np.sign(z) * f * mag * abs(math.sin(theta)))


def device_velocity(x: float, z: float, gain: float = 1.0, vmax: float | None = None) -> np.ndarray:
    """Leader velocity from the device deflection: magnitude gain * mag along theta (eqs. 7-8)."""
    v = gain * np.array([x, z], dtype=float)
    speed = float(np.hypot(*v))
    if vmax is not None and speed > vmax:
        v *= vmax / speed
    return v


def resisted(deflection, force_xz) -> np.ndarray:
    """A virtual device has no motor: the user's deflection plus the rendered force is what moves
    the leader, (1 - F/H) times the deflection; |force| <= |deflection| keeps it from reversing."""
    return np.asarray(deflection, dtype=float) + np.asarray(force_xz, dtype=float)
