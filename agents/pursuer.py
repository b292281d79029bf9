"""The pursuer role (``zenswarm agent --role pursuer --id 3``, ``zenswarm host --role pursuer``): a
``Stepper`` of the one host loop (``agents/host.py``), ticked by the host's clock at
``pursuit.round_hz``. Its law is ``agents/pursuer_step.py`` (pure, all the host's pursuers in one
call: the Zermelo law, eq. 118-120, vectorised, and the relay assignment of ``agents/relay.py``).

Each hosted pursuer keeps its own liveliness token (``alive/pursuer/<id>``: the relay and the
referee drop a pursuer whose token goes), its own vehicle's state (``uav/<id>/state``), setpoint
and claim keys, its relay memory (``HostedAgent.law``) and counters. Claims of host-mates are
heard back through the session like anyone else's, so a hosted pursuer decides from exactly what
a lone one hears. Callbacks only decode and store; each tick the stepper reads what was heard,
runs one ``pursuer_step`` and publishes the setpoints of armed vehicles and the claims due.

If the batched step raises, each pursuer is stepped alone: those whose own round raises stop
(``Step.failed``), the others go on.
"""

from __future__ import annotations

import logging
import math
import threading
import time
import traceback

import numpy as np

from zenswarm.agents.pursuer_step import Heard, PursuerMemory, PursuitLaw, Target, pursuer_step
from zenswarm.agents.relay import Claim
from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick
from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError

log = logging.getLogger(__name__)


class PursuerStepper(Stepper):
    role = "pursuer"
    alive_kind = "pursuer"

    def __init__(self, scenario, ids):
        n = len(scenario.initial_positions())
        if any(not 0 <= i < n for i in ids):
            raise ZenswarmError(f"pursuer ids must be in 0..{n - 1} for this scenario, got {sorted(ids)}")
        self.law = PursuitLaw.of(scenario)
        self.period_s = self.law.round_s
        self.lock = threading.Lock()
        self.state: dict[int, tuple[wire.VehicleState, float]] = {}   # id -> (last state, monotonic receipt)
        self.target: wire.TargetState | None = None
        self.claims: dict[int, Claim] = {}
        self.ids = tuple(ids)

    # ------------------------------------------------------------------ subscriptions: decode and store
    def start(self, host) -> list:
        s, sw = host.session, host.swarm
        self.stats = host.stats
        self.setpoint_pubs = {i: s.declare_publisher(keys.uav_setpoint(sw, i)) for i in self.ids}
        self.claim_pubs = {i: s.declare_publisher(keys.pursuit_claim(sw, i)) for i in self.ids}
        return [*(s.declare_subscriber(keys.uav_state(sw, i), self._on_state) for i in self.ids),
                s.declare_subscriber(keys.target_state(sw), self._on_target),
                s.declare_subscriber(keys.pursuit_claim(sw), self._on_claim),
                s.liveliness().declare_subscriber(keys.alive(sw, "pursuer"), self._on_alive),
                *self.setpoint_pubs.values(), *self.claim_pubs.values()]

    def _on_state(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.VehicleState, self.stats)
        if msg is not None:
            with self.lock:
                self.state[msg.id] = (msg, time.monotonic())

    def _on_target(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.TargetState, self.stats)
        if msg is not None:
            with self.lock:
                self.target = msg

    def _on_claim(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.PursuerClaim, self.stats)
        if msg is not None:
            t = math.inf if msg.time_to_target_s is None else msg.time_to_target_s
            with self.lock:
                self.claims[msg.id] = Claim(msg.id, t, msg.active, msg.t_s, msg.valid_s)

    def _on_alive(self, sample) -> None:
        import zenoh

        who = keys.alive_of(str(sample.key_expr))
        if sample.kind == zenoh.SampleKind.DELETE and who is not None and who[1].isdigit():
            with self.lock:
                self.claims.pop(int(who[1]), None)

    # ------------------------------------------------------------------ one tick
    def fresh(self, agent_id: int) -> dict:
        return {"memory": PursuerMemory(), "rounds": 0, "claims_sent": 0}

    def heard(self, ids) -> tuple[Heard, dict]:
        """What pursuers ``ids`` heard, as of now: their vehicles' states extrapolated on their own
        clocks, the target's state extrapolated to now, every claim."""
        now_mono, now_wall = time.monotonic(), time.time()
        with self.lock:
            got = [self.state.get(i) for i in ids]
            tgt, claims = self.target, dict(self.claims)
        none = (None, now_mono)
        states = [g or none for g in got]
        seen = np.array([s is not None for s, _ in states], dtype=bool)
        t = np.array([(s.t_s + now_mono - at) if s is not None else 0.0 for s, at in states])
        pos = np.array([(s.x_m, s.y_m, s.z_m) if s is not None else (0.0, 0.0, 0.0) for s, _ in states]).reshape(-1, 3)
        ready = np.array([s is not None and s.ready for s, _ in states], dtype=bool)
        armed = np.array([s is not None and s.armed for s, _ in states], dtype=bool)
        target = None
        if tgt is not None:
            ahead = max(0.0, now_wall - tgt.stamp)
            target = Target(np.array([tgt.x_m + tgt.vx_m_s * ahead, tgt.y_m + tgt.vy_m_s * ahead]), tgt.moving,
                            tgt.captured, tgt.chase_start_s)
        return Heard(np.asarray(ids, dtype=int), seen, t, pos, ready, armed, target), claims

    def _round(self, agents: list[HostedAgent]):
        heard, claims = self.heard([a.id for a in agents])
        return pursuer_step(self.law, heard, claims, tuple(a.law["memory"] for a in agents))

    def step(self, tick: Tick, agents: list[HostedAgent]) -> Step:
        failed: dict[int, str] = {}
        try:
            results = [(agents, self._round(agents))]
        except Exception:  # noqa: BLE001 - find the pursuer whose round raises; the others go on
            results = []
            for a in agents:
                try:
                    results.append(([a], self._round([a])))
                except Exception:  # noqa: BLE001
                    failed[a.id] = traceback.format_exc()
        stamp = time.time()
        for group, r in results:
            for a, ran, m in zip(group, r.ran.tolist(), r.memory):
                a.law["memory"] = m
                a.law["rounds"] += ran
            by_id = {a.id: a for a in group}
            for c in r.claims:
                self.claim_pubs[c.pursuer_id].put(wire.encode(wire.PursuerClaim(
                    id=c.pursuer_id, t_s=c.stamp_s, active=c.active, valid_s=c.valid_s, stamp=stamp,
                    time_to_target_s=c.time_to_target_s if math.isfinite(c.time_to_target_s) else None)))
                by_id[c.pursuer_id].law["claims_sent"] += 1
                by_id[c.pursuer_id].sent += 1
            for row in np.flatnonzero(r.send).tolist():
                i, v = group[row].id, r.setpoints[row]
                self.setpoint_pubs[i].put(wire.encode(wire.VehicleSetpoint(
                    id=i, vx_m_s=float(v[0]), vy_m_s=float(v[1]), vz_m_s=float(v[2]), stamp=stamp)))
        return Step(None, failed)

    def row(self, agent: HostedAgent) -> dict:
        law = agent.law or self.fresh(agent.id)
        return {"rounds": law["rounds"], "claims_sent": law["claims_sent"]}
