"""Per-tick, per-round inbox of a host, filled with whole batches (``wire.ENTRY`` arrays or their bytes).

The host files each received batch whole (no per-entry work for a large one), and a mask over
robot ids says who has been heard, so "has every expected sender answered" is one test however
many robots there are. ``entries`` gives the round's entries, the last one heard for each id;
``values`` those of the ids asked for, as Python numbers.

    >>> import numpy as np
    >>> from zenswarm.core.wire import ENTRY
    >>> def batch(ids, a):
    ...     out = np.zeros(len(ids), ENTRY); out["id"], out["a"] = ids, a; return out
    >>> box = BatchBox(n=6)
    >>> box.put(5, 0, batch([1, 2], [0.1, 0.2])); box.put(4, 0, batch([3], [9.0]))
    >>> box.put_bytes(5, 0, batch([4], [0.4]).tobytes(), [4])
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

from zenswarm.core.wire import ENTRY

#: how often an incomplete round looks at the ring buffers again (s): measured at 50 agents on 2
#: cores, a Python callback per message cost two thread wake-ups and a GIL hand-over each, more than
#: the message itself; polling costs one wake-up per POLL_S and delays a round by at most that
POLL_S = 0.001
#: up to this many awaited ids, a poll tests them one by one in Python, else in numpy
FEW_IDS = 64


class BatchBox:
    """Entries are kept as packed ``ENTRY`` bytes and joined once, when a round reads them: a host
    of one files a dozen one-robot batches a round, and a numpy array each cost more than the
    message. Who was heard is a ``bytearray`` per (tick, round): a few ids are set and tested in
    Python, many through the numpy view of the same bytes."""

    def __init__(self, n: int, pump: Callable[[], int | None] = lambda: None, poll_s: float = POLL_S):
        self.n, self.pump, self.poll_s = n, pump, poll_s
        self._batches: dict[tuple[int, int], list[bytes]] = {}
        self._heard: dict[tuple[int, int], bytearray] = {}

    def _heard_of(self, key: tuple[int, int]) -> bytearray:
        heard = self._heard.get(key)
        if heard is None:
            heard = self._heard[key] = bytearray(self.n)
        return heard

    def put(self, tick: int, rnd: int, entries: np.ndarray) -> None:
        """File an ``ENTRY`` array."""
        key = (tick, rnd)
        self._batches.setdefault(key, []).append(entries.tobytes())
        ids = entries["id"]
        np.frombuffer(self._heard_of(key), dtype=bool)[ids[ids < self.n]] = True

    def put_bytes(self, tick: int, rnd: int, data: bytes, ids: list[int]) -> None:
        """File packed ``ENTRY`` records ``data`` whose ids are ``ids`` (a few: a list)."""
        key = (tick, rnd)
        self._batches.setdefault(key, []).append(data)
        heard = self._heard_of(key)
        for i in ids:
            if i < self.n:
                heard[i] = 1

    def wait_for(self, tick: int, rnd: int, expected: np.ndarray, timeout: float) -> bool:
        """Until every id set in the mask ``expected`` is heard for (tick, round), or ``timeout``."""
        deadline = time.monotonic() + timeout
        want = np.flatnonzero(expected)          # once: a poll then tests only these ids
        few = want.tolist() if len(want) <= FEW_IDS else None
        first = True
        while True:
            filed = self.pump()                  # a count, or None when the pump cannot tell
            if first or filed is None or filed:  # the test again only after something was filed
                heard = self._heard.get((tick, rnd))
                if not len(want) or (heard is not None and (all(heard[i] for i in few) if few is not None
                                                            else np.frombuffer(heard, dtype=bool)[want].all())):
                    return True
            first = False
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(self.poll_s, left))

    def entries(self, tick: int, rnd: int) -> np.ndarray:
        """The round's entries, one per id (the last heard), in id order (read-only)."""
        parts = self._batches.get((tick, rnd))
        if not parts:
            return np.empty(0, dtype=ENTRY)
        arr = np.frombuffer(parts[0] if len(parts) == 1 else b"".join(parts), dtype=ENTRY)
        ids = arr["id"]
        order = np.argsort(ids, kind="stable")      # equal ids keep the order they were heard in
        last = np.ones(len(arr), dtype=bool)
        last[:-1] = ids[order[1:]] != ids[order[:-1]]
        return arr[order[last]]

    def values(self, tick: int, rnd: int, ids) -> dict[int, tuple[float, float, float]]:
        """(a, b, c) of the asked ids that were heard."""
        return {i: (a, b, c) for i, a, b, c in self.entries(tick, rnd).tolist() if i in ids}

    def prune(self, tick: int) -> None:
        """Forget everything older than ``tick``."""
        for key in [k for k in self._batches if k[0] < tick]:
            del self._batches[key]
        for key in [k for k in self._heard if k[0] < tick]:
            del self._heard[key]
