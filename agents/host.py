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
``stepper.step`` for all running agents. Inside it, each ``tick.exchange`` round is one
``ExchangeBatch`` per (region, contiguous id chunk) the host's agents occupy, on
``batch/<region>/<lo>-<hi>`` (round 0 carries positions: entries outside the domain are dropped), and a wait (``0.6 dt / (rounds + 1)`` in real time, at most
``network.round_timeout_s`` in lockstep) for the live remote robots the stepper expects. Then one
``CommandBatch`` per id chunk on ``cmds/<lo>-<hi>``.

The host subscribes to the batch regions that meet its agents' listen disks (``Step.listen``,
widened to 1.5x at once, shrunk only when the need falls to half; at first and while any agent
listens everywhere: all), so at a thousand robots a host hears only its neighbourhood. Entries are
decoded as arrays (``wire.unpack``: out-of-range and non-finite entries dropped and counted).

An exception in one agent's law is contained (``Step.failed``): its traceback goes to the host's
log, its token is undeclared (the neighbours re-tile around it, as if its process had died) and it
stops; with ``restart_agents`` it starts again, fresh, on the next tick.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import traceback
from dataclasses import dataclass
from functools import partial

import numpy as np

from zenswarm.agents.batchbox import BatchBox
from zenswarm.agents.densities import DensityFollower
from zenswarm.agents.ros2_commands import HostRos2, frame_headings
from zenswarm.agents.stepper import HostedAgent, Step, Stepper, Tick
from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.clock_offset import ClockOffsets
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import REPORTED_POSITION_TOL_M, project_points
from zenswarm.core.health import HealthBeat
from zenswarm.core.presence import Presence, link_lease_s
from zenswarm.core.session import SessionOptions, open_session

log = logging.getLogger(__name__)

#: exchange samples held per region subscription between drains (a tick brings a few per host)
RING_CAPACITY = 4096
#: the law's CPU (``law_cpu_s``) is timed on one tick in this many and scaled: a ``thread_time()``
#: call costs 10-30 us on this machine (a system call, no vDSO), and a tick would need six
LAW_CPU_EVERY = 16
#: "auto" batch regions: up to this many hosts hear each other whole (``batch_region_side``)
LOCALISE_ABOVE_HOSTS = 50


def parse_ids(text: str, n: int) -> tuple[int, ...]:
    """``"0-3,7"`` -> (0, 1, 2, 3, 7); every id must be a robot of the scenario (0..n-1).

    >>> parse_ids("0-3,7", 10), parse_ids("5", 10)
    ((0, 1, 2, 3, 7), (5,))
    >>> parse_ids("3-12", 10)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --ids 3-12: ids must be in 0..9 for this scenario
    """
    out: set[int] = set()
    try:
        for part in str(text).split(","):
            lo, _, hi = part.strip().partition("-")
            a, b = int(lo), int(hi or lo)
            if a > b:
                raise ValueError
            out.update(range(a, b + 1))
    except ValueError:
        raise ZenswarmError(f"--ids takes ranges and lists like 0-9,12, got {text!r}") from None
    if not out or min(out) < 0 or max(out) >= n:
        raise ZenswarmError(f"--ids {text}: ids must be in 0..{n - 1} for this scenario")
    return tuple(sorted(out))


