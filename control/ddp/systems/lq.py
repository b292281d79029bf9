"""A general linear-quadratic game read from TOML, with analytic derivatives and closed form.

    dx/dt = A x + B u + C v        (u minimises, v maximises)
    J = 1/2 x_N' Q_f x_N + 1/2 sum_k dt (x'Q_x x + u'R_u u - v'R_v v)

The file holds exactly ``A, B, C, Q_x, R_u, R_v, Q_f, x0, N, dt`` (matrices as lists of rows);
an unknown key is an error naming key and line. ``R_u`` and ``R_v`` must be symmetric positive
definite, ``Q_x`` and ``Q_f`` symmetric positive semi-definite, ``N >= 1``, ``dt > 0``, all finite.

    >>> spec = lq_from_toml_text('''
    ... A = [[0.0, 1.0], [0.0, 0.0]]
    ... B = [[0.0], [1.0]]
    ... C = [[0.0], [0.5]]
    ... Q_x = [[1.0, 0.0], [0.0, 1.0]]
    ... R_u = [[1.0]]
    ... R_v = [[4.0]]
    ... Q_f = [[10.0, 0.0], [0.0, 10.0]]
    ... x0 = [1.0, 0.0]
    ... N = 50
    ... dt = 0.02
    ... ''')
    >>> spec.matrices()["A"].shape, spec.N
    ((2, 2), 50)
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from zenswarm.control.ddp.derivatives import Expansion
from zenswarm.control.ddp.problem import DiscreteGame, GameProblem, discretize
from zenswarm.control.ddp.riccati import continuous_game_riccati, discrete_game_riccati
from zenswarm.core.config import convert_toml_text, locate
from zenswarm.core.errors import ScenarioError

Matrix = list[list[float]]
MAX_STEPS = 100_000


class LQGameSpec(msgspec.Struct, forbid_unknown_fields=True, frozen=True):
    A: Matrix
    B: Matrix
    C: Matrix
    Q_x: Matrix
    R_u: Matrix
    R_v: Matrix
    Q_f: Matrix
    x0: list[float]
    N: int
    dt: float

    def matrices(self) -> dict[str, np.ndarray]:
        n = len(self.x0)
        out = {}
        for key in ("A", "B", "C", "Q_x", "R_u", "R_v", "Q_f"):
            rows = getattr(self, key)
            out[key] = np.array(rows, dtype=float).reshape(len(rows), -1) if rows else np.zeros((n, 0))
        out["x0"] = np.array(self.x0, dtype=float)
        if out["C"].size == 0:
            out["C"] = np.zeros((n, 0))
            out["R_v"] = np.zeros((0, 0))
        return out

    @property
    def horizon(self) -> float:
        return self.N * self.dt


def lq_from_toml_text(text: str, origin: str = "<string>") -> LQGameSpec:
    spec = convert_toml_text(text, LQGameSpec, origin)
    _validate(spec, text, origin)
    return spec


def load_lq(path: str | Path) -> LQGameSpec:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read problem file ({exc.strerror})") from None
    return lq_from_toml_text(text, str(path))


def _validate(spec: LQGameSpec, text: str, origin: str) -> None:
    def fail(key, why):
        line = locate(text, [], key)
        raise ScenarioError(f"{origin}{f':{line}' if line else ''}: {key} {why}")

    for key in ("A", "B", "C", "Q_x", "R_u", "R_v", "Q_f"):
        rows = getattr(spec, key)
        if rows and len({len(r) for r in rows}) != 1:
            fail(key, "rows must all have the same length")
    try:
        mats = spec.matrices()
    except ValueError as exc:
        raise ScenarioError(f"{origin}: {exc}") from None
    n = mats["x0"].shape[0]
    if n == 0:
        fail("x0", "must not be empty")
    m, q = mats["B"].shape[1], mats["C"].shape[1]
    shapes = {"A": (n, n), "B": (n, m), "C": (n, q), "Q_x": (n, n), "R_u": (m, m), "R_v": (q, q), "Q_f": (n, n)}
    for key, shape in shapes.items():
        if mats[key].shape != shape:
            fail(key, f"must have shape {shape} (x0 has {n} entries), got {mats[key].shape}")
    for key, value in mats.items():
        if not np.all(np.isfinite(value)):
            fail(key, "must be finite (NaN or inf found)")
    if m == 0:
        fail("B", "must have at least one column (the minimiser)")
    for key, strict in (("R_u", True), ("R_v", True), ("Q_x", False), ("Q_f", False)):
        M = mats[key]
        if M.size == 0:
            continue
        if not np.allclose(M, M.T):
            fail(key, "must be symmetric")
        low = float(np.linalg.eigvalsh(M).min())
        if (strict and low <= 0) or (not strict and low < -1e-12):
            fail(key, f"must be positive {'definite' if strict else 'semi-definite'}, smallest eigenvalue {low:.3g}")
    if not 1 <= spec.N <= MAX_STEPS:  # past that the (N, n, n) Riccati arrays alone exhaust memory
        fail("N", f"must be in 1..{MAX_STEPS}, got {spec.N}")
    if not (np.isfinite(spec.dt) and spec.dt > 0):
        fail("dt", f"must be > 0, got {spec.dt}")


def lq_problem(spec: LQGameSpec, name: str = "lq") -> GameProblem:
    """The continuous-time game; ``lq_discrete`` gives its Euler form with analytic derivatives."""
    M = spec.matrices()
    A, B, C, Qx, Ru, Rv, Qf = (M[k] for k in ("A", "B", "C", "Q_x", "R_u", "R_v", "Q_f"))

    def f(x, u, v):
        return x @ A.T + u @ B.T + v @ C.T

    def cost(x, u, v):
        return 0.5 * (_quad(x, Qx) + _quad(u, Ru) - _quad(v, Rv))

    return GameProblem(name, f, cost, lambda x: 0.5 * _quad(x, Qf), x0=M["x0"], n_u=B.shape[1],
                       n_v=C.shape[1], horizon=spec.horizon, steps=spec.N, meta={"matrices": M})


def lq_discrete(spec: LQGameSpec) -> DiscreteGame:
    problem = lq_problem(spec)
    M = problem.meta["matrices"]
    dt, n = spec.dt, problem.n_x

    def expansion(xs, us, vs):
        N = us.shape[0]
        rep = lambda a: np.broadcast_to(a, (N, *a.shape)).copy()  # noqa: E731
        Qx, Ru, Rv = M["Q_x"] * dt, M["R_u"] * dt, M["R_v"] * dt
        return Expansion(
            fx=rep(np.eye(n) + M["A"] * dt), fu=rep(M["B"] * dt), fv=rep(M["C"] * dt),
            lx=xs[:N] @ Qx, lu=us @ Ru, lv=-(vs @ Rv), lxx=rep(Qx), luu=rep(Ru), lvv=rep(-Rv),
            lux=np.zeros((N, us.shape[1], n)), lvx=np.zeros((N, vs.shape[1], n)),
            luv=np.zeros((N, us.shape[1], vs.shape[1])), phi_x=M["Q_f"] @ xs[-1], phi_xx=M["Q_f"].copy(),
        )

    return discretize(problem, expansion=expansion)


def lq_discrete_reference(spec: LQGameSpec):
    """Closed-form ``(P, K_u, K_v)`` of the discrete game (see ``riccati``)."""
    M = spec.matrices()
    return discrete_game_riccati(M["A"], M["B"], M["C"], M["Q_x"], M["R_u"], M["R_v"], M["Q_f"], spec.dt, spec.N)


def lq_continuous_reference(spec: LQGameSpec, ts=None):
    M = spec.matrices()
    return continuous_game_riccati(M["A"], M["B"], M["C"], M["Q_x"], M["R_u"], M["R_v"], M["Q_f"], spec.horizon, ts)


def _quad(z, M):
    return ((z @ M) * z).sum(-1) if M.size else np.zeros(z.shape[:-1])
