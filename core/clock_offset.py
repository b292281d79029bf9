"""How far another machine's clock runs from this one's, read off the stamps of its messages; and
message ages that a skewed clock does not change.

Every wire message carries its sender's wall-clock ``stamp``. For a message from source S,
``stamp - received = offset_S - transit``, with transit >= 0; so the largest ``stamp - received``
over a window is the offset less the window's smallest transit (under a millisecond on a LAN,
and a delayed message only ever lowers its own term: a loaded receiver makes the estimate late,
never early). ``zenswarm operator status`` shows it per machine and flags a machine beyond
``FLAG_S`` (Zenoh's routers re-stamp samples more than 500 ms ahead).

``age_s`` is a message's age with its source's offset taken out: ``received - stamp + offset_S``,
the delay beyond the fastest delivery from that source in the window. The staleness checks
(``[network] max_age_s``, 1 s by default) use it, so a machine whose clock runs 2 s ahead neither
drops everyone's messages as 2 s old nor has its own taken as fresh from the future. What it
cannot tell from skew is a delay that lasts the whole window: on one clock that is also what the
receiver sees as the path's normal transit.

The window is ``buckets`` periods of ``window_s / buckets`` on the receiver's clock, each holding
its largest term: O(1) per message, at any rate.

    >>> c = ClockOffsets(window_s=40.0, buckets=4)
    >>> for k, transit in enumerate((0.004, 0.0008, 0.030, 0.002)):     # m3 runs 2 s ahead
    ...     received = 100.0 + k
    ...     c.add("m3", stamp=received - transit + 2.0, received=received)
    >>> c.add("base", stamp=99.9995, received=100.0)
    >>> {m: round(o, 4) for m, o in c.offsets().items()}
    {'m3': 1.9992, 'base': -0.0005}
    >>> c.flagged()
    ['m3']
    >>> round(c.age_s("m3", stamp=105.0 - 0.5 + 2.0, received=105.0), 4)    # 0.5 s late, whatever its clock
    0.4992
    >>> c.age_s("new", stamp=50.0, received=52.0)       # a source's first message defines its offset
    0.0
"""

from __future__ import annotations

from collections import deque
from collections.abc import Hashable

#: an offset larger than this is flagged (well inside Zenoh's 500 ms and the default 1 s max_age_s)
FLAG_S = 0.2


class ClockOffsets:
    """Per source: the largest (stamp - received) of each of the last ``buckets`` periods, and
    their maximum, kept as messages come (the hosts call ``age_s`` for every batch they hear)."""

    def __init__(self, window_s: float = 30.0, buckets: int = 6):
        self.period_s, self.buckets = window_s / buckets, buckets
        self._terms: dict[Hashable, deque[list]] = {}     # source -> [[period index, largest term], ...]
        self._offset: dict[Hashable, float] = {}          # source -> the max of its window's terms

    def add(self, source: Hashable, stamp: float, received: float) -> None:
        if stamp <= 0:   # 0: a message built without wire.stamped
            return
        term, k = stamp - received, int(received // self.period_s)
        terms = self._terms.get(source)
        if terms is not None and terms[-1][0] >= k:       # the same period: O(1)
            if term > terms[-1][1]:
                terms[-1][1] = term
                if term > self._offset[source]:
                    self._offset[source] = term
            return
        if terms is None:
            terms = self._terms[source] = deque(maxlen=self.buckets)
        terms.append([k, term])                          # a new period: the window slides
        oldest = k - self.buckets + 1
        self._offset[source] = max(t for j, t in terms if j >= oldest)

    def offset(self, source: Hashable) -> float | None:
        """The source's clock minus ours (s), to within the smallest transit of the window."""
        return self._offset.get(source)

    def age_s(self, source: Hashable, stamp: float, received: float) -> float:
        """The message's delay beyond its source's fastest in the window (>= 0); it joins the window."""
        self.add(source, stamp, received)
        offset = self._offset.get(source)
        return received - stamp + (offset if offset is not None else 0.0)

    def offsets(self) -> dict:
        """source -> its offset (s)."""
        return dict(self._offset)

    def flagged(self, limit_s: float = FLAG_S) -> list:
        return sorted(s for s, o in self.offsets().items() if abs(o) > limit_s)
