"""The coverage agent process: a thin loop around ``zenswarm.coverage`` and ``agents.coverage_step``.

Per sim tick k (driven by the robot's own mocap pose): publish the position (round 0); wait for
the live agents expected near it or the round timeout; compute the cell and local quantities from
what was heard; publish z^(0) = e_i and, for each of the law's rounds, wait for the cell
neighbours' z and take one Horner step (TVD-D1 has one round, k-hop k); publish the saturated
command. Exchange messages wait in Zenoh ring buffers and are decoded and validated on the
agent's own thread while it waits for a round (``Mailbox``); the pose, liveliness and density
arrive by callbacks. Liveliness tells who is alive; a dead neighbour is simply not waited for.

``network.exchange`` says who hears what: "all" (default) broadcasts everything, "addressed" sends
each message only to the agents that need it (``agents/addressing.py``), "regions" publishes under
region keys and subscribes to the regions near the agent (``agents/regions.py``).

A user-written law (``control.law = "package.module:function"``, ``agents/user_law.py``) takes the
positions heard in round 0 and returns the command: no cell, no further rounds (``_user_command``).
Having no cell radius to listen within, such an agent waits for, and so hears, every live agent.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from zenswarm.agents.addressing import Heard, broadcast_due, state_recipients, waiting_for
from zenswarm.agents.coverage_step import (
    cell_radius,
    command,
    expected_senders,
    first_vector,
    listen_radius,
    next_vector,
    rounds_for,
    with_stand_ins,
)
from zenswarm.agents.densities import DensityFollower
from zenswarm.agents.mailbox import Mailbox
from zenswarm.agents.regions import RegionGrid
from zenswarm.agents.user_law import LawInput, call_law, is_user_law, load_law
from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import plausible_position, project_into, project_points
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.coverage.compiled import load_kernels
from zenswarm.coverage.integrals import local_quantities

log = logging.getLogger(__name__)

#: exchange samples held per subscription between drains (a tick brings at most ~2 per agent)
RING_CAPACITY = 4096


@dataclass(frozen=True)
class AgentSettings:
    id: int
    law: str
    kappa: float
    hops: int
    vmax: float | None
    tol: float
    dt_s: float
    lockstep: bool
    exchange: str               # "all", "addressed" (agents/addressing.py) or "regions" (agents/regions.py)
    broadcast_every: int
    region_size_m: float
    max_age_s: float
    round_timeout_s: float
    max_speed_m_s: float
    law_folder: str | None = None   # where a user law's module is looked for (the scenario's folder)


def settings_from(scenario, agent_id: int, law: str | None = None, exchange: str | None = None,
                  lockstep: bool | None = None, scenario_path=None) -> AgentSettings:
    c, n, s = scenario.control, scenario.network, scenario.sim
    n_agents = len(scenario.initial_positions())
    if not 0 <= agent_id < n_agents:
        raise ZenswarmError(f"--id must be in 0..{n_agents - 1} for this scenario, got {agent_id}")
    law = law or c.law
    if not is_user_law(law):
        rounds_for(law, c.hops)
    dt = s.dt_s or c.dt
    return AgentSettings(agent_id, law, c.kappa, c.hops, c.vmax, max(c.tol, 1e-6), dt,
                         (s.mode == "lockstep") if lockstep is None else lockstep,
                         exchange or n.exchange, n.broadcast_every, n.region_size_m, n.max_age_s,
                         n.round_timeout_s, s.max_wheel_speed_m_s,
                         None if scenario_path is None else str(os.path.dirname(os.path.abspath(scenario_path))))


class Agent:
    def __init__(self, scenario, opts: SessionOptions, cfg: AgentSettings, stop: threading.Event):
        self.scn, self.opts, self.cfg, self.stop = scenario, opts, cfg, stop
        self.domain = scenario.domain_polygon()
        self.grid = RegionGrid.for_domain(self.domain, cfg.region_size_m)
        # a user law is imported here, before any session opens: a missing one is a one-line error
        self.user_law = load_law(cfg.law, cfg.law_folder) if is_user_law(cfg.law) else None
        self.rounds = 0 if self.user_law is not None else rounds_for(cfg.law, cfg.hops)
        self.n_agents = len(scenario.initial_positions())
        self.box = Mailbox(self._pump)
        self._rings: list = []                        # exchange subscribers, drained by _pump
        self._routes: dict[str, tuple[str | None, int | None]] = {}   # key -> (kind, sender id)
        self.stats = wire.WireStats()
        self.ages = AgeHistogram()
        self.alive: set[int] = set()
        self.last_position: dict[int, tuple[float, float]] = {}
        self.heard_at: dict[int, int] = {}     # the tick of each last_position
        self.heard: dict[int, Heard] = {}            # latest state from each agent (addressed exchange)
        self._seen_alive: set[int] = set()
        self._law_to: set[int] = set()
        self._pubs: dict[tuple[str, int], object] = {}
        self.radius: float | None = None
        self.regions: set[tuple[int, int]] = set()
        self._subs: dict[object, list] = {}
        self._sub_lock = threading.Lock()
        self._resubscribing = threading.Event()
        self._pose_cv = threading.Condition()
        self._pose: wire.Pose | None = None
        self.density = DensityFollower(scenario.density_field(), self.stats, f"agent {cfg.id}")
        self._lock = threading.Lock()
        self.sent = 0
        self.late = 0                                 # exchange messages read after their tick
        self._tick_now = -1                           # the tick in progress, or the last one
        self.ticks = 0
        self.tick_times: deque[float] = deque(maxlen=100)
        self.centroid_error = 0.0
        self.cell_mass, self.last_cmd = 0.0, (0.0, 0.0)   # the console's robot details
        self.neighbors: tuple[int, ...] = ()
        self.errors = 0

    # callbacks ------------------------------------------------------------------------------------------
    def _on_pose(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.Pose, self.stats)
        if msg is None or msg.id != self.cfg.id:
            return
        with self._pose_cv:
            if self._pose is None or msg.tick > self._pose.tick:
                self._pose = msg
                self._pose_cv.notify_all()

    def _fresh(self, sender: int | None, msg) -> float | None:
        """The message's age if it is from the agent its key names, a robot of this scenario, and
        not stale; None (counted) otherwise."""
        if sender != msg.id:
            self.stats.drop("key-mismatch", f"agent/{sender}/... carries id {msg.id}")
            return None
        if msg.id >= self.n_agents:
            self.stats.drop("unknown-id", f"id {msg.id} is not a robot of this scenario")
            return None
        age = wire.age_s(msg)
        if age > self.cfg.max_age_s:
            self.stats.drop("stale", f"{type(msg).__name__} from {msg.id} aged {age:.3f} s")
            return None
        return age

    def _usable(self, msg, age: float) -> bool:
        """A message for a tick already over (a non-neighbour's law vector, a straggler) is counted
        as late, not aged: it waited in the ring for this agent's next tick, not on the network."""
        if msg.tick < self._tick_now:
            self.late += 1
            return False
        self.ages.add(age)
        return True

    def _on_state(self, payload, sender: int | None) -> None:
        msg = wire.decode(payload, wire.AgentState, self.stats)
        if msg is None or msg.id == self.cfg.id or (age := self._fresh(sender, msg)) is None:
            return
        if not plausible_position(self.domain, msg.x_m, msg.y_m):
            self.stats.drop("out-of-domain", f"agent {msg.id} reports ({msg.x_m:.6g}, {msg.y_m:.6g})")
            return
        h = self.heard.get(msg.id)
        if self.cfg.exchange == "addressed" and (h is None or msg.tick >= h.tick):
            self.heard[msg.id] = Heard(msg.tick, msg.x_m, msg.y_m, msg.cell_radius_m, self.ticks)
        if self._usable(msg, age):
            self.box.put(msg.tick, 0, msg.id, (msg.x_m, msg.y_m))

    def _on_law(self, payload, sender: int | None) -> None:
        msg = wire.decode(payload, wire.LawMsg, self.stats)
        if (msg is not None and msg.id != self.cfg.id and msg.round >= 1
                and (age := self._fresh(sender, msg)) is not None and self._usable(msg, age)):
            self.box.put(msg.tick, msg.round, msg.id, (msg.zx_m_s, msg.zy_m_s))

    def _on_alive(self, sample) -> None:
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn is None or not kn[1].isdigit():
            return
        with self._lock:
            (self.alive.add if sample.kind == zenoh.SampleKind.PUT else self.alive.discard)(int(kn[1]))

    def density_at(self, t: float) -> Density:
        return self.density.at(t)

    # exchange subscriptions ------------------------------------------------------------------------------
    def _pump(self) -> None:
        """Handle every exchange sample waiting in the ring buffers, on the agent's own thread."""
        for sub in self._rings:
            try:
                while (sample := sub.try_recv()) is not None:
                    self._on_exchange(sample)
            except Exception as exc:  # noqa: BLE001 - a region subscription undeclared under us
                log.debug("exchange drain: %s", exc)

    def _exchange_subscriber(self, key: str):
        """A subscriber whose samples wait in a Zenoh ring buffer (oldest dropped past RING_CAPACITY)."""
        import zenoh

        return self.session.declare_subscriber(key, zenoh.handlers.RingChannel(RING_CAPACITY),
                                               allowed_origin=zenoh.Locality.REMOTE)

    def _on_exchange(self, sample) -> None:
        key = str(sample.key_expr)
        route = self._routes.get(key)
        if route is None:      # a key seen for the first time: parse it once (an agent hears ~100 keys)
            route = (keys.exchange_kind(key), keys.agent_id_of(key))
            if len(self._routes) < 4096:
                self._routes[key] = route
        kind, sender = route
        if kind == "state":
            self._on_state(sample.payload, sender)
        elif kind == "law":
            self._on_law(sample.payload, sender)
        else:
            self.stats.drop("unexpected-key", key)

    def _resubscribe(self, wanted: set) -> None:
        try:
            with self._sub_lock:
                self._set_regions(wanted)
        except Exception as exc:  # noqa: BLE001 - the session may be closing under us
            log.debug("resubscribe failed: %s", exc)
        finally:
            self._resubscribing.clear()

    def _set_regions(self, wanted: set) -> None:
        """One subscription per region (state and law together); one wildcard when all are wanted."""
        if self.cfg.exchange != "regions" or wanted >= self.grid.all():
            wanted = {None}
        for r in set(self._subs) - wanted:
            for sub in self._subs.pop(r):
                sub.undeclare()
        for r in wanted - set(self._subs):
            self._subs[r] = [self._exchange_subscriber(keys.agent_exchange_sub(self.opts.swarm, r))]
        self._rings = [sub for subs in self._subs.values() for sub in subs]   # one assignment: the pump sees old or new
        self.regions = {r for r in self._subs if r is not None} or self.grid.all()

    # main loop ------------------------------------------------------------------------------------------------
    def run(self) -> dict:
        sw, me = self.opts.swarm, self.cfg.id
        if self.user_law is None:
            load_kernels("agent")
        self.session = session = open_session(self.opts, role="client")
        try:
            subs = [
                session.declare_subscriber(keys.sim_pose(sw, me), self._on_pose),
                session.liveliness().declare_subscriber(keys.alive(sw, "agent"), self._on_alive, history=True),
            ]
            if self.cfg.exchange == "addressed":   # two subscriptions for life: broadcasts and mine
                self._rings = [self._exchange_subscriber(key)
                               for key in (keys.agent_state_sub(sw), keys.agent_exchange_to_sub(sw, me))]
                subs += self._rings
            else:
                self._set_regions(self.grid.all())
            subs.append(self.density.follow(session, sw))  # late joiners get the holder's retained states
            self.cmd_pub = session.declare_publisher(keys.agent_cmd(sw, me))
            self.stats_pub = session.declare_publisher(keys.agent_stats(sw, me))
            token = session.liveliness().declare_token(keys.alive(sw, "agent", me))
            subs.append(HealthBeat(session, self.opts, "agent", [me], self._health).start())
            log.info("agent %d up (pid %d, law %s)", me, os.getpid(), self.cfg.law)
            last_stats = 0.0
            while not self.stop.is_set():
                pose = self._next_pose(0.2)
                if pose is not None:
                    self._tick(pose)
                if time.monotonic() - last_stats >= 1.0:
                    last_stats = time.monotonic()
                    self._publish_stats()
            self._publish_stats()
            token.undeclare()
            for sub in subs:
                sub.undeclare()
            return self.summary()
        finally:
            session.close()

    def _next_pose(self, timeout: float) -> wire.Pose | None:
        with self._pose_cv:
            last = self._last_tick if hasattr(self, "_last_tick") else -1
            self._pose_cv.wait_for(lambda: self._pose is not None and self._pose.tick > last, timeout)
            pose = self._pose
        if pose is None or pose.tick <= last:
            return None
        self._last_tick = pose.tick
        return pose

    def _put(self, key: str, msg) -> None:
        self.session.put(key, wire.encode(wire.stamped(msg)))
        self.sent += 1

    def _send_to(self, kind: str, recipients, msg) -> None:
        """One message per recipient through a declared publisher each (cached routes, no wildcards)."""
        payload = wire.encode(wire.stamped(msg))
        for j in recipients:
            pub = self._pubs.get((kind, j))
            if pub is None:
                pub = self._pubs[(kind, j)] = self.session.declare_publisher(
                    keys.agent_exchange_to(self.opts.swarm, self.cfg.id, kind, j))
            pub.put(payload)
        self.sent += len(recipients)

    def _tick(self, pose: wire.Pose) -> None:
        cfg, sw, k = self.cfg, self.opts.swarm, pose.tick
        self._tick_now = k
        t0 = time.monotonic()
        budget = cfg.round_timeout_s if cfg.lockstep else 0.6 * cfg.dt_s / (self.rounds + 1)
        self._pump()   # what arrived since the last tick: states heard, joins
        p = project_into(self.domain, np.array([pose.x_m, pose.y_m]))
        region = self.grid.region_of(p)
        with self._lock:
            alive = set(self.alive) - {cfg.id}
        step = cfg.max_speed_m_s * cfg.dt_s
        need = None if self.radius is None else listen_radius(self.radius, step)
        state = wire.AgentState(tick=k, id=cfg.id, x_m=float(p[0]), y_m=float(p[1]), cell_radius_m=self.radius or 0.0)
        if cfg.exchange == "addressed":
            known = dict(self.heard)
            joined, self._seen_alive = bool(alive - self._seen_alive), alive
            if need is None or joined or broadcast_due(cfg.id, k, cfg.broadcast_every):
                self._put(keys.agent_state(sw, cfg.id, region), state)
            elif to := state_recipients(p, k, known, alive, step):
                self._send_to("state", to, state)
            expected = (expected_senders(cfg.id, alive, self.last_position, p, need) if need is None
                        else waiting_for(self.ticks, known, alive, p, need, cfg.broadcast_every))
        else:
            self._put(keys.agent_state(sw, cfg.id, region), state)
            expected = expected_senders(cfg.id, alive, self.last_position, p, need)
        got = self.box.wait_for(k, 0, expected, budget)
        ids = [j for j in got if j in alive]
        for j in ids:
            self.last_position[j] = got[j]
            self.heard_at[j] = k
        for j in set(self.last_position) - alive:
            del self.last_position[j]
        got = with_stand_ins(got, expected, self.last_position, self.heard_at, k)
        ids = [j for j in got if j in alive]
        for j in set(self.heard) - alive:
            self.heard.pop(j, None)
        # senders project their own positions; this only guards against one that does not
        pts = project_points(self.domain, [got[j] for j in ids]) if ids else np.empty((0, 2))
        keep = np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]) > 1e-9
        neighbors = {j: pts[n] for n, j in enumerate(ids) if keep[n]}
        if self.user_law is not None:
            vx, vy = self._user_command(pose, p, neighbors)
            self._put(keys.agent_cmd(sw, cfg.id), wire.Command(tick=k, id=cfg.id, vx_m_s=vx, vy_m_s=vy))
            self.box.prune(k)
            self.ticks += 1
            self.tick_times.append(t0)
            return
        try:
            q = local_quantities(self.domain, p, neighbors, self.density_at(pose.t_s), pose.t_s, cfg.tol)
        except (ZenswarmError, ValueError, FloatingPointError) as exc:
            self.errors += 1
            log.warning("agent %d tick %d: %s; holding still", cfg.id, k, exc)
            self._put(keys.agent_cmd(sw, cfg.id), wire.Command(tick=k, id=cfg.id, vx_m_s=0.0, vy_m_s=0.0))
            return
        self.radius = cell_radius(q)
        self.centroid_error = float(np.hypot(*(q.centroid - p)))
        self.cell_mass = float(q.mass)
        self.neighbors = tuple(sorted(q.dcdp))
        e = first_vector(cfg.law, q, p, cfg.kappa)
        z = e
        law_to = (set(q.dcdp) | self._law_to) & alive      # this tick's face neighbours and the last's
        self._law_to = set(q.dcdp)
        for rnd in range(1, self.rounds + 1):
            msg = wire.LawMsg(tick=k, id=cfg.id, round=rnd, zx_m_s=float(z[0]), zy_m_s=float(z[1]))
            if cfg.exchange != "addressed":
                self._put(keys.agent_law(sw, cfg.id, region), msg)
            elif law_to:
                self._send_to("law", law_to, msg)
            zs = self.box.wait_for(k, rnd, set(q.dcdp) & alive, budget)
            z = next_vector(q, e, z, zs)
        vx, vy = command(z, cfg.vmax)
        if not (math.isfinite(vx) and math.isfinite(vy)):
            vx = vy = 0.0
        self._put(keys.agent_cmd(sw, cfg.id), wire.Command(tick=k, id=cfg.id, vx_m_s=vx, vy_m_s=vy))
        self.last_cmd = (vx, vy)
        self.box.prune(k)
        if cfg.exchange == "regions":
            # subscription churn costs router work: widen at once to 1.5x what is needed, shrink only
            # when what is needed has fallen to half of what is held
            need = listen_radius(self.radius, step) + step
            wanted = self.grid.regions_in_disk(p, need)
            if (not wanted <= self.regions or 2 * len(wanted) <= len(self.regions)) and not self._resubscribing.is_set():
                self._resubscribing.set()  # declaring subscribers blocks: do it off the tick's path
                threading.Thread(target=self._resubscribe, args=(self.grid.regions_in_disk(p, 1.5 * need),),
                                 daemon=True).start()
        self.ticks += 1
        self.tick_times.append(t0)

    def _user_command(self, pose: wire.Pose, p: np.ndarray, neighbors: dict) -> tuple[float, float]:
        """The user law's saturated velocity for this tick. Whatever goes wrong in it (an exception, a
        bad return value) is contained: logged with its traceback (the first few times), counted in
        ``errors``, and the robot holds still this tick; the agent keeps running."""
        inp = LawInput.of(self.cfg.id, pose.t_s, self.cfg.dt_s, p, neighbors, self.density_at(pose.t_s), self.domain)
        try:
            return command(call_law(self.cfg.law, self.user_law, inp), self.cfg.vmax)
        except Exception:  # noqa: BLE001 - the user's code may raise anything
            self.errors += 1
            if self.errors <= 3:
                log.exception("agent %d tick %d: law %s failed; holding still%s", self.cfg.id, pose.tick,
                              self.cfg.law, " (further failures are only counted)" if self.errors == 3 else "")
            return 0.0, 0.0

    def summary(self) -> dict:
        times = list(self.tick_times)
        rate = (len(times) - 1) / (times[-1] - times[0]) if len(times) > 1 and times[-1] > times[0] else 0.0
        return {"id": self.cfg.id, "pid": os.getpid(), "ticks": self.ticks, "sent": self.sent,
                "received": self.stats.received, "dropped_malformed": self.stats.malformed,
                "dropped_stale": self.stats.stale, "late": self.late, "age_p50_ms": self.ages.percentile_ms(50),
                "age_p99_ms": self.ages.percentile_ms(99), "rate_hz": rate, "centroid_error_m": self.centroid_error,
                "neighbors": list(self.neighbors), "regions": len(self.regions), "errors": self.errors,
                "density_version": max(self.density.densities), "density_updates": self.density.updates}

    def _health(self) -> dict:
        s = self.summary()
        return {"rate_hz": s["rate_hz"], "age_p99_ms": s["age_p99_ms"], "drops": s["dropped_malformed"] + s["dropped_stale"]}

    def _publish_stats(self) -> None:
        s = self.summary()
        msg = wire.AgentStats(id=s["id"], pid=s["pid"], ticks=s["ticks"], sent=s["sent"], received=s["received"],
                              dropped_malformed=s["dropped_malformed"], dropped_stale=s["dropped_stale"],
                              age_p50_ms=s["age_p50_ms"], age_p99_ms=s["age_p99_ms"], rate_hz=s["rate_hz"],
                              centroid_error_m=s["centroid_error_m"], neighbors=s["neighbors"],
                              density_version=s["density_version"], density_updates=s["density_updates"],
                              cell_mass=self.cell_mass, cmd_vx_m_s=self.last_cmd[0], cmd_vy_m_s=self.last_cmd[1])
        self.stats_pub.put(wire.encode(wire.stamped(msg)))
