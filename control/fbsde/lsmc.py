"""Least-squares Monte Carlo for the decoupled FBSDE (eqs. 182-192).

Forward: M Euler-Maruyama paths of the *uncontrolled* process ``dX = f dt + Sigma dW`` (eq. 169).
Backward, from ``Y_N = g(X_N)``, ``V_x,N = g_x(X_N)`` (eq. 185), for i = N-1 .. 0:

    alpha_i = argmin || Phi(X_i) alpha - (Y_{i+1} + dt h(t_{i+1}, X_{i+1}, Z_{i+1})) ||^2    (eq. 191)
    Y_i = Phi(X_i) alpha_i,   V_x,i = grad Phi(X_i) alpha_i,   Z_i = Sigma' V_x,i          (eq. 190)

The normal equations of eq. 192 square the condition number of ``Phi``; here each column is scaled
to unit norm and the problem solved by ``numpy.linalg.lstsq`` (SVD; ``solver="normal"`` uses
eq. 192 by Cholesky when that is safe, see ``_regress``), which also returns the
minimum-norm answer when the paths do not yet spread (all paths start at ``x0``, so at ``t = 0``
only ``V(0, x0)`` is identified, not every coefficient). ``x0_spread > 0`` starts the paths from
``x0 + x0_spread N(0, 1)`` instead; the Markov property (eq. 171) makes the same ``alpha_i`` valid,
and the coefficients near ``t = 0`` become identifiable.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from zenswarm.control.fbsde.game import StochasticGame
from zenswarm.control.fbsde.sde import euler_maruyama
from zenswarm.core.errors import ZenswarmError

SOLVERS = ("lstsq", "normal")


@dataclass(frozen=True)
class LSMCSettings:
    horizon: float = 1.0
    dt: float = 0.004
    paths: int = 2000
    seed: int = 0
    x0_spread: float = 0.0
    solver: str = "lstsq"  # "lstsq" (SVD, min-norm) or "normal" (eq. 192, Cholesky, lstsq fallback)

    def __post_init__(self):
        for name in ("horizon", "dt"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ZenswarmError(f"{name} must be finite and > 0, got {value}")
        if self.dt > self.horizon:
            raise ZenswarmError(f"dt ({self.dt}) must not exceed the horizon ({self.horizon})")
        if self.paths < 2:
            raise ZenswarmError(f"paths must be >= 2, got {self.paths}")
        if not (np.isfinite(self.x0_spread) and self.x0_spread >= 0):
            raise ZenswarmError(f"x0_spread must be >= 0, got {self.x0_spread}")
        if self.solver not in SOLVERS:
            raise ZenswarmError(f"unknown regression solver {self.solver!r}; choose one of {', '.join(SOLVERS)}")

    @property
    def steps(self) -> int:
        return max(1, int(round(self.horizon / self.dt)))


@dataclass(frozen=True)
class LSMCResult:
    ts: np.ndarray  # (N+1,)
    alphas: np.ndarray  # (N+1, k) value coefficients; V(t_i, x) ~ Phi(x) alpha_i
    X: np.ndarray  # (N+1, M, n) uncontrolled forward paths
    dW: np.ndarray  # (N, M, p)
    basis: object
    game: StochasticGame
    x0: np.ndarray

    def value(self, i: int, x: np.ndarray) -> np.ndarray:
        return self.basis.values(np.atleast_2d(x)) @ self.alphas[i]

    def value_gradient(self, i: int, x: np.ndarray) -> np.ndarray:
        return np.einsum("mkn,k->mn", self.basis.gradients(np.atleast_2d(x)), self.alphas[i])

    @property
    def value_at_x0(self) -> float:
        return float(self.value(0, self.x0)[0])

    def feedback(self, i: int, x: np.ndarray):
        """u*(t_i, x), v*(t_i, x) from the regressed value (eqs. 166-167)."""
        return self.game.controls(self.ts[i], np.atleast_2d(x), self.value_gradient(i, x))

    def uncontrolled_paths(self) -> np.ndarray:
        """The same noise without controls (equals ``X`` unless the pass was importance-sampled)."""
        X, _ = euler_maruyama(self.game.f, self.game.Sigma, self.X[0], self.ts, None, dW=self.dW)
        return X

    def controlled_paths(self) -> np.ndarray:
        """Replay the same noise with both players' feedback laws: the controlled system."""
        def control(i, t, x):
            u, v = self.feedback(i, x)
            return (np.einsum("mnj,mj->mn", self.game.G(t, x), u) + np.einsum("mnj,mj->mn", self.game.L(t, x), v))
        X, _ = euler_maruyama(self.game.f, self.game.Sigma, self.X[0], self.ts, None, control=control, dW=self.dW)
        return X


