"""Every process says it is well: a liveliness token and a ``ProcessStats`` beat, a few a second.

The token (``keys.process_alive``) goes when the process dies or its session breaks; the beats
stop when it stalls (a SIGSTOP, a loop stuck in a law, a saturated link) while its token stays. The
console and ``operator status`` join the two (``operator/health.py``). The beat runs on its own
thread and asks the process for its figures (``figures()``: any of rate_hz, age_p99_ms, drops,
restarts, ids, or ticks, a loop counter whose rate becomes rate_hz); a process without figures
still beats, so its row shows where it runs and who it is.

``machine`` is ``$ZENSWARM_MACHINE`` (a deployment names its machines) or the host name; the
launcher tells a restarted child how often it restarted in ``$ZENSWARM_RESTARTS``.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable

from zenswarm.core import keys, wire

log = logging.getLogger(__name__)

BEAT_S = 0.2      # three missed beats (operator/health.py STALE_S) mark a process stalled within 1 s


def machine_name() -> str:
    return os.environ.get("ZENSWARM_MACHINE") or socket.gethostname()


def restarts() -> int:
    try:
        return max(0, int(os.environ.get("ZENSWARM_RESTARTS", "0")))
    except ValueError:
        return 0


def identity_of(opts) -> str:
    """The certificate name a session runs as ("" if insecure)."""
    return "" if opts.insecure or opts.credentials is None else opts.credentials.name


class HealthBeat:
    """``with HealthBeat(session, opts, "sim"):`` — the token and the beats for the block's life."""

    def __init__(self, session, opts, role: str, ids=(), figures: Callable[[], dict] | None = None,
                 every_s: float = BEAT_S):
        self.session, self.swarm, self.role = session, opts.swarm, role
        self.identity = identity_of(opts)
        self.figures, self.every_s = figures, every_s
        self.base = dict(role=role, pid=os.getpid(), machine=machine_name()[:253], identity=self.identity,
                         ids=list(ids), restarts=restarts())
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._token = self._pub = None
        self._ticks: tuple[float, int] | None = None     # (monotonic time, ticks) at the last beat

    def start(self) -> HealthBeat:
        who = self.identity or self.role
        self._token = self.session.liveliness().declare_token(keys.process_alive(self.swarm, who, os.getpid()))
        self._pub = self.session.declare_publisher(keys.health(self.swarm, who, os.getpid()))
        self._thread = threading.Thread(target=self._run, name=f"health-{self.role}", daemon=True)
        self._thread.start()
        return self

    def message(self) -> wire.ProcessStats:
        extra = {}
        if self.figures is not None:
            try:
                extra = {k: v for k, v in self.figures().items() if v is not None}
            except Exception:  # noqa: BLE001 - figures read while the loop runs: skip one beat's
                log.debug("health figures failed", exc_info=True)
        ticks = extra.pop("ticks", None)
        if ticks is not None:
            now, last = time.monotonic(), self._ticks
            self._ticks = (now, ticks)
            if last is not None and now > last[0] and "rate_hz" not in extra:
                extra["rate_hz"] = (ticks - last[1]) / (now - last[0])
        fields = {**self.base, **extra}
        fields["restarts"] = self.base["restarts"] + int(extra.get("restarts", 0))
        return wire.ProcessStats(stamp=time.time(), **fields)

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            try:
                self._pub.put(wire.encode(self.message()))
            except Exception:  # noqa: BLE001 - a closing session: the process is on its way out
                return

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for held in (self._pub, self._token):
            try:
                if held is not None:
                    held.undeclare()
            except Exception:  # noqa: BLE001 - the session may be closed already
                pass

    undeclare = close      # held beside a process's subscriptions, and let go with them

    def __enter__(self) -> HealthBeat:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()
