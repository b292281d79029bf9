"""Two-player (min-max) optimal-control problems, continuous and discrete (eqs. 135-136, 150).

A :class:`GameProblem` is the continuous-time game of eq. 135: ``dx/dt = f(x, u, v)``, running
cost rate ``l(x, u, v)``, terminal cost ``phi(x)``; ``u`` minimises, ``v`` maximises. A
:class:`DiscreteGame` is the Bellman form of eq. 150: ``x_{k+1} = F(x_k, u_k, v_k)``, stage cost
``L(x_k, u_k, v_k)``. :func:`discretize` turns the first into the second with the report's Euler
step (``A = I + f_x dt``, ``L = l dt``), so one problem feeds both solvers.

Every function must broadcast over leading axes (``x`` of shape ``(..., n)``) and accept complex
input: derivatives are taken by vectorised complex step (see ``derivatives``).

    >>> import numpy as np
    >>> g = GameProblem("integrator", lambda x, u, v: u + v,
    ...                 lambda x, u, v: (x**2 + u**2 - 2 * v**2).sum(-1), lambda x: (x**2).sum(-1),
    ...                 x0=np.ones(1), n_u=1, n_v=1, horizon=1.0, steps=10)
    >>> d = discretize(g)
    >>> float(d.step(np.ones(1), np.ones(1), np.zeros(1))[0]), d.steps
    (1.1, 10)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from zenswarm.core.errors import ZenswarmError

Array = np.ndarray


@dataclass(frozen=True)
class GameProblem:
    """Continuous-time min-max problem (eq. 135-136); ``steps`` sets the time grid of the solvers."""

    name: str
    f: Callable[[Array, Array, Array], Array]
    running_cost: Callable[[Array, Array, Array], Array]
    terminal_cost: Callable[[Array], Array]
    x0: Array
    n_u: int
    n_v: int
    horizon: float
    steps: int
    u_init: Array | None = None  # (steps + 1, n_u) on the grid; zeros if None
    v_init: Array | None = None
    gamma: float = 1.0  # the report's multiplier for the continuous solver's feed-forward step
    meta: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        x0 = np.asarray(self.x0, dtype=float)
        object.__setattr__(self, "x0", x0)
        _check_finite(f"{self.name}.x0", x0)
        if not (math.isfinite(self.horizon) and self.horizon > 0):
            raise ZenswarmError(f"{self.name}: horizon must be > 0, got {self.horizon}")
        if self.steps < 1:
            raise ZenswarmError(f"{self.name}: steps must be >= 1, got {self.steps}")
        if self.n_u < 1 or self.n_v < 0:
            raise ZenswarmError(f"{self.name}: need n_u >= 1 and n_v >= 0, got {self.n_u}, {self.n_v}")
        if not 0 < self.gamma <= 1:
            raise ZenswarmError(f"{self.name}: gamma must be in (0, 1], got {self.gamma}")

    @property
    def dt(self) -> float:
        return self.horizon / self.steps

    @property
    def n_x(self) -> int:
        return self.x0.shape[0]

    def initial_controls(self) -> tuple[Array, Array]:
        """Initial ``u``, ``v`` on the ``steps + 1`` grid points (the report starts from zero)."""
        u = np.zeros((self.steps + 1, self.n_u)) if self.u_init is None else np.asarray(self.u_init, float)
        v = np.zeros((self.steps + 1, self.n_v)) if self.v_init is None else np.asarray(self.v_init, float)
        return u.copy(), v.copy()


@dataclass(frozen=True)
class DiscreteGame:
    """Discrete-time min-max problem (eq. 150) over ``steps`` stages.

    ``expansion`` optionally returns the analytic derivatives (a ``derivatives.Expansion``) for a
    trajectory; otherwise the solver differentiates ``step``/``stage_cost`` numerically.
    """

    name: str
    step: Callable[[Array, Array, Array], Array]
    stage_cost: Callable[[Array, Array, Array], Array]
    terminal_cost: Callable[[Array], Array]
    x0: Array
    n_u: int
    n_v: int
    steps: int
    dt: float = 1.0
    u_init: Array | None = None  # (steps, n_u)
    v_init: Array | None = None
    expansion: Callable | None = None

    @property
    def n_x(self) -> int:
        return np.asarray(self.x0).shape[0]

    def initial_controls(self) -> tuple[Array, Array]:
        u = np.zeros((self.steps, self.n_u)) if self.u_init is None else np.asarray(self.u_init, float)[: self.steps]
        v = np.zeros((self.steps, self.n_v)) if self.v_init is None else np.asarray(self.v_init, float)[: self.steps]
        return u.copy(), v.copy()


def discretize(problem: GameProblem, expansion: Callable | None = None) -> DiscreteGame:
    """Euler discretisation used by the report's discrete GT-DDP: ``F = x + f dt``, ``L = l dt``."""
    dt = problem.dt
    f, cost = problem.f, problem.running_cost
    u0, v0 = problem.initial_controls()
    return DiscreteGame(
        name=problem.name,
        step=lambda x, u, v: x + dt * f(x, u, v),
        stage_cost=lambda x, u, v: dt * cost(x, u, v),
        terminal_cost=problem.terminal_cost,
        x0=problem.x0, n_u=problem.n_u, n_v=problem.n_v, steps=problem.steps, dt=dt,
        u_init=u0[:-1], v_init=v0[:-1], expansion=expansion,
    )


def _check_finite(name: str, value: Array) -> None:
    if not np.all(np.isfinite(value)):
        raise ZenswarmError(f"{name} must be finite, got {value.tolist()}")