def solve_lsmc(game: StochasticGame, x0, basis, settings: LSMCSettings = LSMCSettings(),
               shift=None) -> LSMCResult:
    """Run the scheme of eq. 191; reproducible for a given ``settings.seed``.

    ``shift(i, t, x) -> (M, p)`` optionally changes the sampling drift (importance sampling): the
    forward paths follow ``dX = (f + Sigma K) dt + Sigma dW`` and the driver becomes
    ``h - z'K``. Adding and subtracting ``V_x' Sigma K`` in eq. 172 shows the same ``V`` solves
    both, so any ``K`` is valid; a ``K`` near the players' feedback sends the paths where the
    equilibrium goes (see :func:`solve_lsmc_iterated`)."""
    rng = np.random.default_rng(settings.seed)
    x0 = np.atleast_1d(np.asarray(x0, dtype=float))
    if not np.all(np.isfinite(x0)):
        raise ZenswarmError(f"x0 must be finite, got {x0.tolist()}")
    N, M = settings.steps, settings.paths
    ts = np.linspace(0.0, settings.horizon, N + 1)
    start = np.broadcast_to(x0, (M, x0.size)).copy()
    if settings.x0_spread > 0:
        start = start + settings.x0_spread * rng.normal(size=start.shape)
    game.check_assumption_2(ts[0], start[:1])
    drift = game.f
    if shift is not None:
        index = {float(t): i for i, t in enumerate(ts)}

        def drift(t, x):
            return game.f(t, x) + np.einsum("mnp,mp->mn", game.Sigma(t, x), shift(index[float(t)], t, x))
    X, dW = euler_maruyama(drift, game.Sigma, start, ts, rng)
    if not np.all(np.isfinite(X)):
        raise ZenswarmError("the forward paths diverged (reduce dt or the horizon)")
    alphas = np.empty((N + 1, basis.size))
    Y, vx = game.g(X[N]), game.g_x(X[N])
    alphas[N] = _regress(basis.values(X[N]), Y, settings.solver)
    for i in range(N - 1, -1, -1):
        h = game.driver(ts[i + 1], X[i + 1], vx)
        if shift is not None:  # h - z'K with z = Sigma' V_x
            z = np.einsum("mnp,mn->mp", game.Sigma(ts[i + 1], X[i + 1]), vx)
            h = h - (z * shift(i + 1, ts[i + 1], X[i + 1])).sum(-1)
        target = Y + (ts[i + 1] - ts[i]) * h
        Phi = basis.values(X[i])
        alphas[i] = _regress(Phi, target, settings.solver)
        Y = Phi @ alphas[i]
        vx = np.einsum("mkn,k->mn", basis.gradients(X[i]), alphas[i])
        if not np.all(np.isfinite(Y)):
            raise ZenswarmError(f"the backward regression diverged at t = {ts[i]:.4g}")
    return LSMCResult(ts=ts, alphas=alphas, X=X, dW=dW, basis=basis, game=game, x0=x0)


def _regress(Phi: np.ndarray, target: np.ndarray, solver: str = "lstsq") -> np.ndarray:
    """Least squares on unit-norm columns. ``normal`` solves eq. 192 by Cholesky (cheap: a k x k
    system, no multi-threaded SVD) when the scaled Gram matrix is well conditioned (cond < 1e10,
    i.e. cond(Phi) < 1e5), and falls back to the SVD otherwise (e.g. t = 0 with every path at x0)."""
    scale = np.linalg.norm(Phi, axis=0)
    scale[scale == 0] = 1.0
    A = Phi / scale
    if solver == "normal":
        gram = A.T @ A
        eig = np.linalg.eigvalsh(gram)
        if eig[0] > 1e-10 * eig[-1]:
            return cho_solve(cho_factor(gram), A.T @ target) / scale
    coef, *_ = np.linalg.lstsq(A, target, rcond=None)
    return coef / scale

def solve_lsmc_iterated(game: StochasticGame, x0, basis, settings: LSMCSettings = LSMCSettings(),
                        iterations: int = 3) -> list[LSMCResult]:
    """Importance-sampled LSMC: each pass samples along the previous pass's equilibrium feedback,
    ``Sigma K = G u* + L v*`` (``K`` by least squares through ``Sigma``); pass 0 is eq. 191 as is.
    Returns every pass; a fresh seed per pass keeps the passes independent."""
    results = [solve_lsmc(game, x0, basis, settings)]
    for n in range(1, iterations):
        prev = results[-1]

        def shift(i, t, x, prev=prev):
            u, v = prev.feedback(i, x)
            push = np.einsum("mnj,mj->mn", game.G(t, x), u) + np.einsum("mnj,mj->mn", game.L(t, x), v)
            S = game.Sigma(t, x)
            if S.shape[1] == S.shape[2]:
                return np.linalg.solve(S, push[..., None])[..., 0]
            return np.einsum("mpn,mn->mp", np.linalg.pinv(S), push)

        try:
            results.append(solve_lsmc(game, x0, basis, replace(settings, seed=settings.seed + 1000 * n), shift))
        except ZenswarmError as exc:
            raise ZenswarmError(f"importance-sampled pass {n + 1} of {iterations}: {exc}") from None
    return results
