r"""Reinitialisation: turn phi back into a signed distance without moving its zero level set.

Sussman, Smereka & Osher (1994): march  phi_tau + S(phi0) (|grad phi| - 1) = 0  in pseudo-time with
Godunov's |grad phi| for the sign S; nodes next to the interface use Russo & Smereka's (2000)
subcell fix instead -- they relax to D = phi0 / |grad phi0|, the distance to the linearly located
interface -- so the front itself does not drift as it does with the plain scheme.

    >>> import numpy as np
    >>> from zenswarm.reach.grid import Grid
    >>> g = Grid.box((-2, 2), (-2, 2), 81)
    >>> r = np.linalg.norm(g.states, axis=-1)
    >>> phi = reinitialize((r - 1.0) * (1.0 + r**2), g.spacing, iterations=60)   # same zero set, not a distance
    >>> bool(np.abs(phi - (r - 1.0))[np.abs(r - 1) < 0.3].max() < 0.01)
    True
"""

from __future__ import annotations

import numpy as np

from zenswarm.reach.upwind import get_scheme, pad_linear


def _interface_distance(phi0, dx, dy):
    """Russo-Smereka D = phi0/|grad phi0| with per-axis max of central and one-sided slopes."""
    P = pad_linear(phi0, 1)
    c = P[1:-1, 1:-1]
    gx = np.maximum.reduce([np.abs(P[2:, 1:-1] - P[:-2, 1:-1]) / 2, np.abs(P[2:, 1:-1] - c), np.abs(c - P[:-2, 1:-1])])
    gy = np.maximum.reduce([np.abs(P[1:-1, 2:] - P[1:-1, :-2]) / 2, np.abs(P[1:-1, 2:] - c), np.abs(c - P[1:-1, :-2])])
    grad = np.sqrt((gx / dx) ** 2 + (gy / dy) ** 2)
    near = ((P[2:, 1:-1] * c <= 0) | (P[:-2, 1:-1] * c <= 0) | (P[1:-1, 2:] * c <= 0) | (P[1:-1, :-2] * c <= 0))
    return near, phi0 / np.maximum(grad, 1e-12)


def reinitialize(phi: np.ndarray, spacing, iterations: int = 4, scheme: str = "weno5") -> np.ndarray:
    """``iterations`` pseudo-time Euler steps of size 0.5 min(dx, dy); returns a new array."""
    dx, dy = spacing
    h = min(dx, dy)
    dtau = 0.5 * h
    phi0 = np.array(phi, dtype=float)
    sign = phi0 / np.sqrt(phi0 * phi0 + h * h)
    near, dist = _interface_distance(phi0, dx, dy)
    upwind = get_scheme(scheme)
    out = phi0.copy()
    for _ in range(int(iterations)):
        P = pad_linear(out)
        a, b = upwind(P, dx, -2)
        c, d = upwind(P, dy, -1)
        pos = np.sqrt(np.maximum(np.maximum(a, 0) ** 2, np.minimum(b, 0) ** 2)
                      + np.maximum(np.maximum(c, 0) ** 2, np.minimum(d, 0) ** 2))
        neg = np.sqrt(np.maximum(np.minimum(a, 0) ** 2, np.maximum(b, 0) ** 2)
                      + np.maximum(np.minimum(c, 0) ** 2, np.maximum(d, 0) ** 2))
        grad = np.where(phi0 > 0, pos, neg)
        update = -sign * (grad - 1.0)
        fix = -(np.sign(phi0) * np.abs(out) - dist) / h
        out = out + dtau * np.where(near, fix, update)
    return out
