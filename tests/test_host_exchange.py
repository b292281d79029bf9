"""A host's drain (agents/host_exchange.py): the entry-by-entry check of small drains and the
array check of large ones are two implementations of the same rules; fed the same batches, good
and bad, they file the same entries and count the same drops."""

import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from runtime_helpers import host_for

from zenswarm.agents import host_exchange
from zenswarm.core import keys, wire

ROOT = Path(__file__).resolve().parents[1]


def batches(rng, n: int, count: int) -> list:
    """Batches of random ranges and rounds: some entries outside their range, non-finite, of the
    host's own robot (2), beyond the scenario, or outside the domain."""
    out = []
    for _ in range(count):
        lo = int(rng.integers(0, n))
        hi = min(n + 2, lo + int(rng.integers(0, 3)))
        m = int(rng.integers(1, 4))
        ids = rng.integers(max(0, lo - 1), hi + 2, m)
        a, b = rng.uniform(-0.5, 3.0, m), rng.uniform(-0.5, 3.0, m)
        a[rng.random(m) < 0.1] = np.nan
        batch = wire.ExchangeBatch(tick=int(rng.integers(4, 7)), round=int(rng.integers(0, 2)), lo=lo, hi=hi,
                                   stamp=time.time(), entries=wire.pack(ids, a, b, rng.uniform(0, 1, m)))
        out.append(SimpleNamespace(key_expr=keys.batch("default", (0, 0), lo, hi), payload=wire.encode(batch)))
    impostor = wire.ExchangeBatch(tick=5, round=0, lo=1, hi=n + 1, stamp=time.time(),     # the host's own 2, and 12
                                  entries=wire.pack([2, n, 1], [0.5] * 3, [0.5] * 3, [0.1] * 3))
    out.insert(count // 2, SimpleNamespace(key_expr=keys.batch("default", (0, 0), 1, n + 1), payload=wire.encode(impostor)))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_the_small_and_the_large_drain_file_and_count_alike(monkeypatch, seed):
    filed = []
    for few in (10 ** 6, 0):            # every drain entry by entry, then every drain in numpy
        monkeypatch.setattr(host_exchange, "FEW_ENTRIES", few)
        host = host_for(ROOT / "scenarios/coverage.toml", ids=(2,))
        host.exchange.tick_now = 5                           # tick 4's batches are late
        samples = batches(np.random.default_rng(seed), 12, 40)   # stamped now: none is stale
        for k in range(0, len(samples), 8):
            host.exchange.file(samples[k:k + 8])
        box = {(t, r): host.exchange.box.values(t, r, set(range(20))) for t in range(4, 7) for r in range(2)}
        filed.append((box, dict(host.stats.by_reason), host.exchange.late, host.ages.count))
    assert filed[0] == filed[1]
    box, dropped, late, aged = filed[0]
    assert sum(map(len, box.values())) > 3 and late > 0 and aged > 0
    assert {"out-of-range", "non-finite", "unknown-id", "out-of-domain"} <= set(dropped), dropped
