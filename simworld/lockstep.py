"""Lockstep clock gating and the command watchdog, as pure state (no Zenoh, no clock of its own).

Lockstep: tick k advances when every live agent has sent its tick-k command, or when the tick
timeout passes (a silent or dying agent must not freeze the world). Real time: the world advances on
the wall clock and a command older than the watchdog stops its robot.

    >>> g = Gate()
    >>> g.begin(4, live={0, 1, 2})
    >>> g.command(4, 0, (0.1, 0.0)); g.command(3, 1, (9.0, 9.0))   # a late tick-3 command is ignored
    >>> g.complete(), sorted(g.missing())
    (False, [1, 2])
    >>> g.command(4, 1, (0.0, 0.1)); g.command(4, 2, (0.0, 0.0)); g.complete()
    True
    >>> g.commands()
    {0: (0.1, 0.0), 1: (0.0, 0.1), 2: (0.0, 0.0)}
    >>> w = Watchdog(0.5); w.command(3, (0.1, 0.2), now=10.0)
    >>> w.commands(now=10.4), w.commands(now=10.6)
    ({3: (0.1, 0.2)}, {})
"""

from __future__ import annotations

import threading


class Gate:
    """Commands for the current lockstep tick; thread-safe (Zenoh callbacks feed it)."""

    def __init__(self):
        self._lock = threading.Condition()
        self._tick = -1
        self._live: set[int] = set()
        self._cmds: dict[int, tuple[float, float]] = {}

    def begin(self, tick: int, live: set[int]) -> None:
        with self._lock:
            self._tick, self._live, self._cmds = tick, set(live), {}

    def set_live(self, live: set[int]) -> None:
        with self._lock:
            self._live = set(live)
            self._lock.notify_all()

    def command(self, tick: int, agent: int, v: tuple[float, float]) -> None:
        with self._lock:
            if tick == self._tick:
                self._cmds[agent] = v
                self._lock.notify_all()

    def command_many(self, tick: int, commands: dict[int, tuple[float, float]]) -> None:
        """A host's batch: one wake-up of the waiting world for all of them."""
        with self._lock:
            if tick == self._tick:
                self._cmds.update(commands)
                self._lock.notify_all()

    def missing(self) -> set[int]:
        with self._lock:
            return self._live - set(self._cmds)

    def complete(self) -> bool:
        return not self.missing()

    def wait(self, timeout: float) -> bool:
        """Block until complete or ``timeout`` seconds; True if complete."""
        with self._lock:
            return self._lock.wait_for(lambda: not (self._live - set(self._cmds)), timeout)

    def commands(self) -> dict[int, tuple[float, float]]:
        with self._lock:
            return dict(self._cmds)


class Watchdog:
    """Latest command per robot with its arrival time; stale ones are dropped (robot stops)."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self._lock = threading.Lock()
        self._latest: dict[int, tuple[float, tuple[float, float]]] = {}

    def command(self, agent: int, v: tuple[float, float], now: float) -> None:
        with self._lock:
            self._latest[agent] = (now, v)

    def commands(self, now: float) -> dict[int, tuple[float, float]]:
        with self._lock:
            return {i: v for i, (t, v) in self._latest.items() if now - t <= self.timeout_s}
