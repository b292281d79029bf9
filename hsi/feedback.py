r"""What the operator computes each tick from the live poses: M~, the force, where to push.

Pure: positions (N, d), the graph, the leaders' commanded velocity and the device deflection in;
a ``Feedback`` out. With the leader at rest M~ (a ratio, eq. 4) is undefined and nothing is resisted,
so the force is zero and ``m`` is None; the push directions are still given.

    >>> from zenswarm.hsi.settings import LeaderFollower
    >>> s = LeaderFollower().resolved()
    >>> f = feedback(s.positions, s.edges, s.leaders, [0.1, 0.0], (0.01, 0.0), s)   # pull the chain
    >>> round(f.m, 3), [round(c, 5) for c in f.force]
    (3.4, [-0.003, 0.0, 0.0])
    >>> f = feedback(s.positions, s.edges, s.leaders, [0.0, 0.1], (0.0, 0.01), s)   # sideways: the
    >>> round(f.m, 3), [round(c, 5) for c in f.force]     # leader only swings about robot 3: full force
    (0.0, [0.0, 0.0, -0.01])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from zenswarm.hsi import haptics
from zenswarm.hsi.manipulability import approximate_from_jacobian, jacobian, push_directions


@dataclass(frozen=True)
class Feedback:
    m: float | None                      # M~ (eq. 4) for the commanded leader velocity
    magnitude: float                     # F(M~) in [0, H] (eq. 5 or 6)
    force: tuple[float, float, float]    # (F_x, F_y = 0, F_z) on the device (eqs. 9-10)
    best: tuple[float, ...]              # unit leader direction of largest M~
    m_max: float
    m_min: float


def feedback(positions, edges, leaders, v_leader, deflection, settings) -> Feedback:
    x = np.asarray(positions, dtype=float)
    j = jacobian(x, [tuple(e) for e in edges], list(leaders))
    dirs = push_directions(j)
    v = np.asarray(v_leader, dtype=float).reshape(-1)
    if not np.any(v):
        return Feedback(None, 0.0, (0.0, 0.0, 0.0), tuple(dirs.best), dirs.m_max, dirs.m_min)
    n_f = x.shape[0] - len(leaders)
    m = approximate_from_jacobian(j, v)
    magnitude = haptics.force_magnitude(m, n_f, settings.map, settings.alpha, settings.H)
    force = haptics.render(magnitude, float(deflection[0]), float(deflection[1]), settings.H)
    return Feedback(m, magnitude, force, tuple(dirs.best), dirs.m_max, dirs.m_min)
