"""Inverted pendulum with conflicting controls (report section 3.6, eq. 160).

    I theta'' + b theta' - m g l sin(theta) = u + v,   I = m l^2

``theta = 0`` is upright (the ``- m g l sin`` sign makes it unstable), ``theta = pi`` hangs down.
The report's parameters: m = 1 kg, l = 0.5 m, b = 0.1, g = 9.81, start ``[pi, 0]``, goal
``[0, 0]``, cost ``int x'Q x + R_u u^2 - R_v v^2 dt`` with Q = diag(1, 0.1), R_u = 0.01, R_v = 1
(no 1/2 and no terminal cost, as written), t_f = 1, zero initial controls, gamma = 0.8. The time
grid (the report gives none) is ``steps = 100`` (dt = 0.01 s).

    >>> p = pendulum()
    >>> [round(float(a), 4) for a in p.f(p.x0 * 0 + [0.1, 0.0], [0.0], [0.0])]
    [0.0, 1.9587]
"""

from __future__ import annotations

import numpy as np

from zenswarm.control.ddp.problem import GameProblem


def pendulum(m=1.0, length=0.5, b=0.1, g=9.81, q=(1.0, 0.1), r_u=0.01, r_v=1.0, horizon=1.0,
             steps=100, gamma=0.8) -> GameProblem:
    inertia = m * length**2
    Q = np.diag(q)

    def f(x, u, v):
        x, u, v = np.asarray(x), np.asarray(u), np.asarray(v)
        theta, omega = x[..., 0], x[..., 1]
        acc = (u[..., 0] + v[..., 0] - b * omega + m * g * length * np.sin(theta)) / inertia
        return np.stack([omega, acc], axis=-1)

    def cost(x, u, v):
        x, u, v = np.asarray(x), np.asarray(u), np.asarray(v)
        return ((x @ Q) * x).sum(-1) + r_u * u[..., 0] ** 2 - r_v * v[..., 0] ** 2

    def terminal(x):
        return 0.0 * np.asarray(x)[..., 0]

    return GameProblem("pendulum", f, cost, terminal, x0=np.array([np.pi, 0.0]), n_u=1, n_v=1,
                       horizon=horizon, steps=steps, gamma=gamma,
                       meta={"m": m, "l": length, "b": b, "g": g, "I": inertia, "Q": q, "R_u": r_u, "R_v": r_v})
