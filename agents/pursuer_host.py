"""A host of K pursuers: one Zenoh session, one loop, one batched step (agents/pursuer_step.py).

Each hosted pursuer stays a logical agent: its own liveliness token (``alive/pursuer/<id>``), its
own vehicle's state (``uav/<id>/state``), setpoint and claim keys, its own relay memory and
counters. Claims of host-mates are heard back through the session like anyone else's, so a hosted
pursuer decides from exactly what a lone one would hear. Every round (``pursuit.round_hz``):

1. callbacks only decode and store: each hosted vehicle's last state (and when it came), the
   target's last state, the last claim of every pursuer (dropped when its token goes);
2. one ``pursuer_step`` for all hosted pursuers;
3. the setpoints of the armed vehicles and the claims due are published.

Fault containment: a pursuer whose round raises (an injected fault, or the batched step failing
on its row: then every pursuer is stepped alone to find it) is logged with its traceback, its
token undeclared (the others drop its claim at once, as if its process had died) and it stops;
with ``restart_agents`` it starts again, fresh, after ``RESTART_AFTER_S``.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import traceback
from collections import deque

import numpy as np

from zenswarm.agents.pursuer_step import Heard, PursuerMemory, PursuitLaw, Target, pursuer_step
from zenswarm.agents.relay import Claim
from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, open_session

log = logging.getLogger(__name__)

RESTART_AFTER_S = 1.0


class PursuerHost:
    def __init__(self, scenario, ids, opts: SessionOptions, stop: threading.Event, restart_agents: bool = False,
                 faults=()):
        n = len(scenario.initial_positions())
        bad = [i for i in ids if not 0 <= i < n]
        if bad:
            raise ZenswarmError(f"pursuer ids must be in 0..{n - 1} for this scenario, got {bad}")
        self.scenario, self.opts, self.stop = scenario, opts, stop
        self.ids = np.array(sorted(ids), dtype=int)
        self.row = {int(i): k for k, i in enumerate(self.ids)}
        self.law = PursuitLaw.of(scenario)
        self.restart_agents = restart_agents
        self.faults = dict(faults)           # id -> round at which its round raises once (tests)
        K = len(self.ids)
        self.lock = threading.Lock()
        self.stats = wire.WireStats()
        self.state: list[wire.VehicleState | None] = [None] * K
        self.state_at = np.zeros(K)
        self.target: wire.TargetState | None = None
        self.claims: dict[int, Claim] = {}
        self.memory = [PursuerMemory() for _ in range(K)]
        self.live = np.ones(K, dtype=bool)   # not stopped by a failure
        self.back_at = np.full(K, math.inf)  # restart time of a failed pursuer
        self.rounds = np.zeros(K, dtype=int)
        self.claims_sent = np.zeros(K, dtype=int)
        self.restarts = np.zeros(K, dtype=int)
        self.failed: list[str | None] = [None] * K
        self.step_s: deque = deque(maxlen=600)   # wall time of each round's step (for auto's cost)
        self.step_cpu_s = 0.0
        self.tokens: list = [None] * K

    # ------------------------------------------------------------------ callbacks: decode and store
    def _on_state(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.VehicleState, self.stats)
        k = None if msg is None else self.row.get(msg.id)
        if k is not None:
            with self.lock:
                self.state[k], self.state_at[k] = msg, time.monotonic()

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

    # ------------------------------------------------------------------ one round
    def heard(self, rows: np.ndarray) -> tuple[Heard, dict]:
        """What the pursuers of ``rows`` heard, as of now (under the lock)."""
        now_mono, now_wall = time.monotonic(), time.time()
        with self.lock:
            states = [self.state[k] for k in rows]
            at = self.state_at[rows]
            tgt = self.target
            claims = dict(self.claims)
        seen = np.array([s is not None for s in states], dtype=bool)
        t = np.array([s.t_s if s is not None else 0.0 for s in states]) + (now_mono - at)
        pos = np.array([(s.x_m, s.y_m, s.z_m) if s is not None else (0.0, 0.0, 0.0) for s in states]).reshape(-1, 3)
        ready = np.array([s is not None and s.ready for s in states], dtype=bool)
        armed = np.array([s is not None and s.armed for s in states], dtype=bool)
        target = None
        if tgt is not None:
            ahead = max(0.0, now_wall - tgt.stamp)
            target = Target(np.array([tgt.x_m + tgt.vx_m_s * ahead, tgt.y_m + tgt.vy_m_s * ahead]), tgt.moving,
                            tgt.captured, tgt.chase_start_s)
        return Heard(self.ids[rows], seen, t, pos, ready, armed, target), claims

    def _step(self, rows: np.ndarray):
        heard, claims = self.heard(rows)
        return pursuer_step(self.law, heard, claims, tuple(self.memory[k] for k in rows))

    def _round(self, round_no: int) -> list:
        """Step every live pursuer; on a failure step each alone, so only the failing ones stop."""
        for k in np.nonzero(self.live)[0]:
            if self.faults.get(int(self.ids[k])) == round_no:
                self.faults.pop(int(self.ids[k]))
                self._fail(int(k), RuntimeError(f"injected fault in pursuer {int(self.ids[k])}'s law"))
        rows = np.nonzero(self.live)[0]
        if not len(rows):
            return []
        try:
            return [(rows, self._step(rows))]
        except Exception:  # noqa: BLE001 - one pursuer's failure must not stop the others
            pass
        out = []
        for k in rows:
            try:
                out.append((np.array([k]), self._step(np.array([k]))))
            except Exception as exc:  # noqa: BLE001
                self._fail(int(k), exc)
        return out

    def _fail(self, k: int, exc: Exception) -> None:
        i = int(self.ids[k])
        tb = "".join(traceback.format_exception(exc))
        log.error("pursuer %d (host pid %d) failed%s:\n%s", i, os.getpid(),
                  " (restarting)" if self.restart_agents else "", tb)
        self.failed[k] = tb.strip().splitlines()[-1]
        self.live[k] = False
        if self.tokens[k] is not None:
            self.tokens[k].undeclare()
            self.tokens[k] = None
        if self.restart_agents:
            self.back_at[k] = time.monotonic() + RESTART_AFTER_S

    def _restart_due(self, session) -> None:
        for k in np.nonzero(~self.live & (self.back_at <= time.monotonic()))[0]:
            self.memory[k], self.live[k], self.back_at[k] = PursuerMemory(), True, math.inf
            self.restarts[k] += 1
            self.tokens[k] = session.liveliness().declare_token(keys.alive(self.opts.swarm, "pursuer", int(self.ids[k])))

    # ------------------------------------------------------------------ the loop
    def run(self) -> dict:
        swarm = self.opts.swarm
        session = open_session(self.opts, "client")
        subs = []
        try:
            self.tokens = [session.liveliness().declare_token(keys.alive(swarm, "pursuer", int(i))) for i in self.ids]
            subs += [session.declare_subscriber(keys.uav_state(swarm, int(i)), self._on_state) for i in self.ids]
            subs += [session.declare_subscriber(keys.target_state(swarm), self._on_target),
                     session.declare_subscriber(keys.pursuit_claim(swarm), self._on_claim),
                     session.liveliness().declare_subscriber(keys.alive(swarm, "pursuer"), self._on_alive)]
            setpoint_pubs = [session.declare_publisher(keys.uav_setpoint(swarm, int(i))) for i in self.ids]
            claim_pubs = [session.declare_publisher(keys.pursuit_claim(swarm, int(i))) for i in self.ids]
            log.info("host up (pid %d, %d pursuers)", os.getpid(), len(self.ids))
            period, next_round, round_no = self.law.round_s, time.monotonic(), 0
            while not self.stop.is_set():
                self.stop.wait(max(0.0, next_round - time.monotonic()))
                next_round += period
                self._restart_due(session)
                wall, cpu = time.perf_counter(), time.process_time()
                results = self._round(round_no)
                round_no += 1
                stamp = time.time()
                for rows, r in results:
                    self.rounds[rows[r.ran]] += 1
                    for k, m in zip(rows, r.memory):
                        self.memory[k] = m
                    for c in r.claims:
                        k = self.row[c.pursuer_id]
                        claim_pubs[k].put(wire.encode(wire.PursuerClaim(
                            id=c.pursuer_id, t_s=c.stamp_s,
                            time_to_target_s=c.time_to_target_s if math.isfinite(c.time_to_target_s) else None,
                            active=c.active, valid_s=c.valid_s, stamp=stamp)))
                        self.claims_sent[k] += 1
                    for j in np.nonzero(r.send)[0]:
                        k, v = rows[j], r.setpoints[j]
                        setpoint_pubs[k].put(wire.encode(wire.VehicleSetpoint(
                            id=int(self.ids[k]), vx_m_s=float(v[0]), vy_m_s=float(v[1]), vz_m_s=float(v[2]),
                            stamp=stamp)))
                self.step_s.append(time.perf_counter() - wall)
                self.step_cpu_s += time.process_time() - cpu
        finally:
            for sub in subs:
                sub.undeclare()
            for token in self.tokens:
                if token is not None:
                    token.undeclare()
            session.close()
        return self.summary()

    def summary(self) -> dict:
        pid = os.getpid()
        rounds = int(self.rounds.max(initial=0))
        steps = np.asarray(self.step_s) * 1e3
        return {"pid": pid, "ids": self.ids.tolist(), "role": "pursuer",
                "round_ms": {"p50": round(float(np.percentile(steps, 50)), 3) if len(steps) else None,
                             "p99": round(float(np.percentile(steps, 99)), 3) if len(steps) else None},
                # CPU of a round (step and publishing) per hosted pursuer: what "auto" sizes hosts by
                "round_cpu_us_per_pursuer": round(1e6 * self.step_cpu_s / max(1, rounds) / len(self.ids), 1),
                "agents": [{"id": int(i), "rounds": int(self.rounds[k]), "claims_sent": int(self.claims_sent[k]),
                            "dropped": dict(self.stats.by_reason), "failed": self.failed[k], "pid": pid,
                            "restarts_in_host": int(self.restarts[k])} for k, i in enumerate(self.ids)]}

