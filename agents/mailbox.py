"""Per-tick, per-round inbox of one agent, filled and read on the agent's own thread.

Round 0 holds neighbours' positions, round r >= 1 their z^(r-1) vectors. ``wait_for`` returns
when every expected sender has been heard for (tick, round) or the deadline passes; the law then
goes on with whoever answered (a missing neighbour's term counts as zero, as ``khop_round`` does).

The exchange messages wait in Zenoh's ring buffers until ``pump`` (the agent's drain of them)
moves them here, every ``poll_s`` while a round is incomplete. Measured at 50 agents on 2 cores, a
Python callback per message cost two thread wake-ups and a GIL hand-over each, more than the
message itself; polling costs one wake-up per ``poll_s`` and delays a round by at most that.

    >>> box = Mailbox()
    >>> box.put(5, 0, 2, (0.1, 0.2)); box.put(5, 0, 3, (0.4, 0.2)); box.put(4, 0, 9, (0.0, 0.0))
    >>> box.wait_for(5, 0, {2, 3}, timeout=0.0)
    {2: (0.1, 0.2), 3: (0.4, 0.2)}
    >>> box.prune(5); box.get(4, 0)
    {}
    >>> later = Mailbox(pump=lambda: later.put(6, 1, 4, (1.0, 0.0)))   # a pump that delivers one message
    >>> later.wait_for(6, 1, {4}, timeout=1.0)
    {4: (1.0, 0.0)}
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable

#: how often an incomplete round looks at the ring buffers again (s)
POLL_S = 0.001


class Mailbox:
    def __init__(self, pump: Callable[[], object] = lambda: None, poll_s: float = POLL_S):
        self.pump, self.poll_s = pump, poll_s
        self._box: dict[tuple[int, int], dict[int, tuple[float, float]]] = defaultdict(dict)

    def put(self, tick: int, rnd: int, sender: int, value: tuple[float, float]) -> None:
        self._box[(tick, rnd)][sender] = value

    def get(self, tick: int, rnd: int) -> dict[int, tuple[float, float]]:
        return dict(self._box.get((tick, rnd), {}))

    def wait_for(self, tick: int, rnd: int, expected: set[int], timeout: float) -> dict[int, tuple[float, float]]:
        deadline = time.monotonic() + timeout
        while True:
            self.pump()
            got = self._box.get((tick, rnd), {})
            left = deadline - time.monotonic()
            if expected <= got.keys() or left <= 0:
                return dict(got)
            time.sleep(min(self.poll_s, left))

    def prune(self, tick: int) -> None:
        """Forget everything older than ``tick``."""
        for key in [k for k in self._box if k[0] < tick]:
            del self._box[key]
