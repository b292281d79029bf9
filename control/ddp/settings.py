"""Frozen solver settings and the result type shared by the discrete and continuous GT-DDP solvers.

    >>> DDPSettings(derivatives="complex-step").max_iterations
    100
    >>> DDPSettings(on_saddle_failure="ignore")
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: unknown on_saddle_failure 'ignore'; choose one of regularize, raise
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from zenswarm.control.ddp.derivatives import check_method
from zenswarm.core.errors import ZenswarmError

SADDLE_POLICIES = ("regularize", "raise")


@dataclass(frozen=True)
class DDPSettings:
    """Convergence: stop when the relative cost change of an accepted step, or the predicted change,
    is below ``tolerance`` (relative to ``1 + |J|``). Line search (discrete): try ``alpha`` in
    ``alphas`` and accept when actual / predicted change lies in ``accept_ratio`` (the model is
    trusted; a min-max cost need not decrease). Regularisation: ``mu`` is multiplied by
    ``mu_factor`` on a saddle failure or a failed line search, divided by it after a success."""

    max_iterations: int = 100
    tolerance: float = 1e-6
    derivatives: str = "complex-step"
    check_derivatives: bool = False  # also compute complex-step/finite-difference and log the gap
    on_saddle_failure: str = "regularize"
    mu_init: float = 0.0
    mu_min: float = 1e-8
    mu_max: float = 1e10
    mu_factor: float = 10.0
    alphas: tuple[float, ...] = tuple(0.5**i for i in range(12))
    accept_ratio: tuple[float, float] = (0.1, 10.0)
    gamma: float | None = None  # continuous solver: feed-forward multiplier (None: the problem's)
    rtol: float = 1e-7  # continuous solver: scipy ODE tolerances
    atol: float = 1e-9

    def __post_init__(self):
        check_method(self.derivatives)
        if self.on_saddle_failure not in SADDLE_POLICIES:
            raise ZenswarmError(
                f"unknown on_saddle_failure {self.on_saddle_failure!r}; choose one of {', '.join(SADDLE_POLICIES)}"
            )
        if self.max_iterations < 1:
            raise ZenswarmError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if not self.tolerance > 0:
            raise ZenswarmError(f"tolerance must be > 0, got {self.tolerance}")
        if self.gamma is not None and not 0 < self.gamma <= 1:
            raise ZenswarmError(f"gamma must be in (0, 1], got {self.gamma}")


@dataclass(frozen=True)
class DDPResult:
    """Trajectory after the last iteration and the history. ``costs[0]`` is the initial cost,
    ``costs[i]`` the cost after iteration ``i``. ``iterations_to_converge`` is the first ``i``
    from which every later cost is within ``tolerance`` of the final one."""

    ts: np.ndarray
    xs: np.ndarray
    us: np.ndarray
    vs: np.ndarray
    costs: list[float]
    converged: bool
    iterations_to_converge: int
    K_u: np.ndarray
    K_v: np.ndarray
    l_u: np.ndarray
    l_v: np.ndarray
    Vx0: np.ndarray
    Vxx0: np.ndarray
    mode: str
    info: dict = field(default_factory=dict)

    @property
    def iterations(self) -> int:
        return len(self.costs) - 1


def iterations_to_converge(costs: list[float], tolerance: float) -> int:
    """First index from which all costs stay within ``tolerance * (1 + |J_final|)`` of the final.

    >>> iterations_to_converge([10.0, 5.0, 4.0, 4.0, 4.0], 1e-6)
    2
    """
    final = costs[-1]
    band = tolerance * (1 + abs(final))
    index = len(costs) - 1
    while index > 0 and abs(costs[index - 1] - final) <= band:
        index -= 1
    return index
