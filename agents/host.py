"""The agent runtime: a process hosting K >= 1 agents of one role over ONE Zenoh session.

``zenswarm agent --id 3`` is a host of one, ``zenswarm host --ids 0-49`` the same code with more
ids. This file is the loop; each role's law is a ``Stepper`` in its own file
(``agents/stepper.py`` says what a stepper gets and returns).

Each hosted agent stays a logical agent: its own liveliness token (``alive/agent/<id>``), its own
stats key, its own law state and counters. It computes its law only from what it could have
received over the network: its own pose from the sim's frame and the entries of the exchange.
Agents of the same host see each other's entries at once, other hosts' through Zenoh; timing
differs, behaviour does not.

Per tick (the sim's frame, which carries every robot's pose; or the host's clock, for a stepper
with ``period_s``): drain the exchange's ring buffers, restart failed agents if asked, then one
``stepper.step`` for all running agents, whose ``tick.exchange`` rounds are the batched exchange
(``agents/host_exchange.py``: what is sent, heard and subscribed to) with a wait of at most
``0.6 dt / (rounds + 1)`` in real time (``network.round_timeout_s`` in lockstep) for the live
remote robots the stepper expects. Then one ``CommandBatch`` per id chunk on ``cmds/<lo>-<hi>``.

An exception in one agent's law is contained (``Step.failed``): its traceback goes to the host's
log, its token is undeclared (the neighbours re-tile around it, as if its process had died) and it
stops; with ``restart_agents`` it starts again, fresh, on the next tick.
"""

from __future__ import annotations

import logging
import os
import threading
import time
import traceback
from dataclasses import dataclass
from functools import partial

import msgspec
import numpy as np

from zenswarm.agents.densities import DensityFollower
from zenswarm.agents.host_exchange import Exchange
from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick
from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.geometry import project_points
from zenswarm.core.health import HealthBeat
from zenswarm.core.presence import link_lease_s
from zenswarm.core.session import SessionOptions, open_session

log = logging.getLogger(__name__)

#: the law's CPU (``law_cpu_s``) is timed on one tick in this many and scaled: a ``thread_time()``
#: call costs 10-30 us on this machine (a system call, no vDSO), and a tick would need six
LAW_CPU_EVERY = 16


#: an agent's stats message is its summary row's fields of these
STATS_FIELDS = tuple(f.name for f in msgspec.structs.fields(wire.AgentStats))
#: the roles whose law is their own (``settings_from``'s law is then the role's name)
NOT_COVERAGE = ("leader-follower", "pursuer", "evader")


@dataclass(frozen=True)
class AgentSettings:
    """The agents' settings (the same for every agent of a host), from the scenario (``settings_from``)."""

    law: str
    kappa: float
    hops: int
    vmax: float | None
    tol: float
    dt_s: float
    lockstep: bool
    max_age_s: float
    round_timeout_s: float
    max_speed_m_s: float
    law_folder: str | None = None   # where a user law's module is looked for (the scenario's folder)


def settings_from(scenario, law: str | None = None, lockstep: bool | None = None, scenario_path=None) -> AgentSettings:
    from zenswarm.agents.user_law import is_user_law

    c, n, s = scenario.control, scenario.network, scenario.sim
    law = law or c.law
    if not is_user_law(law) and law not in NOT_COVERAGE:   # a coverage law: checked (importing its kernels)
        from zenswarm.agents.coverage_step import rounds_for

        rounds_for(law, c.hops)
    return AgentSettings(law, c.kappa, c.hops, c.vmax, max(c.tol, 1e-6), s.dt_s or c.dt,
                         (s.mode == "lockstep") if lockstep is None else lockstep, n.max_age_s,
                         n.round_timeout_s, s.max_wheel_speed_m_s,
                         None if scenario_path is None else str(os.path.dirname(os.path.abspath(scenario_path))))


