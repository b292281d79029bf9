"""Evading a relay of pursuers (report section 3.2): frame-M dynamics, optimal and suboptimal evader.

Pursuers of speed u follow the relay rule: the one whose Voronoi cell holds the evader (speed v,
u > v > u/2) chases her by pure pursuit, the others stay put. By symmetry the active pursuer P can
be fixed and the guards G_k become a state constraint: the evader never enters their cells,

    S_k = 1/2 (|E - P|^2 - |E - G_k|^2) <= 0                                  (82)

In P's frame M (x axis along P's velocity, E = (chi, 0), G = (eta, zeta), theta = phi_E - phi_P):

    chi' = -u + v cos theta,  eta' = -u + v zeta sin(theta) / chi,  zeta' = -v eta sin(theta) / chi   (79)-(81)

* ``frame_m_rhs``: (79)-(81) (tested against the inertial dynamics);
* ``optimal_evasion``: direct collocation (Hermite-Simpson, scipy SLSQP) in inertial coordinates
  with any number of guards, maximising the time to capture |E - P| = capture_radius;
* ``suboptimal_heading``: the analytic strategy — along the line of sight (LoS) away from P; on a
  cell boundary, the unit velocity maximising the LoS component with S_k' <= 0, i.e.
  p cos theta + q sin theta <= 1 (p = v eta/(u chi), q = v zeta/(u chi)), which leaves the boundary
  exactly when v eta = u chi (84). With several guards the same rule is applied to every active
  constraint (the report's 3-pursuer generalisation). Callable per tick by an evader agent.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from zenswarm.core.errors import ZenswarmError

log = logging.getLogger(__name__)


def check_speeds(pursuer_speed: float, evader_speed: float) -> None:
    u, v = float(pursuer_speed), float(evader_speed)
    if not (u > v > u / 2):
        raise ZenswarmError(
            f"relay-evasion: needs pursuer speed u > evader speed v > u/2 (section 3.2), got u={u:g}, v={v:g}")


def frame_m_rhs(xi, theta, u: float, v: float) -> np.ndarray:
    """(79)-(81) for xi = (chi, eta, zeta)."""
    chi, eta, zeta = xi
    s = math.sin(theta)
    return np.array([-u + v * math.cos(theta), -u + v * zeta * s / chi, -v * eta * s / chi])


def to_frame_m(evader, active, guard) -> np.ndarray:
    """(chi, eta, zeta) of eq. 83 from inertial positions (P's velocity points at E: pure pursuit)."""
    E, P, G = (np.asarray(a, dtype=float) for a in (evader, active, guard))
    los = E - P
    chi = float(np.hypot(*los))
    c, s = los / chi
    d = G - P
    return np.array([chi, c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def constraint(evader, active, guards) -> np.ndarray:
    """S_k of eq. 82 for every guard (<= 0 inside the active pursuer's cell)."""
    E, P = np.asarray(evader, dtype=float), np.asarray(active, dtype=float)
    G = np.asarray(guards, dtype=float).reshape(-1, 2)
    return 0.5 * (np.sum((E - P) ** 2) - np.sum((E - G) ** 2, axis=1))


def suboptimal_heading(evader, active, guards, pursuer_speed: float, evader_speed: float,
                       tol: float = 1e-9) -> np.ndarray:
    """Unit velocity direction of the suboptimal evader (per tick), (2,).

    Maximise e . LoS subject to e . (G_k - P) <= u chi / v for every guard whose constraint is active
    (S_k >= -tol * chi^2), the condition S_k' <= 0 under P's pure pursuit."""
    E, P = np.asarray(evader, dtype=float), np.asarray(active, dtype=float)
    G = np.asarray(guards, dtype=float).reshape(-1, 2)
    u, v = float(pursuer_speed), float(evader_speed)
    los = E - P
    chi = float(np.hypot(*los))
    if chi == 0.0:
        return np.array([1.0, 0.0])
    d = los / chi
    S = constraint(E, P, G)
    act = [k for k in range(len(G)) if S[k] >= -tol * max(chi * chi, 1.0)]
    limit = u * chi / v
    rows = [(G[k] - P) for k in act]

    def feasible(e):
        return all(e @ r <= limit * (1 + 1e-12) + 1e-15 for r in rows)

    if feasible(d):
        return d
    candidates = []
    for r in rows:  # e on the unit circle with e . r = limit: the boundary directions
        n = float(np.hypot(*r))
        if n <= limit:
            continue
        base = r / n
        along = limit / n
        perp = math.sqrt(max(1.0 - along * along, 0.0))
        t = np.array([-base[1], base[0]])
        candidates += [along * base + perp * t, along * base - perp * t]
    ok = [e for e in candidates if feasible(e)]
    if ok:
        return max(ok, key=lambda e: float(e @ d))
    # cornered between two guards: the least-violating boundary direction
    if candidates:
        return min(candidates, key=lambda e: max(float(e @ r) - limit for r in rows))
    return d


@dataclass(frozen=True)
class EvasionRun:
    time_to_capture: float
    times: np.ndarray
    evader: np.ndarray  # (k, 2)
    pursuer: np.ndarray  # (k, 2)
    max_violation: float  # max over the run of S_k / chi^2 (0 when the constraint holds)
    collocation_time: float = math.nan  # t_f of the discretised optimum (optimal_evasion only)


def _pursuit(E, P, u):
    los = E - P
    return u * los / np.hypot(los[..., 0], los[..., 1])[..., None]


def simulate_suboptimal(evader, active, guards, pursuer_speed: float, evader_speed: float,
                        capture_radius: float = 0.05, dt: float = 1e-3, t_max: float = 60.0) -> EvasionRun:
    """The suboptimal evader against the active pursuer's pure pursuit (RK2 with the heading held)."""
    check_speeds(pursuer_speed, evader_speed)
    _check_radius(capture_radius)
    E, P = np.array(evader, dtype=float), np.array(active, dtype=float)
    G = np.asarray(guards, dtype=float).reshape(-1, 2)
    u, v = float(pursuer_speed), float(evader_speed)
    times, Es, Ps, t, worst = [0.0], [E.copy()], [P.copy()], 0.0, 0.0
    while t < t_max:
        chi = float(np.hypot(*(E - P)))
        if chi <= capture_radius:
            break
        e = suboptimal_heading(E, P, G, u, v)
        Pm = P + dt / 2 * _pursuit(E, P, u)
        Em = E + dt / 2 * v * e
        E_new, P_new = E + dt * v * e, P + dt * _pursuit(Em, Pm, u)
        chi_new = float(np.hypot(*(E_new - P_new)))
        if chi_new <= capture_radius:  # interpolate the crossing inside the step
            t += dt * (chi - capture_radius) / max(chi - chi_new, 1e-300)
            E, P = E_new, P_new
            break
        E, P, t = E_new, P_new, t + dt
        if len(G):
            worst = max(worst, float(constraint(E, P, G).max()) / chi_new**2)
        times.append(t)
        Es.append(E.copy())
        Ps.append(P.copy())
    return EvasionRun(t, np.array(times), np.array(Es), np.array(Ps), worst)


def _check_radius(r):
    if not (math.isfinite(r) and r > 0):
        raise ZenswarmError(f"relay-evasion: capture_radius must be > 0, got {r}")


@dataclass(frozen=True)
class CollocationSettings:
    nodes: int = 30  # Hermite-Simpson intervals (40 moves t_c by 3e-5 on the figure-20 case, ~10x slower)
    maxiter: int = 400
    ftol: float = 1e-10


def optimal_evasion(evader, active, guards, pursuer_speed: float, evader_speed: float,
                    capture_radius: float = 0.05, settings: CollocationSettings = CollocationSettings(),
                    guess: EvasionRun | None = None, progress=None) -> EvasionRun:
    """Maximise the time to capture by direct collocation (Hermite-Simpson, SLSQP).

    Variables: t_f, states (E, P) at N + 1 nodes, evader headings at nodes and midpoints.
    The initial guess is the suboptimal run, so the optimiser starts feasible and (being a local
    method) returns a strategy at least as good; the result is re-integrated with the
    interpolated heading to report a time that does not rely on the discretisation.
    ``progress(SLSQP iterations done)`` is called after each iteration, if given."""
    from scipy.optimize import minimize

    check_speeds(pursuer_speed, evader_speed)
    _check_radius(capture_radius)
    E0, P0 = np.asarray(evader, dtype=float), np.asarray(active, dtype=float)
    G = np.asarray(guards, dtype=float).reshape(-1, 2)
    u, v, N = float(pursuer_speed), float(evader_speed), settings.nodes
    if guess is None:
        guess = simulate_suboptimal(E0, P0, G, u, v, capture_radius)
    T0 = guess.time_to_capture
    tn = np.linspace(0, T0, N + 1)
    tm = 0.5 * (tn[:-1] + tn[1:])
    Eg = np.stack([np.interp(tn, guess.times, guess.evader[:, k]) for k in range(2)], axis=1)
    Pg = np.stack([np.interp(tn, guess.times, guess.pursuer[:, k]) for k in range(2)], axis=1)
    vel = np.gradient(guess.evader, guess.times, axis=0) if len(guess.times) > 2 else np.tile(E0 - P0, (2, 1))
    psi = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    psin, psim = np.interp(tn, guess.times, psi), np.interp(tm, guess.times, psi)
    z0 = np.concatenate([[T0], np.c_[Eg, Pg].ravel(), psin, psim])

    def unpack(z):
        T = z[0]
        X = z[1:1 + 4 * (N + 1)].reshape(N + 1, 4)
        return T, X, z[1 + 4 * (N + 1):1 + 5 * (N + 1)], z[1 + 5 * (N + 1):]

    def f(X, psi):
        E, P = X[:, :2], X[:, 2:]
        return np.c_[v * np.cos(psi), v * np.sin(psi), _pursuit(E, P, u)]

    def defects(z):
        T, X, pn, pm = unpack(z)
        h = T / N
        fn = f(X, pn)
        Xm = 0.5 * (X[:-1] + X[1:]) + h / 8 * (fn[:-1] - fn[1:])
        fm = f(Xm, pm)
        d = X[1:] - X[:-1] - h / 6 * (fn[:-1] + 4 * fm + fn[1:])
        chiT = np.hypot(*(X[-1, :2] - X[-1, 2:]))
        return np.concatenate([d.ravel(), X[0] - np.r_[E0, P0], [chiT - capture_radius]])

    def path(z):  # at the nodes and at the Hermite-Simpson midpoints
        T, X, pn, _ = unpack(z)
        fn = f(X, pn)
        Xm = 0.5 * (X[:-1] + X[1:]) + T / N / 8 * (fn[:-1] - fn[1:])
        X = np.vstack([X, Xm])
        E, P = X[:, :2], X[:, 2:]
        if not len(G):
            return np.hypot(*(E - P).T) - capture_radius + 1.0  # nothing but chi > 0
        S = 0.5 * (np.sum((E - P) ** 2, axis=1)[:, None] - np.sum((E[:, None, :] - G[None]) ** 2, axis=2))
        return np.concatenate([-S.ravel(), np.hypot(*(E - P).T) - 0.5 * capture_radius])

    n_g = max(len(G), 1)
    # lowest node each output depends on (it may also depend on the next node, its interval's
    # midpoint heading and t_f): used for the grouped finite-difference Jacobians below
    lo_def = np.r_[np.repeat(np.arange(N), 4), np.zeros(4, int), [N]]
    if len(G):
        lo_path = np.r_[np.repeat(np.arange(N + 1), n_g), np.repeat(np.arange(N), n_g), np.arange(N + 1), np.arange(N)]
    else:
        lo_path = np.r_[np.arange(N + 1), np.arange(N)]

    def jac(F, lo):
        return lambda z: _grouped_jacobian(F, z, lo, N)

    iterations = 0

    def step_done(_z):
        nonlocal iterations
        iterations += 1
        progress(iterations)

    with _single_blas_thread():  # a few-hundred-variable dense QP: threads only spin (8x slower under load)
        res = minimize(lambda z: -z[0], z0, jac=lambda z: np.r_[-1.0, np.zeros(len(z) - 1)], method="SLSQP",
                       constraints=[{"type": "eq", "fun": defects, "jac": jac(defects, lo_def)},
                                    {"type": "ineq", "fun": path, "jac": jac(path, lo_path)}],
                       options={"maxiter": settings.maxiter, "ftol": settings.ftol},
                       callback=step_done if progress is not None else None)
    log.debug("collocation: %s after %d iterations", res.message, res.nit)
    T, X, pn, pm = unpack(res.x)
    if not (np.abs(defects(res.x)).max() < 1e-6 and path(res.x).min() > -1e-6) or T < T0 - 1e-9:
        T, X, pn, pm = unpack(z0)  # the optimiser failed to improve: keep the feasible guess
    times = np.linspace(0, T, N + 1)
    return _replay(E0, P0, G, u, v, capture_radius, times, pn, pm, T, X)


def _single_blas_thread():
    """Limit BLAS to one thread inside the solve (restored on exit); a no-op without threadpoolctl."""
    try:
        from threadpoolctl import threadpool_limits
    except ModuleNotFoundError:
        import contextlib

        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")


def _grouped_jacobian(F, z, lo, N: int, h: float = 1e-7) -> np.ndarray:
    """Finite-difference Jacobian of a collocation function in 18 evaluations instead of len(z).

    Output i depends only on nodes lo[i] and lo[i] + 1, on the midpoint heading of interval lo[i]
    and on t_f, so perturbing every third node at once (per state component) leaves each output
    seeing at most one perturbed node (column grouping by a distance-2 colouring)."""
    F0 = F(z)
    J = np.zeros((len(F0), len(z)))
    rows = np.arange(len(F0))
    zt = z.copy()
    zt[0] += h
    J[:, 0] = (F(zt) - F0) / h
    state = lambda k, c: 1 + 4 * k + c  # noqa: E731
    heading_n = lambda k: 1 + 4 * (N + 1) + k  # noqa: E731
    for r in range(3):
        nodes = np.arange(r, N + 1, 3)
        owner = np.where(lo % 3 == r, lo, lo + 1)  # the perturbed node each output can see
        seen = (owner % 3 == r) & (owner <= N)
        for col in [lambda k, c=c: state(k, c) for c in range(4)] + [heading_n]:
            zt = z.copy()
            zt[col(nodes)] += h
            dF = (F(zt) - F0) / h
            J[rows[seen], col(owner[seen])] = dF[seen]
    zt = z.copy()
    zt[1 + 5 * (N + 1):] += h
    dF = (F(zt) - F0) / h
    inner = lo < N
    J[rows[inner], 1 + 5 * (N + 1) + lo[inner]] = dF[inner]
    return J


def _replay(E0, P0, G, u, v, capture_radius, tn, pn, pm, T, X) -> EvasionRun:
    """Integrate the collocated heading (quadratic through node/midpoint/node) with a fine RK4."""
    from scipy.integrate import solve_ivp

    tt = np.empty(2 * len(pm) + 1)
    tt[0::2], tt[1::2] = tn, 0.5 * (tn[:-1] + tn[1:])
    pp = np.empty_like(tt)
    pp[0::2], pp[1::2] = pn, pm
    heading = lambda t: np.interp(t, tt, pp)  # noqa: E731

    def rhs(t, z):
        E, P = z[:2], z[2:]
        a = heading(t)
        return np.r_[v * math.cos(a), v * math.sin(a), _pursuit(E, P, u)]

    def hit(t, z):
        return np.hypot(z[0] - z[2], z[1] - z[3]) - capture_radius

    hit.terminal = True
    sol = solve_ivp(rhs, (0, 2 * T + 1), np.r_[E0, P0], events=hit, rtol=1e-10, atol=1e-12, max_step=T / 400,
                    dense_output=True)
    t_cap = float(sol.t_events[0][0]) if sol.t_events[0].size else math.inf
    ts = np.linspace(0, min(t_cap, sol.t[-1]), 400)
    Z = sol.sol(ts).T
    worst = 0.0
    if len(G):
        chi2 = np.sum((Z[:, :2] - Z[:, 2:]) ** 2, axis=1)
        S = 0.5 * (chi2[:, None] - np.sum((Z[:, None, :2] - G[None]) ** 2, axis=2))
        worst = float(max(S.max(axis=1) / chi2))
    return EvasionRun(t_cap, ts, Z[:, :2], Z[:, 2:], max(worst, 0.0), float(T))
