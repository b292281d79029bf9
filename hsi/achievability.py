r"""Can an operator achieve a target set S through a linear HSI structure? (report §2.2, eqs. 20-21)

Achieving S means limsup_{t->oo} d(x(t), S) = 0 (eq. 20), d the distance to the set (eq. 21).
For x' = A x + B v and an affine target S = {s0 + W a}:

1. Reach. Inputs move x only within the controllable subspace C = span[B, AB, ..., A^{n-1}B]
   (A-invariant, holds im B). Every other direction obeys the quotient dynamics with no input;
   when those modes are stable (always so for the shipped structures on a connected graph: the
   uncontrollable eigenvalues are among -eig(L_ff) < 0), x(t) converges to C whatever the
   operator does, so S can only be approached inside S ∩ C.
2. Hold. x must then stay near S: S ∩ C must contain a controlled-invariant affine set, one where
   some input keeps x' tangent to it. It is the largest such set, computed by the classical
   recursion V_{k+1} = S ∩ A^{-1}(V_k + im B) on the state augmented with a constant 1 (affine
   sets become subspaces). It may be a moving formation: a chain pulled at constant speed holds
   the shape whose follower offsets make every follower move at the leader's speed.
3. Steer. The minimum-energy input reaching the nearest reachable point x_T of that set at time T is
   v(t) = B^T e^{A^T (T-t)} W(T)^+ (x_T - e^{AT} x0), with the Gramian W(T) = ∫_0^T e^{At} B B^T
   e^{A^T t} dt (Van Loan's block exponential); after T a feedback keeps x in the set.
   ``simulate`` integrates both phases and reports d(x(T), S) and d(x(2T), S).

    >>> from zenswarm.hsi.structures import single_leader, star_graph
    >>> s = single_leader(star_graph(4), leader=0)              # the centre drives 3 leaves
    >>> controllable_basis(s.a, s.b).shape[1]                  # leaves are indistinguishable
    2
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import expm, null_space, orth

from zenswarm.core.errors import ZenswarmError

TOL = 1e-9


def _orth(m: np.ndarray, n: int) -> np.ndarray:
    return orth(m, rcond=TOL) if m.size and np.any(np.abs(m) > TOL) else np.zeros((n, 0))


def controllable_basis(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Orthonormal basis of C = im [B, AB, ..., A^{n-1} B] (Krylov, re-orthonormalised each step)."""
    n = a.shape[0]
    blocks, k = [], b
    for _ in range(n):
        k = _orth(k, n)
        blocks.append(k)
        k = a @ k
    return _orth(np.hstack(blocks), n)


