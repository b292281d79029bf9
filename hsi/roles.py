r"""What each live process computes per tick in the leader-follower loop (pure; no Zenoh here).

* leader agent: the operator's latest leader input, or zero when it is older than ``timeout_s``
  (a lost operator link stops the leader instead of letting it run away);
* follower agent: ``followers.keep_distances`` over the neighbours heard from within
  ``timeout_s`` (a dead or silent neighbour drops out of the sum: the law degrades, it does not
  act on a stale position);
* operator: ``feedback.feedback`` on the latest poses of every robot, skipped until all are known.

    >>> leader_command((0.1, 0.0), stamp=10.0, now=10.2, timeout_s=0.5)
    (0.1, 0.0)
    >>> leader_command((0.1, 0.0), stamp=10.0, now=11.0, timeout_s=0.5)
    (0.0, 0.0)
    >>> fresh_neighbours({1: ((0.3, 0.0), 5.0), 3: ((0.6, 0.0), 4.0)}, now=5.1, timeout_s=0.5)
    {1: (0.3, 0.0)}
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from zenswarm.hsi.feedback import Feedback, feedback
from zenswarm.hsi.followers import keep_distances


def leader_command(velocity: Sequence[float] | None, stamp: float | None, now: float,
                   timeout_s: float) -> tuple[float, ...]:
    if velocity is None or stamp is None or now - stamp > timeout_s:
        return (0.0, 0.0)
    return tuple(float(v) for v in velocity)


def fresh_neighbours(heard: Mapping[int, tuple[Sequence[float], float]], now: float,
                     timeout_s: float) -> dict[int, Sequence[float]]:
    """{id: position} of the neighbours whose last message is at most ``timeout_s`` old."""
    return {j: p for j, (p, stamp) in heard.items() if now - stamp <= timeout_s}


def follower_command(own, heard: Mapping[int, tuple[Sequence[float], float]], desired: Mapping[int, float],
                     now: float, settings, timeout_s: float) -> np.ndarray:
    return keep_distances(own, fresh_neighbours(heard, now, timeout_s), desired, settings.gain, settings.vmax_m_s)


def operator_feedback(poses: Mapping[int, Sequence[float]], v_leader, deflection, settings) -> Feedback | None:
    """Feedback once every robot's pose is known, else None."""
    n = len(settings.positions)
    if any(i not in poses for i in range(n)):
        return None
    x = np.array([poses[i] for i in range(n)], dtype=float)
    return feedback(x, settings.edges, settings.leaders, v_leader, deflection, settings)
