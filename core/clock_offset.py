"""How far another machine's clock runs from this one's, read off the stamps of its messages.

Every wire message carries its sender's wall-clock ``stamp``. For a message from machine M,
``stamp - received = offset_M - transit``, with transit >= 0; so the largest ``stamp - received``
over a window is the offset less the window's smallest transit (under a millisecond on a LAN,
and a delayed message only ever lowers its own term: a loaded receiver makes the estimate late,
never early). ``zenswarm operator status`` shows it per machine and flags a machine beyond
``FLAG_S``: Zenoh's routers re-stamp samples more than 500 ms ahead, and message ages (hence
``[network] max_age_s``, 1 s by default) compare the sender's clock with the receiver's.

    >>> c = ClockOffsets(window=4)
    >>> for k, transit in enumerate((0.004, 0.0008, 0.030, 0.002)):     # m3 runs 2 s ahead
    ...     received = 100.0 + k
    ...     c.add("m3", stamp=received - transit + 2.0, received=received)
    >>> c.add("base", stamp=99.9995, received=100.0)
    >>> {m: round(o, 4) for m, o in c.offsets().items()}
    {'m3': 1.9992, 'base': -0.0005}
    >>> c.flagged()
    ['m3']
"""

from __future__ import annotations

from collections import deque

#: an offset larger than this is flagged (well inside Zenoh's 500 ms and the default 1 s max_age_s)
FLAG_S = 0.2


class ClockOffsets:
    """The last ``window`` (stamp - received) terms per source; ``offsets()`` their maxima."""

    def __init__(self, window: int = 200):
        self.window = window
        self._terms: dict[str, deque[float]] = {}

    def add(self, source: str, stamp: float, received: float) -> None:
        if stamp > 0:   # 0: a message built without wire.stamped
            self._terms.setdefault(source, deque(maxlen=self.window)).append(stamp - received)

    def offsets(self) -> dict[str, float]:
        """source -> its clock minus ours (s), to within the smallest transit of the window."""
        return {s: max(t) for s, t in self._terms.items() if t}

    def flagged(self, limit_s: float = FLAG_S) -> list[str]:
        return sorted(s for s, o in self.offsets().items() if abs(o) > limit_s)
