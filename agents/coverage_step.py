"""Pure pieces of one coverage agent's tick: who to wait for, how far to listen, the law rounds.

Nothing here touches Zenoh; ``agents/process.py`` calls these between its sends and receives.

    >>> import numpy as np
    >>> from zenswarm.core.density import Density
    >>> from zenswarm.coverage.integrals import local_quantities
    >>> square = [[0, 0], [1, 0], [1, 1], [0, 1]]
    >>> q = local_quantities(square, [0.25, 0.5], {1: [0.75, 0.5]}, Density(1.0), 0.0)
    >>> round(cell_radius(q), 6)                    # farthest vertex of the strip [0, 0.5] x [0, 1]
    0.559017
    >>> sorted(expected_senders(0, {0, 1, 2, 3}, {1: (0.3, 0.5), 2: (0.9, 0.9)}, (0.25, 0.5), 0.5))
    [1, 3]
    >>> rounds_for("tvd-d1", 3), rounds_for("khop", 3), rounds_for("lloyd", 3)
    (1, 3, 0)
    >>> last, at = {1: (0.3, 0.5), 2: (0.9, 0.9), 3: (0.1, 0.1)}, {1: 9, 2: 6, 3: 9}
    >>> with_stand_ins({4: (0.5, 0.5)}, expected={1, 2, 4}, last_position=last, heard_at=at, tick=10)
    {4: (0.5, 0.5), 1: (0.3, 0.5)}
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage.integrals import LocalQuantities
from zenswarm.coverage.laws import khop_round, lloyd, saturate, tvd_d1_error

AGENT_LAWS = ("lloyd", "tvd-d1", "khop")
#: an awaited neighbour whose position missed this tick's round stands in with the one it sent up
#: to this many ticks ago (it moved at most that many steps since) rather than vanish from the cell:
#: on a lossy link between hosts a resent TCP segment misses the round (docs/reliability.md)
STAND_IN_TICKS = 3


def rounds_for(law: str, hops: int) -> int:
    """Exchange rounds after the position round: 0 (Lloyd), 1 (TVD-D1), k (k-hop)."""
    if law == "lloyd":
        return 0
    if law == "tvd-d1":
        return 1
    if law == "khop":
        if hops < 1:
            raise ZenswarmError(f"khop: hops must be >= 1, got {hops}")
        return int(hops)
    raise ZenswarmError(f"an agent runs lloyd, tvd-d1 or khop, got {law!r} (tvd-c runs in the coordinator)")


def cell_radius(q: LocalQuantities) -> float:
    """R_i = max over the cell's vertices of |v - p_i|."""
    d = q.cell.polygon - q.position
    return float(np.sqrt((d ** 2).sum(axis=1)).max())


def listen_radius(r_cell: float, step: float) -> float:
    """Subscribe to regions within 2 R plus what two ticks of motion can add."""
    return 2.0 * r_cell + 4.0 * step


def with_stand_ins(got: Mapping[int, tuple[float, float]], expected, last_position: Mapping,
                   heard_at: Mapping[int, int], tick: int, max_age: int = STAND_IN_TICKS) -> dict:
    """The positions heard this tick, plus the last position of each awaited neighbour that did not
    come, if heard at most ``max_age`` ticks ago (in the example, 2 is 4 ticks old; 3 was not awaited)."""
    out = dict(got)
    for j in sorted(set(expected) - set(got)):
        if j in last_position and tick - heard_at[j] <= max_age:
            out[j] = last_position[j]
    return out


def expected_senders(self_id: int, alive: set[int], last_position: Mapping[int, tuple[float, float]],
                     p, radius: float | None) -> set[int]:
    """Live agents to wait for in the position round.

    With no radius yet (first tick) everyone alive; after, the live agents last heard within
    ``radius`` plus live agents never heard (a joiner: wait for it once).
    """
    others = set(alive) - {self_id}
    if radius is None:
        return others
    out = set()
    for j in others:
        pos = last_position.get(j)
        if pos is None or math.hypot(pos[0] - p[0], pos[1] - p[1]) <= radius:
            out.add(j)
    return out


def first_vector(law: str, q: LocalQuantities, p, kappa: float) -> np.ndarray:
    """Lloyd's velocity, or e_i = dc_i/dt + kappa (c_i - p_i) for TVD-D1 / k-hop."""
    return lloyd(q, p, kappa) if law == "lloyd" else tvd_d1_error(q, p, kappa)


def next_vector(q: LocalQuantities, e, z_self, z_neighbors: Mapping[int, tuple[float, float]]) -> np.ndarray:
    """One exchange round (Horner step of eq. 39); unheard neighbours count as zero."""
    return khop_round(q, e, z_self, {j: np.asarray(z) for j, z in z_neighbors.items() if j in q.dcdp})


def command(v, vmax: float | None) -> tuple[float, float]:
    s = saturate(v, vmax)
    return float(s[0]), float(s[1])
