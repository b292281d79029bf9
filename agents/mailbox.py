"""Per-tick, per-round inbox of one agent, fed by Zenoh callbacks and read by the agent's loop.

Round 0 holds neighbours' positions, round r >= 1 their z^(r-1) vectors. ``wait_for`` blocks until
every expected sender has been heard for (tick, round) or the deadline passes; the law then goes
on with whoever answered (a missing neighbour's term counts as zero, as ``khop_round`` does).

    >>> box = Mailbox()
    >>> box.put(5, 0, 2, (0.1, 0.2)); box.put(5, 0, 3, (0.4, 0.2)); box.put(4, 0, 9, (0.0, 0.0))
    >>> box.wait_for(5, 0, {2, 3}, timeout=0.0)
    {2: (0.1, 0.2), 3: (0.4, 0.2)}
    >>> box.prune(5); box.get(4, 0)
    {}
"""

from __future__ import annotations

import threading
from collections import defaultdict


class Mailbox:
    def __init__(self):
        self._cv = threading.Condition()
        self._box: dict[tuple[int, int], dict[int, tuple[float, float]]] = defaultdict(dict)
        self._awaited: tuple[tuple[int, int], set[int]] | None = None
        self.latest_tick = -1

    def put(self, tick: int, rnd: int, sender: int, value: tuple[float, float]) -> None:
        with self._cv:
            got = self._box[(tick, rnd)]
            got[sender] = value
            self.latest_tick = max(self.latest_tick, tick)
            # wake the reader only when what it waits for is complete: a wake-up per message costs
            # a context switch and a GIL hand-over, more than the message itself
            if self._awaited is not None and self._awaited[0] == (tick, rnd) and self._awaited[1] <= got.keys():
                self._cv.notify_all()

    def get(self, tick: int, rnd: int) -> dict[int, tuple[float, float]]:
        with self._cv:
            return dict(self._box.get((tick, rnd), {}))

    def wait_for(self, tick: int, rnd: int, expected: set[int], timeout: float) -> dict[int, tuple[float, float]]:
        with self._cv:
            self._awaited = ((tick, rnd), set(expected))
            try:
                self._cv.wait_for(lambda: expected <= self._box.get((tick, rnd), {}).keys(), timeout)
            finally:
                self._awaited = None
            return dict(self._box.get((tick, rnd), {}))

    def prune(self, tick: int) -> None:
        """Forget everything older than ``tick``."""
        with self._cv:
            for key in [k for k in self._box if k[0] < tick]:
                del self._box[key]
