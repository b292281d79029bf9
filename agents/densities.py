"""The shared density as an agent (or a host of agents) follows it: versions from the holder.

Versions come one at a time, each in force from its ``t_effective_s``; the last 8 are kept and the
one in force at a sim time is picked by ``density_keeper.pick``, so every agent switches at the
same sim time. A jump in versions is an impostor or a lost update: it is dropped and counted and
the holder is asked for its retained states (as a late joiner does on start).

    >>> from zenswarm.core import wire
    >>> from zenswarm.core.density import Density
    >>> d = DensityFollower(Density(1.0), wire.WireStats())
    >>> later = wire.DensityState(version=1, t_effective_s=2.0, density=Density(2.0).to_dict())
    >>> d.take(wire.encode(later)); d.at(1.0) is d.at(3.0)
    False
    >>> d.take(wire.encode(wire.DensityState(version=5, t_effective_s=9.0, density=later.density)))
    >>> d.stats.by_reason["version-gap"], max(d.densities)
    (1, 1)
"""

from __future__ import annotations

import logging
import threading

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.simworld.density_keeper import pick

log = logging.getLogger(__name__)


class DensityFollower:
    def __init__(self, initial: Density, stats: wire.WireStats, who: str = "agent"):
        self.stats, self.who = stats, who
        self.states = [wire.DensityState(version=0, t_effective_s=0.0, density=initial.to_dict())]
        self.densities = {0: initial}
        self.session, self.swarm = None, None     # set by ``follow``: a gap then asks the holder
        self._lock = threading.Lock()
        self._catching_up = False
        self.updates = 0                          # versions taken after the initial one

    def follow(self, session, swarm: str):
        """Subscribe to the holder's updates and take its retained states (late joiners); returns the subscriber."""
        self.session, self.swarm = session, swarm
        sub = session.declare_subscriber(keys.density_state(swarm), lambda sample: self.take(sample.payload))
        self.catch_up()
        return sub

    def take(self, payload, from_holder: bool = False) -> None:
        msg = wire.decode(payload, wire.DensityState, self.stats)
        if msg is None:
            return
        with self._lock:
            if msg.version in self.densities:
                return
            gap = not from_holder and msg.version > max(self.densities) + 1
        if gap:
            self.stats.drop("version-gap", f"density v{msg.version} after v{max(self.densities)}")
            if self.session is not None and not self._catching_up:
                self._catching_up = True
                threading.Thread(target=self.catch_up, daemon=True).start()
            return
        try:
            density = Density.from_dict(msg.density)
        except (ZenswarmError, ValueError, TypeError) as exc:
            self.stats.drop("bad-density", str(exc))
            return
        with self._lock:
            self.densities[msg.version] = density
            self.states = sorted([*self.states, msg], key=lambda s: s.version)[-8:]
            self.updates += 1
        log.info("%s: density v%d from t = %.3f", self.who, msg.version, msg.t_effective_s)

    def catch_up(self) -> None:
        """The holder's retained states, in version order."""
        try:
            replies = list(self.session.get(keys.density_state(self.swarm), timeout=2.0))
            for m in sorted((wire.decode(r.ok.payload, wire.DensityState, self.stats) for r in replies
                             if r.ok is not None), key=lambda m: m.version if m else -1):
                if m is not None:
                    self.take(wire.encode(m), from_holder=True)
        except Exception as exc:  # noqa: BLE001 - session closing
            log.debug("density catch-up failed: %s", exc)
        finally:
            self._catching_up = False

    def at(self, t: float) -> Density:
        with self._lock:
            return self.densities[pick(self.states, t).version]
