"""Which robots are in the swarm: a liveliness token, and health beats that have not gone silent.

Zenoh 1.10 drops the tokens a partitioned router held only when that router redials: base closes
the link at the lease but keeps the tokens it learnt through it (zenoh issues 2602, 2718; 8.7-9.0 s
after the cut in ``tests/test_netns_deploy.py`` case e, with a 2 s lease). The health beats of the
processes that run the robots (``core/health.py``: every 0.2 s, each naming its robots) stop with
the link, so a robot counts as gone once the beats naming it have been silent for the link's
lease, whatever its token says, and is back with its next beat. Silence is measured on the
receiver's monotonic clock when a beat arrives: no other machine's clock enters.

A robot whose process has not beaten yet (a process without beats, or before its first) counts
on its token alone.

A host (``agents/host_exchange.py``) hears no health beats: the exchange batches each robot sends
every tick are its beats, fresher than any, and free. Their silence is measured on a
``RunningClock``, which skips the host's own pauses (no frame, no tick: a sim restarting), so a
pause takes nobody out while a partition, with the others still ticking, does. Hearing every
process's beats cost each host of one O(processes) a tick, the swarm O(processes squared).

    >>> p = Presence(4, silence_s=2.0)
    >>> for i in range(4):
    ...     p.token(i, True)
    >>> p.beat([0, 1], now=10.0)
    >>> p.beat([2], now=10.0)
    >>> p.present(11.0).tolist()
    [True, True, True, True]
    >>> p.beat([0, 1], now=12.0)
    >>> p.present(12.5).tolist()     # 2 silent 2.5 s; 3 never beaten: its token holds
    [True, True, False, True]
    >>> p.token(0, False)
    >>> p.present(12.5).tolist()
    [False, True, False, True]
    >>> p.beat([2], now=13.0)        # back with its next beat
    >>> p.present(13.0).tolist()
    [False, True, True, True]
    >>> link_lease_s(("transport/link/tx/lease:2000",)), link_lease_s(())
    (2.0, 10.0)
"""

from __future__ import annotations

import time

import numpy as np

from zenswarm.core import keys, wire

#: zenoh's default link lease (transport/link/tx/lease, ms): silence_s where a session sets none
ZENOH_LEASE_S = 10.0
_LEASE = "transport/link/tx/lease:"
_NEVER = -np.inf
#: the roles whose beats name the robots of ``alive/agent/<id>`` tokens (a bridge's name its UAVs)
AGENT_ROLES = frozenset({"host", "agent", "coordinator"})


class RunningClock:
    """Monotonic seconds that skip pauses: a gap between two readings counts at most ``max_gap_s``.

        >>> c = RunningClock(max_gap_s=0.5, now=100.0)
        >>> [round(c.read(t), 9) for t in (100.2, 130.0, 130.1)]     # 29.8 s without a reading count 0.5
        [0.2, 0.7, 0.8]
    """

    def __init__(self, max_gap_s: float, now: float | None = None):
        self.max_gap_s = max_gap_s
        self._last = time.monotonic() if now is None else now
        self._t = 0.0

    def read(self, now: float | None = None) -> float:
        now = time.monotonic() if now is None else now
        self._t += min(max(0.0, now - self._last), self.max_gap_s)
        self._last = now
        return self._t


def link_lease_s(zenoh_cfg) -> float:
    """The link lease a session's ``--zenoh-cfg`` entries set (a deployment sets its ``lease_ms``)."""
    for item in reversed(tuple(zenoh_cfg)):
        if item.replace(" ", "").startswith(_LEASE):
            try:
                return max(0.1, float(item.split(":", 1)[1]) / 1000.0)
            except ValueError:
                break
    return ZENOH_LEASE_S


class Presence:
    """(n,) robots: their liveliness tokens and the monotonic time of the last beat naming them."""

    def __init__(self, n: int, silence_s: float):
        self.n, self.silence_s = n, silence_s
        self.tokens = np.zeros(n, dtype=bool)
        self.heard = np.full(n, _NEVER)

    def token(self, i: int, put: bool) -> None:
        if 0 <= i < self.n:
            self.tokens[i] = put

    def beat(self, ids, now: float) -> None:
        ids = np.asarray(ids, dtype=np.int64)
        self.heard[ids[(ids >= 0) & (ids < self.n)]] = now

    def grow(self, n: int) -> None:
        """Room for ids below ``n`` (an observer learns the swarm's size from its frames)."""
        if n > self.n:
            self.tokens = np.concatenate([self.tokens, np.zeros(n - self.n, dtype=bool)])
            self.heard = np.concatenate([self.heard, np.full(n - self.n, _NEVER)])
            self.n = n

    def present(self, now: float) -> np.ndarray:
        """(n,) bool: token held and, once beats were heard for it, one within ``silence_s``."""
        return self.tokens & ((self.heard == _NEVER) | (now - self.heard <= self.silence_s))

    # the shell: the callbacks of a process that follows the swarm --------------------------------------
    def on_beat(self, sample, now: float, stats: wire.WireStats | None = None) -> None:
        """A ``ProcessStats`` sample: the robots of an agents' process were heard at ``now``."""
        m = wire.decode(sample.payload, wire.ProcessStats, stats)
        if m is not None and m.ids and m.role in AGENT_ROLES:
            self.beat(m.ids, now)

    def on_token(self, sample) -> int | None:
        """A liveliness sample of ``alive/agent/<id>``: the robot's id (None for anything else)."""
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn is None or kn[0] != "agent" or not kn[1].isdigit():
            return None
        self.token(int(kn[1]), sample.kind == zenoh.SampleKind.PUT)
        return int(kn[1])
