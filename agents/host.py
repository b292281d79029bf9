"""A host process: K coverage agents over ONE Zenoh session, with the batched exchange.

Each hosted agent stays a logical agent: its own liveliness token (``alive/agent/<id>``), its own
stats key, its own law state (cell radius, neighbours, k-hop vector) and counters. It computes its
law only from entries it could have received over the network: its own pose from the sim's
frame, and the round-0 / round-r entries of the robots within its listen disk (the same rules as
``agents/process.py``). Agents of the same host see each other's entries at once, other hosts'
through Zenoh; timing differs, behaviour does not.

Per sim tick k (driven by the sim's frame, which carries every robot's pose):

1. round 0: one ``ExchangeBatch`` per (region, contiguous id chunk) the host's agents occupy,
   on ``batch/<region>/<lo>-<hi>``; wait (``0.6 dt / (rounds + 1)`` in real time, at most
   ``network.round_timeout_s`` in lockstep) for the live robots heard last tick within some hosted
   agent's listen radius (the first tick: every live robot);
2. for each hosted agent: its cell and local quantities from the entries within its listen
   radius (``coverage.integrals.local_quantities``), e_i;
3. each round: one batch of z vectors, wait for the face neighbours' entries, one Horner step;
4. one ``CommandBatch`` per contiguous id chunk on ``cmds/<lo>-<hi>``.

The host subscribes to the batch regions that meet its agents' listen disks (widened to 1.5x at
once, shrunk only when the need falls to half; at first and until every agent has a cell: all),
so at a thousand robots a host hears only its neighbourhood. Entries are decoded as arrays
(``wire.unpack``: out-of-range and non-finite entries dropped and counted), and only the entries
the host's agents wait for become Python objects.

An exception in one agent's law is contained: its traceback goes to the host's log, its token is
undeclared (the neighbours re-tile around it, as if its process had died) and it stops; with
``restart_agents`` it starts again, fresh, on the next tick.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import traceback
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from zenswarm.agents.batchbox import BatchBox
from zenswarm.agents.coverage_step import command, listen_radius, rounds_for
from zenswarm.agents.densities import DensityFollower
from zenswarm.agents.host_step import host_step
from zenswarm.agents.process import RING_CAPACITY, AgentSettings
from zenswarm.agents.regions import RegionGrid
from zenswarm.agents.ros2_commands import HostRos2, frame_headings
from zenswarm.agents.user_law import LawInput, call_law, is_user_law, load_law
from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import project_points
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.coverage.compiled import load_kernels
from zenswarm.coverage.laws import saturate_rows

log = logging.getLogger(__name__)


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
    """The batch keys' region side: a number as given, or "auto": about one host's share of the domain.

    A host sends one batch per region its agents occupy, and hears the regions near its agents:
    regions much smaller than a host's patch split its round into many messages, much larger ones
    stop localising. Measured at N = 200, K = 25 (8 hosts): 1 m regions gave 3.1 messages per
    agent-tick, one region 0.56 (docs/runtime.md).

    >>> round(batch_region_side("auto", [[0, 0], [10, 0], [10, 10], [0, 10]], 1000, 100), 3)   # sqrt(100 * 100 / 1000)
    3.162
    >>> batch_region_side(2.0, None, 1000, 100)
    2.0
    """
    if setting != "auto":
        return float(setting)
    poly = np.asarray(domain, dtype=float)
    x, y = poly[:, 0], poly[:, 1]
    area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    return math.sqrt(area * k / max(n, 1))


@dataclass(frozen=True)
class HostSettings:
    ids: tuple[int, ...]
    agent: AgentSettings                    # the law's settings (the same for every hosted agent)
    region_size_m: float                    # side of the batch keys' regions
    restart_agents: bool = False
    faults: tuple[tuple[int, int], ...] = ()   # (id, tick): that agent's law raises once at that tick (tests)


@dataclass
class HostedAgent:
    """One agent's own state and counters inside a host."""

    id: int
    radius: float | None = None
    token: object = None
    stats_pub: object = None
    failed: str | None = None               # the traceback that stopped it
    failed_tick: int = -1
    restarts: int = 0
    ticks: int = 0
    sent: int = 0
    received: int = 0
    errors: int = 0
    centroid_error: float = 0.0
    tick_times: deque = field(default_factory=lambda: deque(maxlen=100))

    def rate_hz(self) -> float:
        t = self.tick_times
        return (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] > t[0] else 0.0


