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
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from zenswarm.core.errors import ZenswarmError
from zenswarm.coverage.integrals import LocalQuantities
from zenswarm.coverage.laws import khop_round, lloyd, saturate, tvd_d1_error

AGENT_LAWS = ("lloyd", "tvd-d1", "khop")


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


class AgeHistogram:
    """Message ages in 0.1 ms bins up to ``max_s`` (older ones in the last bin): O(1) per message.

    Percentiles of every age since start, to within one bin, at a cost that does not grow with
    the run (a sorted window of 50,000 ages cost an agent more CPU per second than its law did).

        >>> h = AgeHistogram(max_s=1.0)
        >>> for a in (0.00125, 0.00315, 0.00525, 0.20005, 5.0):
        ...     h.add(a)
        >>> h.count, h.percentile_ms(50), h.percentile_ms(80), h.percentile_ms(100)
        (5, 5.25, 200.05, 1000.0)
        >>> AgeHistogram().percentile_ms(99)
        0.0
    """

    BIN_S = 1e-4

    def __init__(self, max_s: float = 2.0):
        self.counts = [0] * (int(round(max_s / self.BIN_S)) + 1)
        self.count = 0

    def add(self, age_s: float) -> None:
        i = int(age_s / self.BIN_S) if age_s > 0.0 else 0
        self.counts[min(i, len(self.counts) - 1)] += 1
        self.count += 1

    def percentile_ms(self, p: float) -> float:
        """The bin centre (ms) holding the p-th percentile (the overflow bin reads as ``max_s``)."""
        if self.count == 0:
            return 0.0
        cum = np.cumsum(self.counts)
        i = int(np.searchsorted(cum, max(1.0, p / 100 * self.count) - 1e-9))
        if i == len(self.counts) - 1:
            return i * self.BIN_S * 1e3
        return (i + 0.5) * self.BIN_S * 1e3
