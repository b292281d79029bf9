"""The launcher's observer: a client session that watches frames, stats, liveliness and the density.

It computes the run's ``centroid_error`` (||p - c|| stacked over the live agents, as
``coverage.simulate``) and ``cost`` (H, eq. 22) at sim-time samples from the mocap frames, with the
same ``coverage.integrals.global_quantities`` the coverage core uses, and keeps every agent's last
published counters. It never commands anything.
"""

from __future__ import annotations

import logging
import queue
import threading
import time

import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.presence import ZENOH_LEASE_S, Presence
from zenswarm.coverage.integrals import global_quantities
from zenswarm.simworld.density_keeper import pick

log = logging.getLogger(__name__)


def coverage_metrics(domain, positions: np.ndarray, density: Density, t: float, tol: float = 1e-6) -> tuple[float, float]:
    """(centroid_error, cost) of the configuration at time t, as ``coverage.simulate`` records them.

    To the agents' own tolerance (1e-6 relative): at 1e-8 one sample of 50 robots cost 79 ms of
    the launcher's CPU (23 ms at 1e-6), taken from the agents it is measuring.
    """
    if len(positions) == 0:
        return float("nan"), float("nan")
    qs = global_quantities(domain, positions, density, t, tol)
    c = np.stack([q.centroid for q in qs])
    return float(np.sqrt(np.sum((positions - c) ** 2))), float(sum(q.cost for q in qs))


class Monitor:
    def __init__(self, session, swarm: str, domain, density: Density, sample_every_s: float, n: int = 0,
                 silence_s: float = ZENOH_LEASE_S):
        self.session, self.swarm, self.domain = session, swarm, domain
        self.sample_every_s = sample_every_s
        self.stats = wire.WireStats()
        self.agent_stats: dict[int, wire.AgentStats] = {}
        self.alive: set[int] = set()          # the robots in the swarm: tokens, and beats not silent (presence)
        self.presence = Presence(n, silence_s)
        self.alive_kinds: dict[str, set[str]] = {}
        self.density_states = [wire.DensityState(version=0, t_effective_s=0.0, density=density.to_dict())]
        self.densities = {0: density}
        self.t, self.tick = 0.0, -1
        self.last_frame: wire.Frame | None = None
        self.first_wall: float | None = None   # monotonic time of the first and last frame
        self.last_wall: float | None = None
        self.series: dict[str, list[float]] = {"t": [], "centroid_error": [], "cost": [], "alive": [], "mean_x": [],
                                              "mean_y": [], "density_version": []}
        # every robot's position at each sample, by id (None where a robot is missing): the report's map
        self.tracks: dict[str, list] = {"t": [], "xy": []}
        self._next_sample = 0.0
        self._frames: queue.Queue = queue.Queue()
        self.on_sample = None    # called with (t_s, positions, density) per sample (runtime/ros2_monitor.py)
        self._lock = threading.Lock()
        self._subs = []

    def start(self) -> None:
        import zenoh

        sw, s = self.swarm, self.session
        self._put_kind = zenoh.SampleKind.PUT
        self._subs = [
            s.declare_subscriber(keys.sim_frame(sw), self._on_frame),
            s.declare_subscriber(keys.agent_stats(sw), self._on_stats),
            s.declare_subscriber(keys.density_state(sw), self._on_density),
            s.liveliness().declare_subscriber(keys.alive(sw), self._on_alive, history=True),
            s.declare_subscriber(keys.health(sw), self._on_beat),
        ]

    def stop(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._subs = []

    def _on_frame(self, sample) -> None:
        f = wire.decode(sample.payload, wire.Frame, self.stats)
        if f is None:
            return
        with self._lock:
            now = time.monotonic()
            self.first_wall = self.first_wall or now
            self.last_wall = now
            self.last_frame, self.t, self.tick = f, f.t_s, f.tick
            if f.t_s + 1e-9 >= self._next_sample:
                self._next_sample = f.t_s + self.sample_every_s
                self.presence.grow(max(f.ids, default=-1) + 1)
                self._frames.put((f, self._present(now)))

    def _on_stats(self, sample) -> None:
        m = wire.decode(sample.payload, wire.AgentStats, self.stats)
        if m is not None and keys.agent_id_of(str(sample.key_expr)) == m.id:
            with self._lock:
                self.agent_stats[m.id] = m

    def _on_density(self, sample) -> None:
        m = wire.decode(sample.payload, wire.DensityState, self.stats)
        if m is None or m.version in self.densities:
            return
        if m.version != max(self.densities) + 1:  # one version at a time, as the agents accept them
            self.stats.drop("version-gap", f"density v{m.version}")
            return
        try:
            d = Density.from_dict(m.density)
        except ValueError:
            return
        with self._lock:
            self.densities[m.version] = d
            self.density_states.append(m)

    def _on_alive(self, sample) -> None:
        kn = keys.alive_of(str(sample.key_expr))
        if kn is None:
            return
        kind, name = kn
        put = sample.kind == self._put_kind
        with self._lock:
            names = self.alive_kinds.setdefault(kind, set())
            (names.add if put else names.discard)(name)
            if kind == "agent" and name.isdigit():
                self.presence.grow(int(name) + 1)
                self.presence.token(int(name), put)

    def _on_beat(self, sample) -> None:
        with self._lock:
            self.presence.on_beat(sample, time.monotonic(), self.stats)

    def _present(self, now: float) -> set[int]:
        self.alive = set(np.flatnonzero(self.presence.present(now)).tolist())
        return set(self.alive)

    def process(self) -> int:
        """Compute metrics for the frames sampled since the last call; returns how many."""
        done = 0
        while True:
            try:
                f, alive = self._frames.get_nowait()
            except queue.Empty:
                return done
            index = {i: k for k, i in enumerate(f.ids)}
            ids = [i for i in f.ids if i in alive]
            pos = np.array([[f.x_m[index[i]], f.y_m[index[i]]] for i in ids]).reshape(-1, 2)
            self.tracks["t"].append(f.t_s)
            self.tracks["xy"].append([[round(f.x_m[index[i]], 4), round(f.y_m[index[i]], 4)] if i in index else None
                                      for i in range(max(f.ids) + 1 if f.ids else 0)])
            with self._lock:
                state = pick(self.density_states, f.t_s)
                density = self.densities[state.version]
            try:
                err, cost = coverage_metrics(self.domain, pos, density, f.t_s)
            except ValueError as exc:  # coincident robots after a collision: skip this sample
                log.info("metrics at t = %.2f skipped: %s", f.t_s, exc)
                continue
            mean = pos.mean(axis=0) if len(pos) else (float("nan"), float("nan"))
            for key, value in (("t", f.t_s), ("centroid_error", err), ("cost", cost), ("alive", len(ids)),
                               ("mean_x", float(mean[0])), ("mean_y", float(mean[1])),
                               ("density_version", state.version)):
                self.series[key].append(value)
            if self.on_sample is not None:
                self.on_sample(f.t_s, pos, density)
            done += 1

    def snapshot(self) -> tuple[float, int, dict[int, wire.AgentStats], set[int]]:
        with self._lock:
            return self.t, self.tick, dict(self.agent_stats), self._present(time.monotonic())