class Host:
    def __init__(self, scenario, opts: SessionOptions, cfg: HostSettings, stop: threading.Event):
        self.scn, self.opts, self.cfg, self.stop = scenario, opts, cfg, stop
        a = cfg.agent
        self.domain = scenario.domain_polygon()
        self.n = len(scenario.initial_positions())
        self.user_law = load_law(a.law, a.law_folder) if is_user_law(a.law) else None
        self.rounds = 0 if self.user_law is not None else rounds_for(a.law, a.hops)
        self.step = a.max_speed_m_s * a.dt_s
        self.grid = RegionGrid.for_domain(self.domain, cfg.region_size_m)
        self._boxes = np.array([self.grid._box(r) for r in self._regions()])   # (M, 4): x0, y0, x1, y1
        self.agents = {i: HostedAgent(i) for i in cfg.ids}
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
        self.alive = np.zeros(self.n, dtype=bool)     # remote agents' liveliness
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
        self._last_heard: tuple[np.ndarray, np.ndarray] | None = None   # ids, positions of last tick
        self._last_step = None                  # the last tick's HostStep (neighbours for the stats)
        self.last_cmds: dict[int, tuple[float, float]] = {}   # each agent's last command (its stats)
        self.batches_sent = self.batches_received = self.late = 0
        self.law_cpu_s = 0.0          # thread CPU in the agents' law (cells, integrals, Horner steps)
        self.ticks = 0

    def _regions(self) -> list[tuple[int, int]]:
        nx, ny = self.grid.shape
        return [(i, j) for i in range(nx) for j in range(ny)]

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
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn is None or not kn[1].isdigit() or int(kn[1]) >= self.n:
            return
        with self._lock:
            self.alive[int(kn[1])] = sample.kind == zenoh.SampleKind.PUT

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
        age = wire.age_s(msg)
        if age > self.cfg.agent.max_age_s:
            self.stats.drop("stale", f"batch {route[1]}-{route[2]} aged {age:.3f} s")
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
        self.ages.add(age)
        self.box.put(msg.tick, msg.round, arr)

    # sending ---------------------------------------------------------------------------------------
    def _send(self, k: int, rnd: int, ids: np.ndarray, xy: np.ndarray, a, b, c) -> None:
        """One batch per (region, id chunk) of the agents at ``xy``; also filed for the host's own agents."""
        local = np.empty(len(ids), dtype=wire.ENTRY)
        local["id"], local["a"], local["b"], local["c"] = ids, a, b, c
        self.box.put(k, rnd, local)
        nx, ny = self.grid.shape
        gx = np.clip(np.floor((xy[:, 0] - self.grid.lo[0]) / self.grid.size), 0, nx - 1).astype(int)
        gy = np.clip(np.floor((xy[:, 1] - self.grid.lo[1]) / self.grid.size), 0, ny - 1).astype(int)
        chunk = np.searchsorted(self._chunk_lo, ids, side="right") - 1
        group = (gx * ny + gy) * len(self.chunks) + chunk
        now = time.time()
        for g in np.unique(group):
            sel = local[group == g]
            region, (lo, hi) = (int(gx[group == g][0]), int(gy[group == g][0])), self.chunks[int(g % len(self.chunks))]
            pub = self._pubs.get((region, lo, hi))
            if pub is None:
                pub = self._pubs[(region, lo, hi)] = self.session.declare_publisher(keys.batch(self.opts.swarm, region, lo, hi))
            pub.put(wire.encode(wire.ExchangeBatch(stamp=now, tick=k, round=rnd, lo=lo, hi=hi, entries=sel.tobytes())))
            self.batches_sent += 1

    def _send_commands(self, k: int, cmds: dict[int, tuple[float, float]]) -> None:
        now = time.time()
        self.last_cmds.update(cmds)
        for lo, hi in self.chunks:
            ids = [i for i in range(lo, hi + 1) if i in cmds]
            if not ids:
                continue
            v = np.array([cmds[i] for i in ids])
            payload = wire.CommandBatch(stamp=now, tick=k, lo=lo, hi=hi, entries=wire.pack(ids, v[:, 0], v[:, 1], 0.0))
            self._cmd_pubs[(lo, hi)].put(wire.encode(payload))

    # agents' lives ---------------------------------------------------------------------------------
    def _declare(self, a: HostedAgent) -> None:
        a.token = self.session.liveliness().declare_token(keys.alive(self.opts.swarm, "agent", a.id))

    def _fail(self, a: HostedAgent, k: int) -> None:
        a.failed, a.failed_tick, a.errors = traceback.format_exc(), k, a.errors + 1
        log.error("agent %d (host pid %d) failed at tick %d and stops%s:\n%s", a.id, os.getpid(), k,
                  " (restarting next tick)" if self.cfg.restart_agents else "", a.failed)
        if a.token is not None:
            a.token.undeclare()
            a.token = None

    def _revive(self, k: int) -> None:
        for a in self.agents.values():
            if a.failed is not None and self.cfg.restart_agents and k > a.failed_tick:
                a.failed, a.radius, a.restarts = None, None, a.restarts + 1
                self._declare(a)
                log.warning("agent %d restarted (restart %d)", a.id, a.restarts)

    def _law_fault(self, a: HostedAgent, k: int) -> None:
        if self.faults.get(a.id) is not None and k >= self.faults[a.id]:
            del self.faults[a.id]
            raise RuntimeError(f"injected fault in agent {a.id}'s law at tick {k}")

    # main loop -------------------------------------------------------------------------------------
    def run(self) -> dict:
        import zenoh
        from scipy.spatial import cKDTree  # noqa: F401 - imported before the first tick, not during it

        if self.user_law is None:
            load_kernels("host")
        sw = self.opts.swarm
        self.session = session = open_session(self.opts, role="client")
        try:
            self._held = [session.declare_subscriber(keys.sim_frame(sw), self._on_frame),   # closed with the session
                          session.liveliness().declare_subscriber(keys.alive(sw, "agent"), self._on_alive, history=True)]
            self._set_regions(None)
            self._held.append(self.density.follow(session, sw))
            self._cmd_pubs = {c: session.declare_publisher(keys.cmd_batch(sw, *c),
                                                           congestion_control=zenoh.CongestionControl.DROP)
                              for c in self.chunks}
            for a in self.agents.values():
                a.stats_pub = session.declare_publisher(keys.agent_stats(sw, a.id))
                self._declare(a)
            self.ros2 = HostRos2(session, self.scn, self.cfg.ids, self.cfg.agent.dt_s) if self.scn.ros2.enabled else None
            log.info("host up (pid %d, %d agents %s, law %s)", os.getpid(), len(self.agents),
                     ",".join(f"{lo}-{hi}" for lo, hi in self.chunks), self.cfg.agent.law)
            self._held.append(HealthBeat(session, self.opts, "host", self.cfg.ids, self._health).start())
            last_stats = 0.0
            # one stats message per agent per second at K <= 50; beyond, fewer (a put costs a host
            # 0.1-0.5 ms here, and 500 a second would be a quarter of its core)
            stats_every = max(1.0, len(self.agents) / 50)
            while not self.stop.is_set():
                frame = self._next_frame(0.2)
                if frame is not None:
                    self._tick(frame)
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

    def _expected(self, xy: np.ndarray, need: np.ndarray, first: bool) -> np.ndarray:
        """Round 0: the remote live robots heard last tick within some hosted agent's listen radius
        (the first tick, or while an agent has no cell yet: every remote live robot)."""
        with self._lock:
            alive = self.alive & ~self.hosted
        if first or self._last_heard is None:
            return alive
        from scipy.spatial import cKDTree

        ids, pts = self._last_heard
        out = np.zeros(self.n, dtype=bool)
        if len(ids):
            hits = cKDTree(pts).query_ball_point(xy, need)
            near = np.unique(np.concatenate([np.asarray(h, dtype=int) for h in hits] + [np.empty(0, int)]))
            out[ids[near]] = True
        return out & alive

    def _tick(self, frame: wire.Frame) -> None:
        cfg, k, t = self.cfg.agent, frame.tick, frame.t_s
        self._tick_now = k
        t0 = time.monotonic()
        budget = cfg.round_timeout_s if cfg.lockstep else 0.6 * cfg.dt_s / (self.rounds + 1)
        self._pump()
        self._revive(k)
        in_frame = set(frame.ids)   # a ROS 2 robot without a recent pose is out of the frame: its agent sits out
        running = [a for a in self.agents.values() if a.failed is None and a.id in in_frame]
        if not running:
            return
        ids = np.array([a.id for a in running])
        xy = self._positions(frame, ids.tolist())
        radius = np.array([a.radius or 0.0 for a in running])
        has_cell = np.array([a.radius is not None for a in running])
        need = listen_radius(radius, self.step)
        self._send(k, 0, ids, xy, xy[:, 0], xy[:, 1], radius)
        self.box.wait_for(k, 0, self._expected(xy, need, not has_cell.all()), budget)
        heard = self.box.entries(k, 0)
        with self._lock:
            live = self.alive | self.hosted
        heard = heard[live[heard["id"]]]
        hid, pts = heard["id"].astype(np.int64), np.stack([heard["a"], heard["b"]], axis=1)
        self._last_heard = (hid, pts)
        density = self.density.at(t)
        if self.user_law is not None:   # a user law: the positions heard in round 0, then its command
            self._send_commands(k, {a.id: self._user_command(a, k, t, xy[n], hid, pts, density)
                                    for n, a in enumerate(running)})
            self._tick_done(frame, running, t0)
            return
        law0 = time.thread_time()
        if self.faults:
            running, ids, xy, need, has_cell = self._inject_faults(k, running, ids, xy, need, has_cell)
            if not running:
                return
        try:
            st = host_step(self.domain, ids, xy, np.where(has_cell, need, np.inf), hid, pts, density, t, cfg.tol)
        except Exception:  # noqa: BLE001 - a failure of the shared step stops every agent of the host alike
            for a in running:
                self._fail(a, k)
            return
        ok = st.ok
        for n in np.flatnonzero(~ok):
            running[n].errors += 1
            log.warning("agent %d tick %d: %s; holding still", running[n].id, k, st.error(int(n)))
        for a, has, r, err, c in zip(running, ok.tolist(), st.radius().tolist(), st.centroid_error().tolist(),
                                      np.diff(st.indptr).tolist()):
            if has:         # an agent without a cell this tick keeps last tick's radius, as before
                a.radius, a.centroid_error = r, err
            a.received += c
        self._last_step = st
        e = st.first_vectors(cfg.law, cfg.kappa)
        z = e
        self.law_cpu_s += time.thread_time() - law0
        waits = st.face_mask(self.n)
        for rnd in range(1, self.rounds + 1):
            self._send(k, rnd, ids[ok], xy[ok], z[ok, 0], z[ok, 1], 0.0)
            with self._lock:
                mask = waits & self.alive & ~self.hosted
            self.box.wait_for(k, rnd, mask, budget)
            got = self.box.entries(k, rnd)
            z_by_id, heard_by_id = np.zeros((self.n, 2)), np.zeros(self.n, dtype=bool)
            z_by_id[got["id"], 0], z_by_id[got["id"], 1], heard_by_id[got["id"]] = got["a"], got["b"], True
            law0 = time.thread_time()
            z = st.next_vectors(e, z, z_by_id, heard_by_id)
            self.law_cpu_s += time.thread_time() - law0
        v = saturate_rows(z, cfg.vmax)
        v[~ok | ~np.isfinite(v).all(axis=1)] = 0.0
        self._send_commands(k, dict(zip(ids.tolist(), map(tuple, v.tolist()))))
        if self.ros2 is not None:
            self.ros2.publish(k, ids.tolist(), v, frame_headings(frame, ids.tolist()))
        self._tick_done(frame, running, t0)
        if has_cell.all():
            self._maybe_resubscribe(xy, need)

    def _inject_faults(self, k, running, ids, xy, need, has_cell):
        """The test hook: an agent whose fault is due fails as if its law had raised (``HostSettings.faults``)."""
        keep = np.ones(len(running), dtype=bool)
        for n, a in enumerate(running):
            try:
                self._law_fault(a, k)
            except RuntimeError:
                self._fail(a, k)
                keep[n] = False
        return [a for a, kp in zip(running, keep) if kp], ids[keep], xy[keep], need[keep], has_cell[keep]

    def _tick_done(self, frame: wire.Frame, running: list[HostedAgent], t0: float) -> None:
        self.loop.add(wire.age_s(frame))
        self.box.prune(frame.tick)
        for a in running:
            if a.failed is None:
                a.ticks += 1
                a.sent += 1 + self.rounds
                a.tick_times.append(t0)
        self.ticks += 1

    def _user_command(self, a: HostedAgent, k: int, t: float, p: np.ndarray, hid: np.ndarray, pts: np.ndarray,
                      density) -> tuple[float, float]:
        """One hosted agent's user-law command from every position heard (as ``agents/process.py``: no
        cell, so no listen radius). Whatever goes wrong in the user's code is contained: logged (the
        first few times) and counted, and that robot holds still this tick."""
        cfg = self.cfg.agent
        mine = (hid != a.id) & (np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1]) > 1e-9)
        law0 = time.thread_time()
        try:
            self._law_fault(a, k)
            inp = LawInput.of(a.id, t, cfg.dt_s, p, dict(zip(hid[mine].tolist(), pts[mine])), density, self.domain)
            return command(call_law(cfg.law, self.user_law, inp), cfg.vmax)
        except Exception:  # noqa: BLE001 - the user's code may raise anything
            a.errors += 1
            if a.errors <= 3:
                log.exception("agent %d tick %d: law %s failed; holding still%s", a.id, k, cfg.law,
                              " (further failures are only counted)" if a.errors == 3 else "")
            return 0.0, 0.0
        finally:
            a.received += int(mine.sum())
            self.law_cpu_s += time.thread_time() - law0

    # localisation: which batch regions to hear --------------------------------------------------------
    def _wanted_regions(self, xy: np.ndarray, radius: np.ndarray) -> set:
        b = self._boxes
        dx = np.maximum(np.maximum(b[None, :, 0] - xy[:, None, 0], 0.0), xy[:, None, 0] - b[None, :, 2])
        dy = np.maximum(np.maximum(b[None, :, 1] - xy[:, None, 1], 0.0), xy[:, None, 1] - b[None, :, 3])
        hit = (dx * dx + dy * dy <= (radius * radius)[:, None]).any(axis=0)
        regions = self._regions()
        return {regions[m] for m in np.flatnonzero(hit)}

    def _maybe_resubscribe(self, xy: np.ndarray, need: np.ndarray) -> None:
        if len(self._boxes) == 1 or self._resubscribing.is_set():
            return
        held = set(self._regions()) if None in self._subs else set(self._subs)
        wanted = self._wanted_regions(xy, need + self.step)
        if wanted <= held and 2 * len(wanted) > len(held):
            return
        self._resubscribing.set()   # declaring subscribers blocks: off the tick's path
        threading.Thread(target=self._resubscribe, args=(self._wanted_regions(xy, 1.5 * (need + self.step)),),
                         daemon=True).start()

    def _resubscribe(self, wanted: set) -> None:
        try:
            self._set_regions(None if wanted >= set(self._regions()) else wanted)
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
            self._subs[r] = self.session.declare_subscriber(keys.batch_sub(self.opts.swarm, r),
                                                            zenoh.handlers.RingChannel(RING_CAPACITY),
                                                            allowed_origin=zenoh.Locality.REMOTE)
        self._rings = list(self._subs.values())    # one assignment: the pump sees old or new

    # stats -----------------------------------------------------------------------------------------
    def agent_row(self, a: HostedAgent) -> dict:
        return {"id": a.id, "pid": os.getpid(), "ticks": a.ticks, "sent": a.sent, "received": a.received,
                "dropped_malformed": self.stats.malformed, "dropped_stale": self.stats.stale, "late": self.late,
                "age_p50_ms": self.ages.percentile_ms(50), "age_p99_ms": self.ages.percentile_ms(99),
                "rate_hz": a.rate_hz(), "centroid_error_m": a.centroid_error, "neighbors": self._neighbours(a),
                "errors": a.errors, "restarts_in_host": a.restarts,
                "failed": a.failed.strip().splitlines()[-1] if a.failed else None}

    def _health(self) -> dict:
        """The host's row of the fleet's health: its slowest agent's rate, its ages, its drops."""
        live = [a for a in list(self.agents.values()) if a.failed is None]
        return {"rate_hz": min((a.rate_hz() for a in live), default=0.0), "age_p99_ms": self.ages.percentile_ms(99),
                "drops": self.stats.malformed + self.stats.stale, "restarts": sum(a.restarts for a in live)}

    def _cell_mass(self, a: HostedAgent) -> float:
        st = self._last_step
        row = int(np.searchsorted(st.ids, a.id)) if st is not None else -1
        return float(st.s.mass[row]) if 0 <= row < len(st.ids) and st.ids[row] == a.id and st.ok[row] else 0.0

    def _neighbours(self, a: HostedAgent) -> list[int]:
        """Agent a's face neighbours in the last tick it ran (worked out here, for the stats, not every tick)."""
        st = self._last_step
        if st is None or a.failed is not None:
            return []
        row = int(np.searchsorted(st.ids, a.id))
        return st.face_neighbours(row) if row < len(st.ids) and st.ids[row] == a.id else []

    def summary(self) -> dict:
        return {"pid": os.getpid(), "ids": list(self.cfg.ids), "ticks": self.ticks,
                "batches_sent": self.batches_sent, "batches_received": self.batches_received, "late": self.late,
                "law_cpu_s": self.law_cpu_s,
                "loop_p50_ms": self.loop.percentile_ms(50), "loop_p99_ms": self.loop.percentile_ms(99),
                "regions_heard": len(self._regions()) if None in self._subs else len(self._subs),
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
                                  cell_mass=self._cell_mass(a), cmd_vx_m_s=float(self.last_cmds.get(a.id, (0, 0))[0]),
                                  cmd_vy_m_s=float(self.last_cmds.get(a.id, (0, 0))[1]))
            a.stats_pub.put(wire.encode(msg))
