r"""The reachability-front Hamiltonian of eqs. (126)-(128) and its numerical (upwind) forms.

The front equation is  phi_t + H(x, t, grad phi) = 0  with

    H = c |p| + w(x, t) . p,        c >= 0 the player's top speed (u-bar, v-bar, or v-tilde of 129).

Two monotone numerical Hamiltonians of the one-sided derivatives (p-, p+):

- ``godunov``: Osher-Sethian upwinding, exact Godunov for each part -- the expanding term
  c sqrt(max(px-,0)^2 + min(px+,0)^2 + (same for y)) plus w . p with each component taken from the
  side the wind blows from. No added dissipation.
- ``lax_friedrichs``: H((p- + p+)/2) - alpha . (p+ - p-)/2 with the local bound
  alpha_i = c + |w_i| >= |dH/dp_i| (the scheme hj_reachability uses, globally).

These numpy forms are the references of the compiled solver (``kernels._hamiltonian``, tested
equal to them).

``tube=True`` clips H at 0 from below so that phi never increases: the reachable *tube*
(used by the affine game's capture map, where the normal speed may be negative).

    >>> import numpy as np
    >>> one = np.ones(1)
    >>> float(godunov(one, one, 0 * one, 0 * one, 2.0, 0.5, 0.0)[0])   # |p| = 1, w.p = 0.5
    2.5
    >>> get_hamiltonian("roe")
    Traceback (most recent call last):
    ...
    ValueError: unknown numerical Hamiltonian 'roe' (expected one of: godunov, lax_friedrichs)
"""

from __future__ import annotations

import numpy as np


def godunov(pxm, pxp, pym, pyp, speed, wx, wy):
    """Osher-Sethian upwind H for c >= 0 (expanding fronts); speed, wx, wy scalars or arrays."""
    g = np.square(np.maximum(pxm, 0.0))
    g += np.square(np.minimum(pxp, 0.0))
    g += np.square(np.maximum(pym, 0.0))
    g += np.square(np.minimum(pyp, 0.0))
    np.sqrt(g, out=g)
    g *= speed
    g += wx * np.where(wx > 0, pxm, pxp)
    g += wy * np.where(wy > 0, pym, pyp)
    return g


def lax_friedrichs(pxm, pxp, pym, pyp, speed, wx, wy):
    """Local Lax-Friedrichs H with alpha_i = c + |w_i|."""
    px = 0.5 * (pxm + pxp)
    py = 0.5 * (pym + pyp)
    h = px * px
    h += py * py
    np.sqrt(h, out=h)  # not np.hypot: it guards against overflow at 10-40x the cost of sqrt
    h *= speed
    h += wx * px
    h += wy * py
    h -= 0.5 * (speed + np.abs(wx)) * (pxp - pxm)
    h -= 0.5 * (speed + np.abs(wy)) * (pyp - pym)
    return h


HAMILTONIANS = {"godunov": godunov, "lax_friedrichs": lax_friedrichs}


def get_hamiltonian(name: str):
    try:
        return HAMILTONIANS[name]
    except KeyError:
        raise ValueError(f"unknown numerical Hamiltonian {name!r} (expected one of: {', '.join(HAMILTONIANS)})") from None
