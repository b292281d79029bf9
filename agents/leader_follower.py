"""The leader-follower role's stepper: leaders follow the operator, followers keep distances.

A thin shell around ``hsi.roles``, stepped by the host loop (``agents/host.py``; the interface:
``agents/stepper.py``). Per sim tick k, for all of a host's agents at once:

1. round 0 of the exchange: every agent's position at tick k; wait (lockstep: at most
   ``network.round_timeout_s``) for the tick-k entries of the live neighbours of the host's
   followers (the host drops, and counts, an entry outside the domain: it would be chased at vmax);
2. follower: ``keep_distances`` over the neighbours heard within ``network.max_age_s``; leader:
   wait likewise for the device's tick-k ``LeaderInput`` (only while a device is alive) and
   command its velocity, or zero when the input is stale;
3. the host publishes the tick-k commands (simworld's lockstep gate waits for them).

A law that raises stops only that agent (``Step.failed``); the host restarts it if asked.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick, contain
from zenswarm.core import keys, wire
from zenswarm.hsi.followers import desired_lengths, neighbour_table
from zenswarm.hsi.roles import follower_command, leader_command


class LeaderFollowerStepper(Stepper):
    role = "leader-follower"

    def __init__(self, scenario, settings, cfg):
        self.lf, self.cfg = settings, cfg
        self.n = len(scenario.initial_positions())
        edges = [tuple(e) for e in settings.edges]
        lengths = desired_lengths(settings.positions, edges)
        self.desired = {i: neighbour_table(edges, lengths, i) for i in range(self.n)}
        self.timeout_s = scenario.network.max_age_s
        self.heard: dict[int, tuple[tuple[float, float], float]] = {}   # id -> (position, wall time heard)
        self.cond = threading.Condition()                # wakes a leader waiting for its input
        self.inputs: dict[int, dict[int, wire.LeaderInput]] = {}        # leader id -> tick -> input
        self.latest: dict[int, wire.LeaderInput] = {}
        self.device_alive = False

    def start(self, host) -> list:
        self.host = host
        return [host.session.declare_subscriber(keys.leader_input(host.swarm), self._on_input),
                host.session.liveliness().declare_subscriber(keys.alive(host.swarm, "device"), self._on_device,
                                                             history=True)]

    def _on_input(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.LeaderInput, self.host.stats)
        if msg is None or msg.id not in self.host.agents or msg.id not in self.lf.leaders:
            return
        self.host.ages.add(wire.age_s(msg))
        with self.cond:
            ticks = self.inputs.setdefault(msg.id, {})
            ticks[msg.tick] = msg
            for old in [t for t in ticks if t < msg.tick - 50]:
                del ticks[old]
            if msg.id not in self.latest or msg.seq > self.latest[msg.id].seq:
                self.latest[msg.id] = msg
            self.cond.notify_all()

    def _on_device(self, sample) -> None:
        with self.cond:
            self.device_alive = str(sample.kind).endswith("PUT")      # zenoh 1.x SampleKind has no .name
            self.cond.notify_all()

    def step(self, tick: Tick, agents: list[HostedAgent]) -> Step:
        xy, k = tick.xy, tick.k
        waits = np.zeros(self.n, dtype=bool)
        for a in agents:
            if a.id not in self.lf.leaders:
                waits[list(self.desired[a.id])] = True
        got = tick.exchange(0, xy[:, 0], xy[:, 1], 0.0, waits)
        now = time.time()
        for i, x, y in zip(got["id"].tolist(), got["a"].tolist(), got["b"].tolist()):
            self.heard[i] = ((x, y), now)
        row_of = {a.id: r for r, a in enumerate(agents)}

        def law(i: int) -> tuple[float, float]:
            a = agents[row_of[i]]
            if i in self.lf.leaders:
                return self._leader_velocity(a, k, now)
            near = {j: h for j, h in self.heard.items() if j in self.desired[i]}
            a.received += len(near)
            return tuple(follower_command(tuple(xy[row_of[i]]), near, self.desired[i], now, self.lf, self.timeout_s))

        v, failed = contain([a.id for a in agents], law)
        return Step(v, failed)

    def _leader_velocity(self, a: HostedAgent, k: int, now: float) -> tuple[float, float]:
        with self.cond:
            if self.cfg.lockstep:
                self.cond.wait_for(lambda: k in self.inputs.get(a.id, {}) or not self.device_alive,
                                   self.cfg.round_timeout_s)
            msg = self.inputs.get(a.id, {}).get(k, self.latest.get(a.id))
        if msg is None:
            return (0.0, 0.0)
        a.received += 1
        return leader_command((msg.vx_m_s, msg.vy_m_s), msg.stamp, time.time(), self.timeout_s)

    def row(self, agent: HostedAgent) -> dict:
        return {"role": "leader" if agent.id in self.lf.leaders else "follower", "commands": agent.ticks,
                "dropped": dict(self.host.stats.by_reason)}
