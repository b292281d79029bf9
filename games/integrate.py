"""A classical RK4 step for the games' closed-loop simulations, where the players' controls are
held over the step (zero-order hold, as a sampled controller would apply them).

    >>> rk4_step(lambda x: -x, 1.0, 0.1)  # exp(-0.1) = 0.904837418...: fourth-order Taylor
    0.9048375
"""

from __future__ import annotations

from collections.abc import Callable


def rk4_step(f: Callable, x, dt: float):
    """One step of x' = f(x) from x over dt (x may be any array the vector field accepts)."""
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