def _intersect(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    n = u.shape[0]
    if u.shape[1] == 0 or v.shape[1] == 0:
        return np.zeros((n, 0))
    coeffs = null_space(np.hstack([u, -v]), rcond=TOL)
    return _orth(u @ coeffs[: u.shape[1]], n)


def _preimage(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """{z : A z in span(x)} = null((I - P_x) A)."""
    p = np.eye(a.shape[0]) - x @ x.T
    return _orth(null_space(p @ a, rcond=TOL), a.shape[0])


@dataclass(frozen=True)
class AffineSet:
    """{point + directions @ a}; directions orthonormal (n, m). ``empty`` stands for the empty set."""

    point: np.ndarray
    directions: np.ndarray
    empty: bool = False

    def distance(self, x) -> float:
        """d(x, S), eq. 21: the norm of x - point orthogonal to the directions."""
        r = np.asarray(x, dtype=float) - self.point
        return float(np.linalg.norm(r - self.directions @ (self.directions.T @ r)))


def affine(point, directions=None) -> AffineSet:
    point = np.asarray(point, dtype=float).reshape(-1)
    n = point.size
    d = np.zeros((n, 0)) if directions is None else _orth(np.asarray(directions, dtype=float).reshape(n, -1), n)
    return AffineSet(point, d)


def intersect_with_subspace(s: AffineSet, c: np.ndarray) -> AffineSet:
    """S ∩ span(c) (an affine set, possibly empty)."""
    n = s.point.size
    m = np.hstack([s.directions, -c])
    coeffs, *_ = np.linalg.lstsq(m, -s.point, rcond=None) if m.shape[1] else (np.zeros(0),)
    p = s.point + s.directions @ coeffs[: s.directions.shape[1]]
    if np.linalg.norm(p - c @ (c.T @ p)) > 1e-7 * max(1.0, np.linalg.norm(s.point)):
        return AffineSet(p, np.zeros((n, 0)), empty=True)
    return AffineSet(p, _intersect(s.directions, c) if c.shape[1] else np.zeros((n, 0)))


def max_controlled_invariant(a: np.ndarray, b: np.ndarray, s: AffineSet) -> AffineSet:
    """Largest affine subset V of S with: for every x in V some v makes A x + B v tangent to V."""
    n = a.shape[0]
    if s.empty:
        return s
    at = np.zeros((n + 1, n + 1))
    at[:n, :n] = a
    bt = np.vstack([b, np.zeros((1, b.shape[1]))])
    st = _orth(np.hstack([np.vstack([s.directions, np.zeros((1, s.directions.shape[1]))]),
                          np.append(s.point, 1.0)[:, None]]), n + 1)
    v = st
    for _ in range(n + 2):
        nxt = _intersect(st, _preimage(at, _orth(np.hstack([v, bt]), n + 1)))
        if nxt.shape[1] == v.shape[1]:
            break
        v = nxt
    last = v[n, :]
    if v.shape[1] == 0 or np.max(np.abs(last)) < 1e-9:
        return AffineSet(s.point, np.zeros((n, 0)), empty=True)
    c = last / float(last @ last)             # a combination with last coordinate 1
    point = v[:n, :] @ c
    dirs = v @ null_space(last[None, :], rcond=TOL) if v.shape[1] > 1 else np.zeros((n + 1, 0))
    return AffineSet(point, _orth(dirs[:n], n))


def gramian(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """W(T) = ∫_0^T e^{As} B B^T e^{A^T s} ds by Van Loan: expm([[-A, BB^T], [0, A^T]] T)."""
    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n], m[:n, n:], m[n:, n:] = -a, b @ b.T, a.T
    e = expm(m * t)
    w = e[n:, n:].T @ e[:n, n:]
    return (w + w.T) / 2


def uncontrollable_stable(a: np.ndarray, c: np.ndarray) -> bool:
    """Are all modes outside C asymptotically stable (eigenvalues of the quotient map < 0)?"""
    n = a.shape[0]
    if c.shape[1] == n:
        return True
    u = null_space(c.T, rcond=TOL) if c.shape[1] else np.eye(n)
    return bool(np.all(np.linalg.eigvals(u.T @ a @ u).real < -1e-9))


@dataclass(frozen=True)
class Plan:
    achievable: bool
    controllable_dim: int
    reason: str | None
    holdable: AffineSet          # the controlled-invariant part of S ∩ C (may be empty)
    stable_rest: bool


def _describe(w: np.ndarray, d: int) -> str:
    terms = [f"{c:+.2f} x{k // d}" + ("" if d == 1 else "xyz"[k % d]) for k, c in enumerate(w) if abs(c) > 1e-6]
    return " ".join(terms).lstrip("+")


def plan(a: np.ndarray, b: np.ndarray, s: AffineSet, d: int = 1) -> Plan:
    """Achievability of S (steps 1-2 above) with a one-line reason when it fails."""
    c = controllable_basis(a, b)
    k = c.shape[1]
    stable = uncontrollable_stable(a, c)
    sc = intersect_with_subspace(s, c)
    if sc.empty:
        # the direction outside C that the target needs and no input can produce
        coeffs, *_ = np.linalg.lstsq(np.hstack([s.directions, -c]), -s.point, rcond=None)
        r = s.point + np.hstack([s.directions, -c]) @ coeffs
        w = r / np.linalg.norm(r)
        why = "decays to 0" if stable else "evolves on its own"
        return Plan(False, k, f"the target is outside the controllable subspace (dim {k} of {a.shape[0]}): "
                    f"{_describe(w, d)} {why} whatever the input, but is {float(w @ s.point):.3g} on the target",
                    sc, stable)
    v = max_controlled_invariant(a, b, sc)
    if v.empty:
        return Plan(False, k, "the target can be reached but not held: from every configuration in it the "
                    "followers' law drifts the team out whatever the input", v, stable)
    if not stable:
        return Plan(True, k, "uncontrollable modes are not asymptotically stable: holds only if the initial "
                    "state has no component along them (see final_distance)", v, stable)
    return Plan(True, k, None, v, stable)


def steering_costate(a, b, x0, x_target, t_final) -> np.ndarray:
    """lambda(0) for the minimum-energy input v(t) = B^T lambda(t), lambda' = -A^T lambda, which takes
    x0 to x_target at t_final: lambda(t) = e^{A^T (T-t)} W(T)^+ (x_target - e^{AT} x0)."""
    w_pinv = np.linalg.pinv(gramian(a, b, t_final), rcond=1e-12)
    return expm(a.T * t_final) @ (w_pinv @ (x_target - expm(a * t_final) @ x0))


def nearest_reachable(a, c, x0, target: AffineSet, t_final) -> np.ndarray:
    """The point of e^{AT} x0 + C closest to ``target``."""
    free = expm(a * t_final) @ x0
    m = np.hstack([c, -target.directions])
    coeffs, *_ = np.linalg.lstsq(m, target.point - free, rcond=None)
    return free + c @ coeffs[: c.shape[1]]


def hold_feedback(a, b, v: AffineSet, gain: float = 1.0):
    """v(x) keeping x' tangent to V and pulling x back onto it (least squares when it cannot)."""
    n = a.shape[0]
    p = np.eye(n) - v.directions @ v.directions.T
    pb = np.linalg.pinv(p @ b, rcond=1e-10)
    return lambda x: pb @ (-gain * p @ (x - v.point) - p @ a @ x)


@dataclass(frozen=True)
class Simulation:
    final_distance: float        # d(x(T), S) after the steering input
    hold_distance: float         # d(x(2T), S) after holding for another T
    x_final: np.ndarray


def simulate(a, b, s: AffineSet, pl: Plan, x0, t_final: float) -> Simulation:
    """Steer for T (to the holdable set if any, else to S ∩ C or S), then hold for T; eq. 21 at both."""
    if not (np.isfinite(t_final) and t_final > 0):
        raise ZenswarmError(f"--time must be finite and > 0, got {t_final}")
    c = controllable_basis(a, b)
    goal = pl.holdable if not pl.holdable.empty else s
    x_t = nearest_reachable(a, c, x0, goal, t_final)
    n = a.shape[0]
    lam0 = steering_costate(a, b, x0, x_t, t_final)
    opts = dict(rtol=1e-12, atol=1e-13, method="DOP853")

    def steer(t, y):                      # state and costate together: no matrix exponential per step
        x, lam = y[:n], y[n:]
        return np.concatenate([a @ x + b @ (b.T @ lam), -a.T @ lam])

    first = solve_ivp(steer, (0.0, t_final), np.concatenate([x0, lam0]), **opts)
    x1 = first.y[:n, -1]
    hold = hold_feedback(a, b, goal) if not pl.holdable.empty else (lambda x: np.zeros(b.shape[1]))
    second = solve_ivp(lambda t, x: a @ x + b @ hold(x), (t_final, 2 * t_final), x1, **opts)
    return Simulation(s.distance(x1), s.distance(second.y[:, -1]), x1)
