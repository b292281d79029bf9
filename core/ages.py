"""Message ages: every process that reports ``p50`` / ``p99`` ages keeps them in an ``AgeHistogram``."""

from __future__ import annotations

import numpy as np


class AgeHistogram:
    """Message ages in 0.1 ms bins up to ``max_s`` (older ones in the last bin): O(1) per message.

    Percentiles of every age since start, to within one bin, at a cost that does not grow with
    the run (a sorted window of 50,000 ages cost an agent more CPU per second than its law did;
    so did converting a 20,000-bin Python list for ``cumsum``, hence the numpy counts). Blocks of
    ``BLOCK`` bins keep their own counts: a percentile sums ~200 blocks and then one block's bins,
    not all 20,000 bins (a host asks for three a second per agent and five for its health beats).

        >>> h = AgeHistogram(max_s=1.0)
        >>> for a in (0.00125, 0.00315, 0.00525, 0.20005, 5.0):
        ...     h.add(a)
        >>> h.count, h.percentile_ms(50), h.percentile_ms(80), h.percentile_ms(100)
        (5, 5.25, 200.05, 1000.0)
        >>> AgeHistogram().percentile_ms(99)
        0.0
    """

    BIN_S = 1e-4
    BLOCK = 100

    def __init__(self, max_s: float = 2.0):
        self.counts = np.zeros(int(round(max_s / self.BIN_S)) + 1, dtype=np.int64)
        self.blocks = np.zeros(-(-len(self.counts) // self.BLOCK), dtype=np.int64)
        self.count = 0
        self.last = len(self.counts) - 1

    def add(self, age_s: float) -> None:
        i = min(int(age_s / self.BIN_S) if age_s > 0.0 else 0, self.last)
        self.counts[i] += 1
        self.blocks[i // self.BLOCK] += 1
        self.count += 1

    def percentile_ms(self, p: float) -> float:
        """The bin centre (ms) holding the p-th percentile (the overflow bin reads as ``max_s``)."""
        if self.count == 0:
            return 0.0
        rank = max(1.0, p / 100 * self.count) - 1e-9          # the first bin whose running count reaches it
        cum = np.cumsum(self.blocks)
        b = int(np.searchsorted(cum, rank))
        before = int(cum[b - 1]) if b else 0
        lo = b * self.BLOCK
        i = lo + int(np.searchsorted(np.cumsum(self.counts[lo:lo + self.BLOCK]), rank - before))
        if i == self.last:
            return i * self.BIN_S * 1e3
        return (i + 0.5) * self.BIN_S * 1e3
