"""Addressed exchange: who an agent sends its position and law vector to, and whom it waits for.

Broadcasting every message makes each agent receive 2 (N - 1) messages a tick, and on this
machine a delivered message costs a Zenoh client ~30 us of CPU at 50 clients whatever is done with
it (thread wake-ups; benchmarks/zenoh_receive.py, docs/runtime.md). Instead:

- **position (round 0)**: sent to the agents whose listen disk may hold it. Agent j listens to
  ``listen_radius(R_j, step)`` around p_j (2 R_j: any agent farther cannot cut j's cell; plus
  motion); i knows p_j and R_j from j's last state and pads the disk by what both can have moved
  since: ``2 step (k - k_j + 1)``. Every ``every`` ticks (staggered by id), on its first ticks and
  when a new agent appears, an agent broadcasts its position instead, so that far agents and
  joiners learn where it is.
- **law vector (rounds >= 1)**: sent to the face neighbours of the agent's cell at this tick and
  the last one (the neighbour relation is symmetric when both cells are computed from the same
  positions; the previous tick's covers a neighbour that has just left).
- **waiting**: in round 0 an agent waits for the live agents heard recently (within one broadcast
  period) that were within its own listen radius; one that has just started addressing it is then
  at least the motion margin beyond 2 R, so it cannot yet cut the cell.

    >>> heard = {1: Heard(tick=9, x=0.25, y=0.0, radius=0.1, heard_at=9),
    ...          2: Heard(tick=9, x=2.0, y=0.0, radius=0.1, heard_at=9), 3: Heard(tick=9, x=0.9, y=0.0, radius=0.0)}
    >>> sorted(state_recipients((0.0, 0.0), 10, heard, alive={1, 2, 3}, step=0.01))  # 3: radius unknown
    [1, 3]
    >>> broadcast_due(4, 10, every=5), broadcast_due(4, 11, every=5)
    (False, True)
    >>> sorted(waiting_for(10, heard, alive={1, 2, 3}, p=(0.0, 0.0), radius=1.0, recent=5))   # 3: long ago
    [1]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from zenswarm.agents.coverage_step import listen_radius


@dataclass(frozen=True)
class Heard:
    """The latest state an agent heard from another: its sim tick, position and cell radius (0:
    unknown), and ``heard_at``, the receiver's own tick count when it arrived."""

    tick: int
    x: float
    y: float
    radius: float
    heard_at: int = 0


def state_recipients(p, tick: int, heard: Mapping[int, Heard], alive, step: float) -> set[int]:
    """Live agents whose listen disk (padded by the motion since their last state) may hold p."""
    out = set()
    for j, h in heard.items():
        if j not in alive:
            continue
        if h.radius <= 0.0:            # no cell yet: it listens to everyone
            out.add(j)
            continue
        reach = listen_radius(h.radius, step) + 2.0 * step * (tick - h.tick + 1)
        if math.hypot(p[0] - h.x, p[1] - h.y) <= reach:
            out.add(j)
    return out


def broadcast_due(agent_id: int, tick: int, every: int) -> bool:
    """The staggered discovery broadcast: tick k for agent i when (k + i) % every == 0."""
    return (tick + agent_id) % max(int(every), 1) == 0


def waiting_for(own_ticks: int, heard: Mapping[int, Heard], alive, p, radius: float, recent: int) -> set[int]:
    """Round 0: the live agents heard in the receiver's last ``recent`` ticks within ``radius`` of p.

    Counted in the receiver's own ticks, not sim ticks: on a loaded machine an agent may run at a
    quarter of the sim rate, and a neighbour heard four sim ticks ago is still a neighbour. A far
    broadcaster is outside ``radius`` and is not waited for.
    """
    return {j for j, h in heard.items()
            if j in alive and h.heard_at >= own_ticks - recent and math.hypot(p[0] - h.x, p[1] - h.y) <= radius}
