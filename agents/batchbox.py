"""Per-tick, per-round inbox of a host, filled with whole batches (``wire.ENTRY`` arrays).

The host files each received batch as one array (no per-entry Python work), and a boolean mask
over robot ids says who has been heard, so "has every expected sender answered" is one array
test however many robots there are. ``entries`` gives the round's entries, the last one heard
for each id; ``values`` those of the ids asked for, as Python numbers.

    >>> import numpy as np
    >>> from zenswarm.core.wire import ENTRY
    >>> def batch(ids, a):
    ...     out = np.zeros(len(ids), ENTRY); out["id"], out["a"] = ids, a; return out
    >>> box = BatchBox(n=6)
    >>> box.put(5, 0, batch([1, 2], [0.1, 0.2])); box.put(5, 0, batch([4], [0.4])); box.put(4, 0, batch([3], [9.0]))
    >>> box.wait_for(5, 0, np.array([False, True, True, False, True, False]), timeout=0.0)
    True
    >>> box.entries(5, 0)["id"].tolist(), box.values(5, 0, {2, 4, 5})
    ([1, 2, 4], {2: (0.2, 0.0, 0.0), 4: (0.4, 0.0, 0.0)})
    >>> box.prune(5); box.entries(4, 0)["id"].tolist()
    []
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from zenswarm.core.wire import ENTRY, joined

#: how often an incomplete round looks at the ring buffers again (s): measured at 50 agents on 2
#: cores, a Python callback per message cost two thread wake-ups and a GIL hand-over each, more than
#: the message itself; polling costs one wake-up per POLL_S and delays a round by at most that
POLL_S = 0.001


class BatchBox:
    def __init__(self, n: int, pump: Callable[[], int | None] = lambda: None, poll_s: float = POLL_S):
        self.n, self.pump, self.poll_s = n, pump, poll_s
        self._batches: dict[tuple[int, int], list[np.ndarray]] = {}
        self._heard: dict[tuple[int, int], np.ndarray] = {}

    def put(self, tick: int, rnd: int, entries: np.ndarray) -> None:
        key = (tick, rnd)
        self._batches.setdefault(key, []).append(entries)
        heard = self._heard.get(key)
        if heard is None:
            heard = self._heard[key] = np.zeros(self.n, dtype=bool)
        ids = entries["id"]
        heard[ids[ids < self.n]] = True

    def wait_for(self, tick: int, rnd: int, expected: np.ndarray, timeout: float) -> bool:
        """Until every id set in the mask ``expected`` is heard for (tick, round), or ``timeout``."""
        deadline = time.monotonic() + timeout
        want = np.flatnonzero(expected)          # once: a poll then tests only these ids
        first = True
        while True:
            filed = self.pump()                  # a count, or None when the pump cannot tell
            if first or filed is None or filed:  # the test again only after something was filed
                heard = self._heard.get((tick, rnd))
                if not len(want) or (heard is not None and heard[want].all()):
                    return True
            first = False
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(self.poll_s, left))

    def entries(self, tick: int, rnd: int) -> np.ndarray:
        """The round's entries, one per id (the last heard), in id order."""
        parts = self._batches.get((tick, rnd))
        if not parts:
            return np.empty(0, dtype=ENTRY)
        arr = parts[0] if len(parts) == 1 else joined(parts)
        ids = arr["id"][::-1]
        _, first = np.unique(ids, return_index=True)   # the last heard of each id
        return arr[len(arr) - 1 - first]

    def values(self, tick: int, rnd: int, ids) -> dict[int, tuple[float, float, float]]:
        """(a, b, c) of the asked ids that were heard."""
        return {i: (a, b, c) for i, a, b, c in self.entries(tick, rnd).tolist() if i in ids}

    def prune(self, tick: int) -> None:
        """Forget everything older than ``tick``."""
        for key in [k for k in self._batches if k[0] < tick]:
            del self._batches[key]
        for key in [k for k in self._heard if k[0] < tick]:
            del self._heard[key]
