"""Zermelo navigation: the time-optimal heading of a vehicle of airspeed v in a wind w(x, t).

Dynamics (eq. 54-55, 115): x' = v (cos phi, sin phi) + w(x, t).

* Spatially uniform wind w(t) (eq. 118-120): the optimal heading is constant, and the vehicle
  reaches the point X at the first T > 0 with  v T = |X - x0 - W(t0, t0 + T)|,
  W = integral of w.  With a target moving at a known constant velocity v_T, X becomes
  X0 + v_T T.  For constant w this is a quadratic with the closed form of ``_first_root_constant``;
  for w(t) the root is bracketed and polished (no fixed initial guess).
* General w(x, t) (affine, vortex): Zermelo's navigation formula (eq. 56) and shooting on the
  initial heading live in ``games/zermelo_shoot.py``.
* ``pursuit_command`` / ``time_to_reach`` are the live law the UAV agents call every tick
  (the contract in /work/coord/CONTRACTS.md); ``pure_pursuit_command`` is the baseline.

    >>> from zenswarm.core.wind import UniformWind
    >>> round(time_to_reach([0, 0], [3, 0], UniformWind((0.5, 0.0)), 0.0, 1.0), 6)
    2.0
    >>> pursuit_command([0, 0], [0, 1], UniformWind((0.6, 0.0)), 0.0, 1.0).round(6).tolist()
    [-0.6, 0.8]
"""

from __future__ import annotations

import math

import numpy as np

from zenswarm.core.errors import ZenswarmError

_GL_X, _GL_W = np.polynomial.legendre.leggauss(8)
_PANEL = 1.0  # seconds per Gauss-Legendre panel: exact to ~1e-13 for the report's winds