def batch_region_side(setting, domain, n: int, k: int) -> float:
    """The batch keys' region side: a number as given, or "auto".

    "auto" is one region (no localisation) while there are at most ``LOCALISE_ABOVE_HOSTS`` hosts,
    else about one host's share of the domain, sqrt(area K / N). Localising pays only when hosts
    are many: each region change declares and undeclares subscriptions that every session hears
    of, and hosts of one robot localised at N = 12 and 25 ran at a quarter to an eighth of the
    rate of hearing everyone (docs/runtime.md); at N = 200, K = 25 (8 hosts) 1 m regions gave 3.1
    messages per agent-tick, one region 0.56.

    >>> batch_region_side("auto", [[0, 0], [10, 0], [10, 10], [0, 10]], 1000, 10)   # 100 hosts: sqrt(100 * 10 / 1000)
    1.0
    >>> batch_region_side("auto", [[0, 0], [10, 0], [10, 10], [0, 10]], 25, 1), batch_region_side(2.0, None, 1000, 100)
    (inf, 2.0)
    """
    if setting != "auto":
        return float(setting)
    if -(-n // max(k, 1)) <= LOCALISE_ABOVE_HOSTS:
        return math.inf
    poly = np.asarray(domain, dtype=float)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return math.sqrt(area * k / max(n, 1))


@dataclass(frozen=True)
class RegionGrid:
    """Square regions of side ``size`` over the domain's bounding box (the batch keys' ``<r>``).

    >>> g = RegionGrid.for_domain([[0, 0], [1, 0], [1, 1], [0, 1]], 0.3)
    >>> g.shape, g.of(np.array([[0.1, 0.95], [1.0, 0.0]])).tolist(), g.boxes()[-1].round(6).tolist()
    ((4, 4), [[0, 3], [3, 0]], [0.9, 0.9, 1.0, 1.0])
    """

    lo: tuple[float, float]
    hi: tuple[float, float]
    size: float

    @staticmethod
    def for_domain(polygon, size: float) -> RegionGrid:
        poly = np.asarray(polygon, dtype=float)
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        return RegionGrid((float(lo[0]), float(lo[1])), (float(hi[0]), float(hi[1])), float(size))

    @property
    def shape(self) -> tuple[int, int]:
        return (max(1, math.ceil((self.hi[0] - self.lo[0]) / self.size - 1e-9)),
                max(1, math.ceil((self.hi[1] - self.lo[1]) / self.size - 1e-9)))

    def regions(self) -> list[tuple[int, int]]:
        nx, ny = self.shape
        return [(i, j) for i in range(nx) for j in range(ny)]

    def of(self, xy: np.ndarray) -> np.ndarray:
        """(M, 2) region indices of the points ``xy`` (clipped to the grid)."""
        g = np.floor((np.asarray(xy, float).reshape(-1, 2) - self.lo) / self.size).astype(int)
        return np.clip(g, 0, np.array(self.shape) - 1)

    def boxes(self) -> np.ndarray:
        """(M, 4) x0, y0, x1, y1 of each region, in ``regions()`` order (the last row and column end at ``hi``)."""
        r = np.array(self.regions(), dtype=float)
        nx, ny = self.shape
        size = min(self.size, np.finfo(float).max)      # one infinite region: 0 * inf is nan
        x0, y0 = self.lo[0] + r[:, 0] * size, self.lo[1] + r[:, 1] * size
        x1 = np.where(r[:, 0] == nx - 1, self.hi[0], x0 + size)
        y1 = np.where(r[:, 1] == ny - 1, self.hi[1], y0 + size)
        return np.stack([x0, y0, x1, y1], axis=1)


def half_planes(poly: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """(m, 2) inward unit normals and (m,) offsets of a CCW convex polygon's edges, moved out by
    ``tol``: q lies inside (within tol) iff ``normal @ q >= offset`` for every edge, as
    ``core.geometry.inside_convex`` says, in one product for a whole batch.

    >>> normal, offset = half_planes(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float), 1e-3)
    >>> (np.array([[0.5, 1.0005], [0.5, 1.1]]) @ normal.T >= offset).all(axis=1).tolist()
    [True, False]
    """
    e = np.roll(poly, -1, axis=0) - poly
    normal = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.hypot(e[:, 0], e[:, 1])[:, None]
    return normal, (normal * poly).sum(axis=1) - tol


def regions_meeting(boxes: np.ndarray, xy: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """(M,) mask of the region boxes (x0, y0, x1, y1) that meet some disk (centre ``xy[k]``, radius
    ``radius[k]``): the nearest-point test, region by region (tests/test_runtime_simworld.py)."""
    dx = np.maximum(np.maximum(boxes[None, :, 0] - xy[:, None, 0], 0.0), xy[:, None, 0] - boxes[None, :, 2])
    dy = np.maximum(np.maximum(boxes[None, :, 1] - xy[:, None, 1], 0.0), xy[:, None, 1] - boxes[None, :, 3])
    return (dx * dx + dy * dy <= (radius * radius)[:, None]).any(axis=0)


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
    from zenswarm.agents.coverage_step import rounds_for
    from zenswarm.agents.user_law import is_user_law

    c, n, s = scenario.control, scenario.network, scenario.sim
    law = law or c.law
    if not is_user_law(law) and law != "leader-follower":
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
        self.grid = RegionGrid.for_domain(self.domain, cfg.region_size_m)
        self._regions = self.grid.regions()
        self._boxes = self.grid.boxes()
        self._half_planes = half_planes(self.domain, REPORTED_POSITION_TOL_M)
        self.agents = {i: HostedAgent(i, law=stepper.fresh(i)) for i in cfg.ids}
        self.chunks = keys.id_chunks(cfg.ids)
        self._chunk_lo = np.array([c[0] for c in self.chunks])
        self.hosted = np.zeros(self.n, dtype=bool)
        self.hosted[list(cfg.ids)] = True
        self.faults = dict(cfg.faults)
        self.stats = wire.WireStats()
        self.ages = AgeHistogram()
        self.loop = AgeHistogram()      # frame stamp -> the tick's commands sent: the control loop's latency
        self.density = DensityFollower(scenario.density_field(), self.stats, f"host {os.getpid()}")
        self.box = BatchBox(self.n, self._pump)
        # remote agents: a token and beats not silent for the link's lease (core/presence.py)
        self.presence = Presence(self.n, link_lease_s(opts.zenoh_cfg))
        self.clocks = ClockOffsets()                  # each sending chunk's clock, for the ages (core/clock_offset.py)
        self._lock = threading.Lock()
        self._frame_cv = threading.Condition()
        self._frame: wire.Frame | None = None
        self._last_tick = -1
        self._tick_now = -1
        self._routes: dict[str, tuple | None] = {}
        self._pubs: dict[tuple, object] = {}
        self._rings: list = []
        self._subs: dict[object, object] = {}          # region (None: all) -> subscriber
        self._resubscribing = threading.Event()
        self.batches_sent = self.batches_received = self.late = 0
        self.law_cpu_s = 0.0          # thread CPU in the steppers' laws, not the exchange (sampled: LAW_CPU_EVERY)
        self._exchange_cpu_s = 0.0
        self.ticks = 0
        self.last_cmds: dict[int, tuple[float, float]] = {}   # each agent's last command (its stats)

    def live_remote(self) -> np.ndarray:
        """(n,) the live agents of other hosts (whom an exchange round can wait for)."""
        with self._lock:
            return self.presence.present(time.monotonic()) & ~self.hosted

    # callbacks and the ring drain ------------------------------------------------------------------
    def _on_frame(self, sample) -> None:
        f = wire.decode(sample.payload, wire.Frame, self.stats)
        if f is None or len(f.ids) != len(f.x_m) or len(f.ids) != len(f.y_m):
            return
        with self._frame_cv:
            if self._frame is None or f.tick > self._frame.tick:
                self._frame = f
                self._frame_cv.notify_all()

    def _on_alive(self, sample) -> None:
        with self._lock:
            self.presence.on_token(sample)

    def _on_beat(self, sample) -> None:
        with self._lock:
            self.presence.on_beat(sample, time.monotonic(), self.stats)

    def _pump(self) -> None:
        for sub in self._rings:
            try:
                while (sample := sub.try_recv()) is not None:
                    self._on_batch(sample)
            except Exception as exc:  # noqa: BLE001 - a region subscription undeclared under us
                log.debug("batch drain: %s", exc)

    def _on_batch(self, sample) -> None:
        key = str(sample.key_expr)
        if key not in self._routes:
            if len(self._routes) > 65536:
                self._routes.clear()
            self._routes[key] = keys.batch_of(key)
        route = self._routes[key]
        if route is None:
            self.stats.drop("unexpected-key", key)
            return
        msg = wire.decode(sample.payload, wire.ExchangeBatch, self.stats)
        if msg is None:
            return
        self.batches_received += 1
        now = time.time()
        age, late_s = now - msg.stamp, self.clocks.age_s(route[1:], msg.stamp, now)   # a skewed clock cancels in late_s
        if late_s > self.cfg.agent.max_age_s:
            self.stats.drop("stale", f"batch {route[1]}-{route[2]} late by {late_s:.3f} s")
            return
        if msg.tick < self._tick_now:
            self.late += 1
            return
        arr = wire.unpack(msg, route[1:], self.stats)
        if arr is None or not len(arr):
            return
        ids = arr["id"]
        own = (ids >= self.n) | self.hosted[np.minimum(ids, self.n - 1)]
        if own.any():   # not a robot of this scenario, or one this host runs itself: an impostor
            self.stats.drop("unknown-id", f"batch {route[1]}-{route[2]} carries ids of this host or beyond {self.n - 1}")
            arr = arr[~own]
        if msg.round == 0:    # positions: one outside the domain would be a phantom neighbour (or chased at vmax)
            normal, offset = self._half_planes
            inside = (np.outer(arr["a"], normal[:, 0]) + np.outer(arr["b"], normal[:, 1]) >= offset).all(axis=1)
            if not inside.all():
                self.stats.drop("out-of-domain", f"batch {route[1]}-{route[2]}: {int((~inside).sum())} positions")
                arr = arr[inside]
        self.ages.add(age)
        self.box.put(msg.tick, msg.round, arr)

    # the exchange ----------------------------------------------------------------------------------
    def _exchange(self, k: int, running: list[HostedAgent], ids: np.ndarray, xy: np.ndarray | None, budget: float,
                  rnd: int, a, b, c, expected: np.ndarray) -> np.ndarray:
        """One round (``Tick.exchange``): send the agents' entries, wait for ``expected``, the round's live entries."""
        timed = self.ticks % LAW_CPU_EVERY == 0
        cpu0 = time.thread_time() if timed else 0.0
        self._send(k, rnd, ids, np.zeros((len(ids), 2)) if xy is None else xy, a, b, c)
        for ag in running:
            ag.sent += 1
        self.box.wait_for(k, rnd, expected & self.live_remote(), budget)
        got = self.box.entries(k, rnd)
        with self._lock:
            live = self.presence.present(time.monotonic()) | self.hosted
        if timed:
            self._exchange_cpu_s += time.thread_time() - cpu0
        return got[live[got["id"]]]

    def _send(self, k: int, rnd: int, ids: np.ndarray, xy: np.ndarray, a, b, c) -> None:
        """One batch per (region, id chunk) of the agents at ``xy``; also filed for the host's own agents."""
        local = np.empty(len(ids), dtype=wire.ENTRY)
        local["id"], local["a"], local["b"], local["c"] = ids, a, b, c
        self.box.put(k, rnd, local)
        now = time.time()
        if len(self._regions) == 1 and len(self.chunks) == 1:   # one message: no grouping to do
            self._put_batch(k, rnd, (0, 0), *self.chunks[0], local, now)
            return
        g = self.grid.of(xy)
        ny = self.grid.shape[1]
        chunk = np.searchsorted(self._chunk_lo, ids, side="right") - 1
        group = (g[:, 0] * ny + g[:, 1]) * len(self.chunks) + chunk
        for grp in np.unique(group):
            pick = group == grp
            self._put_batch(k, rnd, tuple(g[pick][0].tolist()), *self.chunks[int(grp % len(self.chunks))], local[pick], now)

    def _put_batch(self, k: int, rnd: int, region: tuple, lo: int, hi: int, entries: np.ndarray, now: float) -> None:
        pub = self._pubs.get((region, lo, hi))
        if pub is None:
            pub = self._pubs[(region, lo, hi)] = self.session.declare_publisher(keys.batch(self.swarm, region, lo, hi))
        pub.put(wire.encode(wire.ExchangeBatch(stamp=now, tick=k, round=rnd, lo=lo, hi=hi, entries=entries.tobytes())))
        self.batches_sent += 1

    def _send_commands(self, k: int, ids: np.ndarray, v: np.ndarray) -> None:
        v = np.where(np.isfinite(v).all(axis=1, keepdims=True), v, 0.0)
        now = time.time()
        self.last_cmds.update(zip(ids.tolist(), map(tuple, v.tolist())))
        for lo, hi in self.chunks:
            pick = (ids >= lo) & (ids <= hi)
            if pick.any():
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
            self._held = [session.declare_subscriber(keys.sim_frame(sw), self._on_frame),   # closed with the session
                          session.liveliness().declare_subscriber(keys.alive(sw, "agent"), self._on_alive, history=True),
                          session.declare_subscriber(keys.health(sw), self._on_beat)]
            self._set_regions(None)
            self._held.append(self.density.follow(session, sw))
            self._cmd_pubs = {c: session.declare_publisher(keys.cmd_batch(sw, *c),
                                                           congestion_control=zenoh.CongestionControl.DROP)
                              for c in self.chunks}
            self._held += self.stepper.start(self) or []
            role = "agent" if len(self.agents) == 1 else "host"          # the fleet's health: one robot's agent, or a host
            self._held.append(HealthBeat(session, self.opts, role, self.cfg.ids, self._health).start())
            for a in self.agents.values():
                a.stats_pub = session.declare_publisher(keys.agent_stats(sw, a.id))
                self._declare(a)
            self.ros2 = HostRos2(session, self.scn, self.cfg.ids, self.cfg.agent.dt_s) if self.scn.ros2.enabled else None
            log.info("host up (pid %d, %d %s agents %s, law %s)", os.getpid(), len(self.agents), self.stepper.role,
                     ",".join(f"{lo}-{hi}" for lo, hi in self.chunks), self.cfg.agent.law)
            last_stats = 0.0
            # one stats message per agent per second at K <= 50; beyond, fewer (a put costs a host
            # 0.1-0.5 ms here, and 500 a second would be a quarter of its core)
            stats_every = max(1.0, len(self.agents) / 50)
            period, next_tick = self.stepper.period_s, time.monotonic()
            while not self.stop.is_set():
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
        return project_points(self.domain, np.stack([np.asarray(f.x_m)[idx], np.asarray(f.y_m)[idx]], axis=1))

    def _tick(self, k: int, t: float, frame: wire.Frame | None) -> None:
        cfg = self.cfg.agent
        self._tick_now = k
        t0 = time.monotonic()
        self._pump()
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
                self.ros2.publish(k, ids.tolist(), np.asarray(st.v, dtype=float).reshape(-1, 2),
                                  frame_headings(frame, ids.tolist()))
        if frame is not None:
            self.loop.add(wire.age_s(frame))
        self.box.prune(k)
        for a in running:
            if a.failed is None:
                a.ticks += 1
                a.tick_times.append(t0)
        self.ticks += 1
        if st.listen is not None and xy is not None:
            self._maybe_resubscribe(xy, np.asarray(st.listen, dtype=float))

    # localisation: which batch regions to hear --------------------------------------------------------
    def _wanted_regions(self, xy: np.ndarray, radius: np.ndarray) -> set:
        return {self._regions[m] for m in np.flatnonzero(regions_meeting(self._boxes, xy, radius))}

    def _maybe_resubscribe(self, xy: np.ndarray, listen: np.ndarray) -> None:
        if len(self._boxes) == 1 or self._resubscribing.is_set():
            return
        held = set(self._regions) if None in self._subs else set(self._subs)
        wanted = self._wanted_regions(xy, listen)
        if wanted <= held and 2 * len(wanted) > len(held):
            return
        self._resubscribing.set()   # declaring subscribers blocks: off the tick's path
        threading.Thread(target=self._resubscribe, args=(self._wanted_regions(xy, 1.5 * listen),), daemon=True).start()

    def _resubscribe(self, wanted: set) -> None:
        try:
            self._set_regions(None if wanted >= set(self._regions) else wanted)
        except Exception as exc:  # noqa: BLE001 - the session may be closing under us
            log.debug("resubscribe failed: %s", exc)
        finally:
            self._resubscribing.clear()

    def _set_regions(self, wanted: set | None) -> None:
        """One ring-buffered subscription per wanted region, or one wildcard (None: every region)."""
        import zenoh

        want = {None} if wanted is None else set(wanted)
        for r in [r for r in self._subs if r not in want]:
            self._subs.pop(r).undeclare()
        for r in want - set(self._subs):
            self._subs[r] = self.session.declare_subscriber(keys.batch_sub(self.swarm, r),
                                                            zenoh.handlers.RingChannel(RING_CAPACITY),
                                                            allowed_origin=zenoh.Locality.REMOTE)
        self._rings = list(self._subs.values())    # one assignment: the pump sees old or new

    # stats -----------------------------------------------------------------------------------------
    def agent_row(self, a: HostedAgent) -> dict:
        return {"id": a.id, "pid": os.getpid(), "ticks": a.ticks, "sent": a.sent, "received": a.received,
                "dropped_malformed": self.stats.malformed, "dropped_stale": self.stats.stale, "late": self.late,
                "age_p50_ms": self.ages.percentile_ms(50), "age_p99_ms": self.ages.percentile_ms(99),
                "rate_hz": a.rate_hz(), "centroid_error_m": 0.0, "neighbors": [],
                "regions": self._regions_heard(), "errors": a.errors, "restarts_in_host": a.restarts,
                "density_version": max(self.density.densities), "density_updates": self.density.updates,
                "failed": a.failed.strip().splitlines()[-1] if a.failed else None, **self.stepper.row(a)}

    def _health(self) -> dict:
        """The host's row of the fleet's health: its slowest agent's rate, its ages, its drops."""
        live = [a for a in list(self.agents.values()) if a.failed is None]
        return {"rate_hz": min((a.rate_hz() for a in live), default=0.0), "age_p99_ms": self.ages.percentile_ms(99),
                "drops": self.stats.malformed + self.stats.stale, "restarts": sum(a.restarts for a in live)}

    def _regions_heard(self) -> int:
        return len(self._regions) if None in self._subs else len(self._subs)

    def summary(self) -> dict:
        return {"pid": os.getpid(), "ids": list(self.cfg.ids), "role": self.stepper.role, "ticks": self.ticks,
                "batches_sent": self.batches_sent, "batches_received": self.batches_received, "late": self.late,
                "law_cpu_s": self.law_cpu_s,
                "loop_p50_ms": self.loop.percentile_ms(50), "loop_p99_ms": self.loop.percentile_ms(99),
                "regions_heard": self._regions_heard(),
                "dropped": dict(self.stats.by_reason), "agents": [self.agent_row(a) for a in self.agents.values()]}

    def _publish_stats(self) -> None:
        now = time.time()
        for a in self.agents.values():
            if a.failed is not None:
                continue
            s = self.agent_row(a)
            msg = wire.AgentStats(stamp=now, id=a.id, pid=s["pid"], ticks=s["ticks"], sent=s["sent"],
                                  received=s["received"], dropped_malformed=s["dropped_malformed"],
                                  dropped_stale=s["dropped_stale"], age_p50_ms=s["age_p50_ms"],
                                  age_p99_ms=s["age_p99_ms"], rate_hz=s["rate_hz"],
                                  centroid_error_m=s["centroid_error_m"], neighbors=s["neighbors"][:64],
                                  density_version=s["density_version"], density_updates=s["density_updates"],
                                  cell_mass=s.get("cell_mass", 0.0), cmd_vx_m_s=self.last_cmds.get(a.id, (0.0, 0.0))[0],
                                  cmd_vy_m_s=self.last_cmds.get(a.id, (0.0, 0.0))[1])
            a.stats_pub.put(wire.encode(msg))


def stepper_for(role: str, scenario, cfg: AgentSettings, scenario_path=None) -> Stepper:
    """The stepper of a role: coverage (the scenario's law, or a user-written one) or leader-follower."""
    if role == "leader-follower":
        from zenswarm.agents.leader_follower import LeaderFollowerStepper
        from zenswarm.hsi.settings import load_leader_follower

        return LeaderFollowerStepper(scenario, load_leader_follower(scenario_path), cfg)
    from zenswarm.agents.user_law import UserLawStepper, is_user_law

    if is_user_law(cfg.law):
        return UserLawStepper(scenario, cfg)
    from zenswarm.agents.coverage_step import CoverageStepper

    return CoverageStepper(scenario, cfg)