@dataclass(frozen=True)
class HostSettings:
    ids: tuple[int, ...]
    agent: AgentSettings                    # the law's settings (the same for every hosted agent)
    region_size_m: float                    # side of the batch keys' regions
    restart_agents: bool = False
    faults: tuple[tuple[int, int], ...] = ()   # (id, tick): that agent's law raises once at that tick (tests)


class Host:
    def __init__(self, scenario, opts: SessionOptions, cfg: HostSettings, stepper: Stepper, stop: threading.Event):
        self.scn, self.opts, self.cfg, self.stepper, self.stop = scenario, opts, cfg, stepper, stop
        self.swarm = opts.swarm
        self.domain = scenario.domain_polygon()
        self.n = len(scenario.initial_positions())
        self.agents = {i: HostedAgent(i, law=stepper.fresh(i)) for i in cfg.ids}
        self.faults = dict(cfg.faults)
        self.stats = wire.WireStats()
        self.ages = AgeHistogram()
        self.loop = AgeHistogram()      # frame stamp -> the tick's commands sent: the control loop's latency
        self.density = DensityFollower(scenario.density_field(), self.stats, f"host {os.getpid()}")
        self.exchange = Exchange(self.swarm, self.domain, self.n, cfg.ids, cfg.region_size_m, cfg.agent.max_age_s,
                                 self.stats, self.ages, silence_s=link_lease_s(opts.zenoh_cfg))
        self.chunks, self.live_remote = self.exchange.chunks, self.exchange.live_remote   # (n,) live on other hosts
        self._frame_cv, self._frame, self._last_tick = threading.Condition(), None, -1   # the newest wire.Frame
        self.law_cpu_s = 0.0          # thread CPU in the steppers' laws, not the exchange (sampled: LAW_CPU_EVERY)
        self._exchange_cpu_s, self.ticks = 0.0, 0
        self.last_cmds: dict[int, tuple[float, float]] = {}   # each agent's last command (its stats)
        self.ros2 = None              # a ROS 2 run: the agents' cmd_vel (agents/ros2_commands.py), made in run()

    def _on_frame(self, sample) -> None:
        f = wire.decode(sample.payload, wire.Frame, self.stats)
        if f is None:       # a frame of ragged lists is refused by its decoding (wire.Frame)
            return
        with self._frame_cv:
            if self._frame is None or f.tick > self._frame.tick:
                self._frame = f
                self._frame_cv.notify_all()

    def _exchange(self, k: int, running: list[HostedAgent], ids: np.ndarray, xy: np.ndarray | None, budget: float,
                  rnd: int, a, b, c, expected: np.ndarray) -> np.ndarray:
        """One round (``Tick.exchange``, ``agents/host_exchange.py``), its CPU kept out of the law's."""
        timed = self.ticks % LAW_CPU_EVERY == 0
        cpu0 = time.thread_time() if timed else 0.0
        got = self.exchange.round(k, rnd, ids, np.zeros((len(ids), 2)) if xy is None else xy, a, b, c, expected, budget)
        for ag in running:
            ag.sent += 1
        if timed:
            self._exchange_cpu_s += time.thread_time() - cpu0
        return got

    def _send_commands(self, k: int, ids: np.ndarray, v: np.ndarray) -> None:
        v = np.where(np.isfinite(v).all(axis=1, keepdims=True), v, 0.0)
        now = time.time()
        self.last_cmds.update(zip(ids.tolist(), map(tuple, v.tolist())))
        for lo, hi in self.chunks:
            pick = slice(None) if len(self.chunks) == 1 else (ids >= lo) & (ids <= hi)   # one chunk: all
            if len(self.chunks) == 1 or pick.any():
                payload = wire.CommandBatch(stamp=now, tick=k, lo=lo, hi=hi,
                                            entries=wire.pack(ids[pick], v[pick, 0], v[pick, 1], 0.0))
                self._cmd_pubs[(lo, hi)].put(wire.encode(payload))

    # agents' lives ---------------------------------------------------------------------------------
    def _declare(self, a: HostedAgent) -> None:
        a.token = self.session.liveliness().declare_token(keys.alive(self.swarm, self.stepper.alive_kind, a.id))

    def _fail(self, a: HostedAgent, k: int, tb: str) -> None:
        a.failed, a.failed_tick, a.errors = tb, k, a.errors + 1
        log.error("agent %d (host pid %d) failed at tick %d and stops%s:\n%s", a.id, os.getpid(), k,
                  " (restarting next tick)" if self.cfg.restart_agents else "", tb)
        if a.token is not None:
            a.token.undeclare()
            a.token = None

    def _revive(self, k: int) -> None:
        for a in self.agents.values():
            if a.failed is not None and self.cfg.restart_agents and k > a.failed_tick:
                a.failed, a.law, a.restarts = None, self.stepper.fresh(a.id), a.restarts + 1
                self._declare(a)
                log.warning("agent %d restarted (restart %d)", a.id, a.restarts)

    def _inject_faults(self, k: int, running: list[HostedAgent]) -> list[HostedAgent]:
        """The test hook (``HostSettings.faults``): an agent whose fault is due fails as if its law had raised."""
        for a in running:
            if self.faults.get(a.id) is not None and k >= self.faults[a.id]:
                del self.faults[a.id]
                try:
                    raise RuntimeError(f"injected fault in agent {a.id}'s law at tick {k}")
                except RuntimeError:
                    self._fail(a, k, traceback.format_exc())
        return [a for a in running if a.failed is None]

    # main loop -------------------------------------------------------------------------------------
    def run(self) -> dict:
        import zenoh

        if self.stepper.kernels:
            from zenswarm.coverage.compiled import load_kernels

            load_kernels("host")
        sw = self.swarm
        self.session = session = open_session(self.opts, role="client")
        try:
            robots = self.stepper.agent_keys     # False: no robot's keys at all (the evader: stepper.py)
            self._held = [session.declare_subscriber(keys.sim_frame(sw), self._on_frame),   # closed with the session
                          *self.exchange.open(session), self.density.follow(session, sw)] if robots else []
            self._cmd_pubs = {c: session.declare_publisher(keys.cmd_batch(sw, *c),
                                                           congestion_control=zenoh.CongestionControl.DROP)
                              for c in self.chunks} if robots else {}
            self._held += self.stepper.start(self) or []
            # the fleet's health: one robot's agent, a host, or the stepper's own role
            role = self.stepper.health_role or ("agent" if len(self.agents) == 1 else "host")
            self._held.append(HealthBeat(session, self.opts, role, self.cfg.ids if robots else (), self._health).start())
            if self.scn.ros2.enabled and robots:   # rosbags' types: 0.1-0.2 s of CPU to import, only in a ROS 2 run
                from zenswarm.agents.ros2_commands import HostRos2

                # before the agents say they are alive: the sim starts the world once all are, and
                # an import within the first ticks would make them late (and miss their cmd_vel)
                self.ros2 = HostRos2(session, self.scn, self.cfg.ids, self.cfg.agent.dt_s)
            for a in self.agents.values() if robots else ():
                a.stats_pub = session.declare_publisher(keys.agent_stats(sw, a.id))
                self._declare(a)
            log.info("host up (pid %d, %d %s agents %s, law %s)", os.getpid(), len(self.agents), self.stepper.role,
                     ",".join(f"{lo}-{hi}" for lo, hi in self.chunks), self.cfg.agent.law)
            last_stats = 0.0
            # one stats message per agent per second at K <= 50; beyond, fewer (a put costs a host
            # 0.1-0.5 ms here, and 500 a second would be a quarter of its core)
            stats_every = max(1.0, len(self.agents) / 50)
            period, next_tick = self.stepper.period_s, time.monotonic()
            while not self.stop.is_set() and not self.stepper.done:
                if period is None:
                    frame = self._next_frame(0.2)
                    if frame is not None:
                        self._tick(frame.tick, frame.t_s, frame)
                else:   # clock-driven: ticks at the stepper's period, none skipped to catch up
                    self.stop.wait(max(0.0, next_tick - time.monotonic()))
                    next_tick = max(next_tick + period, time.monotonic())
                    self._tick(self.ticks, time.monotonic(), None)
                if time.monotonic() - last_stats >= stats_every:
                    last_stats = time.monotonic()
                    self._publish_stats()
            self._publish_stats()
            # closing the session drops every token and subscription at once: undeclaring 500
            # tokens one by one outlasted the launcher's 5 s grace at load 12 (no summary then)
            return self.summary()
        finally:
            session.close()

    def _next_frame(self, timeout: float) -> wire.Frame | None:
        with self._frame_cv:
            self._frame_cv.wait_for(lambda: self._frame is not None and self._frame.tick > self._last_tick, timeout)
            f = self._frame
        if f is None or f.tick <= self._last_tick:
            return None
        self._last_tick = f.tick
        return f

    def _positions(self, f: wire.Frame, ids: list[int]) -> np.ndarray:
        if len(f.ids) == self.n and f.ids[-1] == self.n - 1 and f.ids[0] == 0:
            idx = ids
        else:
            where = {j: n for n, j in enumerate(f.ids)}
            idx = [where[i] for i in ids]
        return project_points(self.domain, [(f.x_m[i], f.y_m[i]) for i in idx])

    def _tick(self, k: int, t: float, frame: wire.Frame | None) -> None:
        cfg = self.cfg.agent
        self.exchange.tick_now = k
        t0 = time.monotonic()
        self.exchange.pump()
        self._revive(k)
        # a ROS 2 robot without a recent pose is out of the frame: its agent sits out (docs/ros2.md)
        present = set(frame.ids) if frame is not None and len(frame.ids) < self.n else None
        running = self._inject_faults(k, [a for a in self.agents.values()
                                          if a.failed is None and (present is None or a.id in present)])
        if not running:
            return
        ids = np.array([a.id for a in running])
        xy = None if frame is None else self._positions(frame, ids.tolist())
        budget = cfg.round_timeout_s if cfg.lockstep else 0.6 * cfg.dt_s / (self.stepper.rounds + 1)
        tick = Tick(k, t, ids, xy, frame, partial(self._exchange, k, running, ids, xy, budget))
        timed = self.ticks % LAW_CPU_EVERY == 0
        cpu0, ex0 = (time.thread_time() if timed else 0.0), self._exchange_cpu_s
        try:
            st: Step = self.stepper.step(tick, running)
        except Exception:  # noqa: BLE001 - a failure of the shared step stops every agent of the call alike
            tb = traceback.format_exc()
            for a in running:
                self._fail(a, k, tb)
            return
        finally:
            if timed:
                self.law_cpu_s += LAW_CPU_EVERY * (time.thread_time() - cpu0 - (self._exchange_cpu_s - ex0))
        for a in running:
            if a.id in st.failed:
                self._fail(a, k, st.failed[a.id])
        if st.v is not None:
            self._send_commands(k, ids, np.asarray(st.v, dtype=float).reshape(-1, 2))
            if self.ros2 is not None and frame is not None:
                self.ros2.publish(k, ids.tolist(), np.asarray(st.v, dtype=float).reshape(-1, 2), frame)
        if frame is not None:
            self.loop.add(wire.age_s(frame))
        self.exchange.box.prune(k)
        for a in running:
            if a.failed is None:
                a.ticks += 1
                a.tick_times.append(t0)
        self.ticks += 1
        if st.listen is not None and xy is not None:
            self.exchange.maybe_resubscribe(xy, np.asarray(st.listen, dtype=float))

    # stats -----------------------------------------------------------------------------------------
    def agent_row(self, a: HostedAgent) -> dict:
        return {"id": a.id, "pid": os.getpid(), "ticks": a.ticks, "sent": a.sent, "received": a.received,
                "dropped_malformed": self.stats.malformed, "dropped_stale": self.stats.stale, "late": self.exchange.late,
                "age_p50_ms": self.ages.percentile_ms(50), "age_p99_ms": self.ages.percentile_ms(99),
                "rate_hz": a.rate_hz(), "centroid_error_m": 0.0, "neighbors": [],
                "regions": self.exchange.regions_heard(), "errors": a.errors, "restarts_in_host": a.restarts,
                "density_version": max(self.density.densities), "density_updates": self.density.updates,
                "failed": a.failed.strip().splitlines()[-1] if a.failed else None, **self.stepper.row(a)}

    def _health(self) -> dict:
        """The host's row of the fleet's health: its slowest agent's rate, its ages, its drops."""
        live = [a for a in list(self.agents.values()) if a.failed is None]
        return {"rate_hz": min((a.rate_hz() for a in live), default=0.0), "age_p99_ms": self.ages.percentile_ms(99),
                "drops": self.stats.malformed + self.stats.stale, "restarts": sum(a.restarts for a in live)}

    def summary(self) -> dict:
        if not self.stepper.agent_keys:      # no robot's: its role's keys, and the loop's own counters
            return {"pid": os.getpid(), "role": self.stepper.role, "ticks": self.ticks, "law_cpu_s": self.law_cpu_s,
                    **self.stepper.summary()}
        return {"pid": os.getpid(), "ids": list(self.cfg.ids), "role": self.stepper.role, "ticks": self.ticks,
                "batches_sent": self.exchange.batches_sent, "batches_received": self.exchange.batches_received, "late": self.exchange.late,
                "law_cpu_s": self.law_cpu_s, "ros2_cpu_s": getattr(self.ros2, "cpu_s", 0.0),
                "loop_p50_ms": self.loop.percentile_ms(50), "loop_p99_ms": self.loop.percentile_ms(99),
                "regions_heard": self.exchange.regions_heard(),
                "dropped": dict(self.stats.by_reason), "agents": [self.agent_row(a) for a in self.agents.values()],
                **self.stepper.summary()}

    def _publish_stats(self) -> None:
        now = time.time()
        for a in self.agents.values():
            if a.failed is not None or a.stats_pub is None:
                continue
            vx, vy = self.last_cmds.get(a.id, (0.0, 0.0))
            row = {**self.agent_row(a), "cmd_vx_m_s": vx, "cmd_vy_m_s": vy}
            row["neighbors"] = row["neighbors"][:64]
            a.stats_pub.put(wire.encode(wire.AgentStats(stamp=now, **{f: row[f] for f in STATS_FIELDS if f in row})))


def stepper_for(role: str, scenario, cfg: AgentSettings, scenario_path=None, ids=()) -> Stepper:
    """The stepper of a role: coverage (the scenario's law, or a user-written one), leader-follower,
    the pursuers ``ids`` or the evader/referee."""
    if role == "pursuer":
        from zenswarm.agents.pursuer import PursuerStepper

        return PursuerStepper(scenario, ids)
    if role == "evader":
        from zenswarm.agents.evader import EvaderStepper

        return EvaderStepper(scenario)
    if role == "leader-follower":
        from zenswarm.agents.leader_follower import LeaderFollowerStepper
        from zenswarm.hsi.settings import load_leader_follower

        return LeaderFollowerStepper(scenario, load_leader_follower(scenario_path), cfg)
    from zenswarm.agents.user_law import UserLawStepper, is_user_law

    if is_user_law(cfg.law):
        return UserLawStepper(scenario, cfg)
    from zenswarm.agents.coverage_step import CoverageStepper

    return CoverageStepper(scenario, cfg)