def _vec(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or not np.all(np.isfinite(arr)):
        raise ZenswarmError(f"{name}: expected two finite numbers, got {value!r}")
    return arr


def _check_airspeed(airspeed: float) -> float:
    airspeed = float(airspeed)
    if not (math.isfinite(airspeed) and airspeed > 0):
        raise ZenswarmError(f"airspeed must be a positive number, got {airspeed!r}")
    return airspeed


def _require_uniform(wind) -> None:
    if not getattr(wind, "is_uniform", False):
        raise ZenswarmError(f"{type(wind).__name__} is not spatially uniform: use zermelo_shoot for w(x, t)")


def displacement(wind, t0: float, T) -> np.ndarray:
    """W(t0, t0 + T) = integral of a uniform w over [t0, t0 + T], vectorised over T: shape T.shape + (2,).

    Constant wind is exact; w(t) uses composite 8-point Gauss-Legendre with panels of at most
    1 s (the same panel count for every T of one call), fast enough for a 50 Hz law.
    """
    T = np.asarray(T, dtype=float)
    if wind.is_constant:
        return T[..., None] * wind.at(t0)
    flat = T.reshape(-1)
    panels = max(1, int(math.ceil(float(np.max(np.abs(flat), initial=0.0)) / _PANEL)))
    s = ((np.arange(panels)[:, None] + (_GL_X[None, :] + 1) / 2) / panels).reshape(-1)  # in (0, 1)
    weights = np.tile(_GL_W / 2, panels) / panels
    times = t0 + flat[:, None] * s[None, :]
    values = wind.at_many(times.reshape(-1)).reshape(len(flat), len(s), 2)
    out = flat[:, None] * np.einsum("k,mkd->md", weights, values)
    return out.reshape(T.shape + (2,))


def _first_root_constant(d0: np.ndarray, r: np.ndarray, v: float) -> float:
    """First T >= 0 with |d0 + r T| = v T (r = target velocity - wind).

    (v^2 - |r|^2) T^2 - 2 (d0.r) T - |d0|^2 = 0; the smallest non-negative root is
    T = |d0|^2 / (sqrt(D) - d0.r), D = (d0.r)^2 + (v^2 - |r|^2)|d0|^2, valid for every sign of
    v^2 - |r|^2 (the stable form of the quadratic formula); no root means the target escapes.
    """
    dd = float(d0 @ d0)
    if dd == 0.0:
        return 0.0
    b = float(d0 @ r)
    disc = b * b + (v * v - float(r @ r)) * dd
    if disc < 0:
        return math.inf
    den = math.sqrt(disc) - b
    return dd / den if den > 0 else math.inf


def _wind_bound_error(speed: float, airspeed: float, t: float) -> ZenswarmError:
    return ZenswarmError(
        f"wind speed {speed:.4g} at t={t:.4g} is not below the airspeed {airspeed:.4g}: the Zermelo law "
        "needs |w(t)| < airspeed (eq. 116) to reach a point")


def time_to_reach(own, target, wind, t0: float, airspeed: float, target_velocity=None,
                  horizon: float = 1.0e3) -> float:
    """Minimum time for a vehicle at ``own`` (time ``t0``) to reach ``target`` in a uniform wind.

    With ``target_velocity`` the target moves as target + v_T (t - t0) and the result is the
    interception time (``math.inf`` if the target can never be reached within ``horizon``).
    Without it the target is a fixed point (eq. 118) and |w| < airspeed is required.
    """
    _require_uniform(wind)
    own, target = _vec(own, "own position"), _vec(target, "target position")
    v = _check_airspeed(airspeed)
    vt = np.zeros(2) if target_velocity is None else _vec(target_velocity, "target velocity")
    d0 = target - own
    if wind.is_constant:
        w = wind.at(t0)
        if target_velocity is None and float(np.hypot(*w)) >= v:
            raise _wind_bound_error(float(np.hypot(*w)), v, t0)
        return _first_root_constant(d0, vt - w, v)
    if float(d0 @ d0) == 0.0:
        return 0.0

    def f(T):
        return v * T - np.linalg.norm(d0 + np.multiply.outer(T, vt) - displacement(wind, t0, T), axis=-1)

    def g(T):  # f and f' = v - e.(v_T - w(t0 + T)), e = d/|d|, from one quadrature
        d = d0 + vt * T - displacement(wind, t0, T)
        n = float(np.hypot(*d))
        return v * T - n, v - (float(d @ (vt - wind.at(t0 + T))) / n if n > 0 else 0.0)

    guess = _first_root_constant(d0, vt - wind.at(t0), v)  # frozen-wind estimate
    if target_velocity is None:  # f is increasing while |w| < v: bracket by doubling
        lo, hi = 0.0, max(float(np.linalg.norm(d0)) / v, 1.25 * guess if math.isfinite(guess) else 0.0)
        while True:
            speeds = np.linalg.norm(wind.at_many(np.linspace(t0 + lo, t0 + hi, 17)), axis=-1)
            if speeds.max() >= v:
                k = int(np.argmax(speeds))
                raise _wind_bound_error(float(speeds[k]), v, t0 + lo + (hi - lo) * k / 16)
            if f(hi) >= 0:
                break
            lo, hi = hi, 2 * hi
            if hi > horizon:
                return math.inf
        return _newton_in_bracket(g, lo, hi, guess)
    # moving target: f need not be monotone, so scan for the first sign change on windows
    # [0, T1], [T1, 2 T1], ... (T1 from the frozen-wind estimate), 17 samples each
    a = 0.0
    b = min(horizon, 1.5 * guess if math.isfinite(guess) and guess > 0 else float(np.linalg.norm(d0)) / v)
    while a < horizon:
        seg = np.linspace(a, b, 17)
        hit = np.nonzero(f(seg) >= 0)[0]
        if len(hit):
            k = int(hit[0])
            return _newton_in_bracket(g, float(seg[k - 1]), float(seg[k]), guess) if k > 0 else float(seg[0])
        a, b = b, min(horizon, 2 * b)
    return math.inf


def _newton_in_bracket(g, lo: float, hi: float, guess: float, tol: float = 1e-12) -> float:
    """Root of f on [lo, hi] (f(lo) < 0 <= f(hi)), g(x) = (f(x), f'(x)): Newton steps kept inside
    the shrinking bracket, bisection whenever a step leaves it, so it cannot diverge whatever the
    wind; from a good guess it takes 3-4 quadratures."""
    x = guess if lo < guess < hi else 0.5 * (lo + hi)
    for _ in range(200):
        fx, slope = g(x)
        if fx == 0.0:
            return x
        if abs(fx) < 1e-11 * max(1.0, abs(x)) and slope > 0:
            return x - fx / slope  # quadratic convergence: this step is exact to rounding
        if fx < 0:
            lo = x
        else:
            hi = x
        x_new = x - fx / slope if slope > 0 else 0.5 * (lo + hi)
        if not (lo < x_new < hi):
            x_new = 0.5 * (lo + hi)
        if abs(x_new - x) < tol * max(1.0, abs(x)) or hi - lo < tol * max(1.0, hi):
            return x_new
        x = x_new
    return x


def aim_point(own, target, wind, t0: float, airspeed: float, target_velocity=None) -> tuple[float, np.ndarray]:
    """(T, d) with d = X(T) - own - W(t0, t0 + T): the constant heading is d/|d| (eq. 120)."""
    own, target = _vec(own, "own position"), _vec(target, "target position")
    T = time_to_reach(own, target, wind, t0, airspeed, target_velocity)
    if not math.isfinite(T):  # target outruns us: fall back to the stroboscopic law (eq. 118-120)
        target_velocity = None
        T = time_to_reach(own, target, wind, t0, airspeed)
    vt = np.zeros(2) if target_velocity is None else np.asarray(target_velocity, dtype=float)
    return T, target + vt * T - own - displacement(wind, t0, T)


METHODS = ("exact", "frozen")


def pursuit_command(own, target, wind, t: float, airspeed: float, target_velocity=None,
                    method: str = "exact") -> np.ndarray:
    """Air-velocity command (heading * airspeed), (2,), of the Zermelo law (eq. 119-120).

    Uniform wind: the closed form / bracketed root (well under 1 ms). Non-uniform wind:
    ``method="exact"`` takes the initial heading of the time-optimal path found by ``zermelo_shoot``
    (seconds: offline use; moving targets are aimed at their predicted position by a short
    fixed-point iteration on the arrival time); ``method="frozen"`` treats the wind at ``own`` and
    time t as uniform and constant (closed form, tens of microseconds: the live approximation,
    re-planned every tick). At the target the command is zero.
    """
    if method not in METHODS:
        raise ZenswarmError(f"pursuit_command: unknown method {method!r} (expected one of: {', '.join(METHODS)})")
    v = _check_airspeed(airspeed)
    if not getattr(wind, "is_uniform", False) and method == "frozen":
        from zenswarm.core.wind import UniformWind

        w = wind.velocity(_vec(own, "own position"), t)
        wind, t = UniformWind((float(w[0]), float(w[1]))), 0.0
    if getattr(wind, "is_uniform", False):
        _, d = aim_point(own, target, wind, t, v, target_velocity)
        n = float(np.hypot(*d))
        return np.zeros(2) if n == 0.0 else v * d / n
    from zenswarm.games.zermelo_shoot import zermelo_shoot

    own, target = _vec(own, "own position"), _vec(target, "target position")
    vt = np.zeros(2) if target_velocity is None else _vec(target_velocity, "target velocity")
    goal, path = target, None
    for _ in range(1 if target_velocity is None else 4):
        path = zermelo_shoot(own, goal, wind, t, v)
        goal = target + vt * path.time
    if path.time == 0.0:
        return np.zeros(2)
    return v * np.array([math.cos(path.heading0), math.sin(path.heading0)])


def pure_pursuit_command(own, target, airspeed: float) -> np.ndarray:
    """Baseline: point the air velocity at the target's current position, ignoring the wind."""
    own, target = _vec(own, "own position"), _vec(target, "target position")
    v = _check_airspeed(airspeed)
    d = target - own
    n = float(np.hypot(*d))
    return np.zeros(2) if n == 0.0 else v * d / n


# ---------------------------------------------------------------------------- many vehicles at once
def _first_roots_constant(d0: np.ndarray, r: np.ndarray, v: float) -> np.ndarray:
    """``_first_root_constant`` row by row: d0 (K, 2), r (2,) or (K, 2) -> (K,) first T >= 0."""
    r = np.broadcast_to(r, d0.shape)
    dd = np.einsum("kd,kd->k", d0, d0)
    b = np.einsum("kd,kd->k", d0, r)
    disc = b * b + (v * v - np.einsum("kd,kd->k", r, r)) * dd
    with np.errstate(invalid="ignore", divide="ignore"):
        den = np.sqrt(np.maximum(disc, 0.0)) - b
        out = np.where((disc >= 0) & (den > 0), dd / den, math.inf)
    return np.where(dd == 0.0, 0.0, out)


def times_to_reach(own, target, wind, t0: float, airspeed: float, horizon: float = 1.0e3) -> np.ndarray:
    """``time_to_reach`` for K vehicles at once (a host's pursuers): the first T > 0 with

        v T = |X - x_k - W(t0, t0 + T)|,   W(t0, t0 + T) = integral of w over [t0, t0 + T]   (eq. 118)

    for each row x_k of ``own`` (K, 2), the fixed point ``target`` X ((2,) or (K, 2)) and the
    start time ``t0`` (a number or (K,): each vehicle's own clock) in a spatially uniform wind. Constant w: the closed form of ``_first_root_constant`` on all rows.
    w(t): per row the same bracket (doubling from max(|d0| / v, 1.25 T_frozen), the wind's speed
    sampled at 17 points of each bracket) and the same safeguarded Newton as the scalar law, run
    on all open rows together. Pure and never raises for a row: where the scalar law raises (the
    wind reaches the airspeed, eq. 116) or the bracket passes ``horizon``, the row is ``inf``.

        >>> from zenswarm.core.wind import UniformWind
        >>> times_to_reach([[0, 0], [6, 0]], [3, 0], UniformWind((0.5, 0.0)), 0.0, 1.0).round(6).tolist()
        [2.0, 6.0]
    """
    _require_uniform(wind)
    own = np.asarray(own, dtype=float).reshape(-1, 2)
    v = _check_airspeed(airspeed)
    d0 = np.broadcast_to(np.asarray(target, dtype=float), own.shape) - own
    t0 = np.broadcast_to(np.asarray(t0, dtype=float), (len(own),))
    if wind.is_constant:
        w = wind.at(0.0)
        if float(np.hypot(*w)) >= v:
            return np.full(len(own), math.inf)
        return _first_roots_constant(d0, -w, v)
    T = np.zeros(len(own))
    norm0 = np.hypot(d0[:, 0], d0[:, 1])
    guess = _first_roots_constant(d0, -wind.at_many(t0), v)
    lo = np.zeros(len(own))
    hi = np.maximum(norm0 / v, np.where(np.isfinite(guess), 1.25 * guess, 0.0))
    open_ = np.nonzero(norm0 > 0)[0]
    bracketed = []
    while len(open_):  # f is increasing while |w| < v: bracket by doubling, rows in step
        a, b = lo[open_], hi[open_]
        when = t0[open_, None] + a[:, None] + (b - a)[:, None] * (np.arange(17) / 16)[None, :]
        speed = np.linalg.norm(wind.at_many(when.reshape(-1)), axis=-1).reshape(when.shape).max(axis=1)
        too_fast = speed >= v
        reached = ~too_fast & (_miss(d0[open_], wind, t0[open_], b, v)[0] >= 0)
        T[open_[too_fast]] = math.inf
        bracketed.append(open_[reached])
        on = ~too_fast & ~reached
        lo[open_[on]], hi[open_[on]] = b[on], 2 * b[on]
        past = on & (2 * b > horizon)
        T[open_[past]] = math.inf
        open_ = open_[on & ~past]
    rows = np.concatenate(bracketed) if bracketed else np.zeros(0, dtype=int)
    if len(rows):
        T[rows] = _newton_in_brackets(d0[rows], wind, t0[rows], v, lo[rows], hi[rows], guess[rows])
    return T


def displacements(wind, t0, T) -> np.ndarray:
    """W(t0_k, t0_k + T_k) per row, (K, 2), for T_k >= 0: ``displacement`` with each row's own start.

    All rows share one antiderivative A(t) = integral of w from t_ref = min t0_k: exact sums of
    8-point Gauss-Legendre over whole 1 s panels from t_ref, plus one 8-point rule over the last
    partial panel, so W = A(t0_k + T_k) - A(t0_k) costs 16 wind values a row however long T is
    (the same rule and accuracy as ``displacement``, ~1e-13 for the report's winds).
    """
    T = np.asarray(T, dtype=float).reshape(-1)
    t0 = np.broadcast_to(np.asarray(t0, dtype=float), T.shape)
    if wind.is_constant or not len(T):
        return T[:, None] * wind.at(0.0)
    ref = float(t0.min())
    ends = np.concatenate([t0, t0 + T]) - ref
    panels = int(math.ceil(float(ends.max()))) + 1
    nodes = (np.arange(panels)[:, None] + (_GL_X[None, :] + 1) / 2).reshape(-1)
    whole = np.einsum("k,pkd->pd", _GL_W / 2, wind.at_many(ref + nodes).reshape(panels, len(_GL_X), 2))
    cumulative = np.concatenate([np.zeros((1, 2)), np.cumsum(whole, axis=0)])  # A at ref + j
    j = np.minimum(np.floor(ends), panels - 1)
    part = ends - j
    inside = ref + j[:, None] + part[:, None] * (_GL_X[None, :] + 1) / 2
    values = wind.at_many(inside.reshape(-1)).reshape(len(ends), len(_GL_X), 2)
    A = cumulative[j.astype(int)] + part[:, None] * np.einsum("k,mkd->md", _GL_W / 2, values)
    return A[len(T):] - A[:len(T)]


def _miss(d0: np.ndarray, wind, t0: np.ndarray, T: np.ndarray, v: float) -> tuple[np.ndarray, np.ndarray]:
    """f(T) = v T - |d0 - W(t0, t0 + T)| and its slope v + e.w(t0 + T), e = d / |d|, per row."""
    d = d0 - displacements(wind, t0, T)
    n = np.hypot(d[:, 0], d[:, 1])
    w_end = wind.at_many(t0 + T)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope = np.where(n > 0, v + np.einsum("kd,kd->k", d, w_end) / n, v)
    return v * T - n, slope


def _newton_in_brackets(d0, wind, t0: np.ndarray, v: float, lo, hi, guess, tol: float = 1e-12) -> np.ndarray:
    """``_newton_in_bracket`` on every row at once: the same steps, each row stopping on its own."""
    lo, hi = lo.copy(), hi.copy()
    x = np.where((lo < guess) & (guess < hi), guess, 0.5 * (lo + hi))
    out = np.full(len(x), np.nan)
    live = np.arange(len(x))
    for _ in range(200):
        if not len(live):
            break
        xs = x[live]
        fx, slope = _miss(d0[live], wind, t0[live], xs, v)
        exact = fx == 0.0
        polish = ~exact & (np.abs(fx) < 1e-11 * np.maximum(1.0, np.abs(xs))) & (slope > 0)
        out[live[exact]] = xs[exact]
        with np.errstate(invalid="ignore", divide="ignore"):
            step = xs - fx / slope
        out[live[polish]] = step[polish]
        go = ~exact & ~polish
        below = go & (fx < 0)
        lo[live[below]] = xs[below]
        hi[live[go & ~below]] = xs[go & ~below]
        a, b = lo[live], hi[live]
        new = np.where(slope > 0, step, 0.5 * (a + b))
        new = np.where((a < new) & (new < b), new, 0.5 * (a + b))
        done = go & ((np.abs(new - xs) < tol * np.maximum(1.0, np.abs(xs))) | (b - a < tol * np.maximum(1.0, b)))
        out[live[done]] = new[done]
        x[live] = new
        live = live[go & ~done]
    out[live] = x[live]
    return out


def pursuit_commands(own, target, wind, t, airspeed: float) -> tuple[np.ndarray, np.ndarray]:
    """(T (K,), air-velocity commands (K, 2)) of the Zermelo law (eq. 119-120) for K vehicles and
    a fixed point in a uniform wind: heading d / |d|, d = X - x_k - W(t, t + T_k), as
    ``pursuit_command`` gives row by row (``t`` a number or (K,)). A row that cannot reach (T = inf) or is at the target
    gets a zero command (the scalar law raises or returns zero there)."""
    own = np.asarray(own, dtype=float).reshape(-1, 2)
    T = times_to_reach(own, target, wind, t, airspeed)
    reach = np.isfinite(T)
    d = np.zeros_like(own)
    if reach.any():
        t = np.broadcast_to(np.asarray(t, dtype=float), T.shape)
        X = np.broadcast_to(np.asarray(target, dtype=float), own.shape)
        d[reach] = X[reach] - own[reach] - displacements(wind, t[reach], T[reach])
    n = np.hypot(d[:, 0], d[:, 1])
    with np.errstate(invalid="ignore", divide="ignore"):
        u = np.where((n > 0)[:, None], float(airspeed) * d / n[:, None], 0.0)
    return T, u
