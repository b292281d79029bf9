"""The console's view of a running swarm: subscriptions in, one JSON scene out a few times a second.

``World`` is what the scenario file says (domain, kind, leader-follower settings, wind); ``Live``
holds what the swarm publishes (mocap frames, clock, density versions, liveliness, haptic forces,
UAV telemetry, relay claims, target, pursuit events) and, on its own thread at ``rate_hz``, turns
it into the scene the page paints (``scene.py``: cells, heat map, contours, ZVD cells). Density
edits go through ``OperatorClient.edit``, the CLI's own path. In a leader-follower scenario the
page's stick drives the leader through ``hsi``'s ``DeviceProcess`` with a ``BrowserDevice``, unless
another device (a scripted one, a terminal) already holds the leader.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.health import HealthBeat
from zenswarm.hsi.haptics import resisted
from zenswarm.operator.client import OperatorClient
from zenswarm.operator.health import FleetWatch
from zenswarm.operator.web import scene
from zenswarm.operator.web.history import EDITS_SHOWN, History, components_by, scene_at, timeline
from zenswarm.simworld.density_keeper import pick

log = logging.getLogger(__name__)

#: World.kind as ``/api/state`` spells it (the page keeps World's spelling)
API_KINDS = {"coverage": "coverage", "leader_follower": "leader-follower", "pursuit": "pursuit"}
TRAIL_EVERY_S = 0.1     # sim seconds between trail points
HISTORY = 600           # M~ (leader-follower) samples kept (coverage: the look back's centroid errors)


@dataclass(frozen=True)
class World:
    kind: str                      # coverage | leader_follower | pursuit
    domain: np.ndarray
    density: Density               # the scenario's initial density (version 0)
    leader_follower: object = None  # hsi.settings.LeaderFollower
    wind: object = None            # core.wind model (pursuit)
    airspeed_m_s: float = 1.0
    duration_s: float = 0.0        # leader-follower: how long the device drives (sim s)

    @staticmethod
    def from_scenario(path: str | Path) -> World:
        from zenswarm.bridge.pursuit_launch import is_pursuit_scenario
        from zenswarm.core.scenario import load_scenario

        scn = load_scenario(path)
        if is_pursuit_scenario(path):
            from zenswarm.core.wind import wind_from_dict

            return World("pursuit", scn.domain_polygon(), scn.density_field(), wind=wind_from_dict(scn.wind),
                         airspeed_m_s=scn.pursuit.airspeed_m_s)
        if scn.leader_follower is not None:
            from zenswarm.hsi.settings import load_leader_follower

            lf = load_leader_follower(path)
            return World("leader_follower", scn.domain_polygon(), scn.density_field(), leader_follower=lf,
                         duration_s=scn.launch.duration_s or lf.duration_s)
        return World("coverage", scn.domain_polygon(), scn.density_field())


@dataclass
class BrowserDevice:
    """The page's stick, keyboard or gamepad as an ``hsi`` device: the page posts a stick position
    in [-1, 1]^2, full tilt is ``limit`` metres of deflection. Motorless like the keyboard device
    (the force is applied as resistance), and a page that stops posting for ``hold_s`` wall seconds
    lets go: a closed tab stops the leader.

        >>> d = BrowserDevice(limit=0.02)
        >>> d.set(0.5, -1.0, now=10.0); d.sample(0.0, now=10.1)
        (0.01, -0.02)
        >>> d.sample(0.0, now=11.0)
        (0.0, 0.0)
    """

    limit: float = 0.03
    hold_s: float = 0.5
    stick: tuple[float, float] = (0.0, 0.0)
    at: float = field(default=-1e9)
    resists: bool = True

    def set(self, x: float, z: float, now: float | None = None) -> None:
        self.stick = (float(np.clip(x, -1, 1)), float(np.clip(z, -1, 1)))
        self.at = time.monotonic() if now is None else now

    def sample(self, t: float, now: float | None = None) -> tuple[float, float]:
        now = time.monotonic() if now is None else now
        if now - self.at > self.hold_s:
            return (0.0, 0.0)
        return (self.limit * self.stick[0], self.limit * self.stick[1])

    def command(self, t: float, force_xz) -> tuple[float, float]:
        net = resisted(self.sample(t), force_xz)
        return float(net[0]), float(net[1])


class Live:
    replay = False      # a recorded run (replay.Replay) answers True and takes no edits

    def __init__(self, client: OperatorClient, world: World, rate_hz: float = 5.0, trail: int = 150):
        self.client, self.world, self.rate_hz = client, world, rate_hz
        self.swarm = client.opts.swarm
        self.lock = threading.Lock()
        self.changed = threading.Condition(self.lock)
        self.stop = threading.Event()
        self.trail_len = trail
        self.frame: wire.Frame | None = None
        self.trails: dict[int, deque] = {}
        self.trail_t: dict[int, float] = {}
        self.states = [wire.DensityState(version=0, t_effective_s=0.0, density=world.density.to_dict())]
        self.densities: dict[int, Density] = {0: world.density}
        self.alive: dict[str, set[str]] = {}
        self.history: deque = deque(maxlen=HISTORY)     # leader-follower's team response
        self.past = History(world.density)               # the look back: robots, versions, errors
        self.haptic: wire.HapticForce | None = None
        self.uavs: dict[int, wire.VehicleState] = {}
        self.claims: dict[int, wire.PursuerClaim] = {}
        self.target: wire.TargetState | None = None
        self.target_trail: deque = deque(maxlen=400)
        self.events: list[dict] = []
        self.scene_bytes = b"{}"
        self.scene_seq = 0
        self.device: BrowserDevice | None = None
        self._threads: list[threading.Thread] = []
        self._subs: list = []
        self._token = None
        self.fleet: FleetWatch | None = None
        self._beat: HealthBeat | None = None

    # ---- subscriptions ---------------------------------------------------------------------------
    def start(self) -> None:
        s, sw = self.client.session, self.swarm
        self._subs = [s.declare_subscriber(keys.sim_frame(sw), self._on_frame),
                      s.declare_subscriber(keys.density_state(sw), self._on_density),
                      s.liveliness().declare_subscriber(keys.alive(sw), self._on_alive, history=True),
                      s.declare_subscriber(keys.haptic_force(sw), self._on_haptic),
                      s.declare_subscriber(keys.uav_state(sw), self._on_uav),
                      s.declare_subscriber(keys.pursuit_claim(sw), self._on_claim),
                      s.declare_subscriber(keys.target_state(sw), self._on_target),
                      s.declare_subscriber(keys.pursuit_event(sw), self._on_event)]
        self._token = s.liveliness().declare_token(keys.alive(sw, "operator", "console"))
        self.fleet = FleetWatch(s, sw).start()                    # the health panel's rows
        self._beat = HealthBeat(s, self.client.opts, "console").start()
        for reply in s.get(keys.density_state(sw), timeout=2.0):     # the versions already in force
            if reply.ok is not None:
                self._on_density(reply.ok)
        t = threading.Thread(target=self._compute_loop, name="console-scene", daemon=True)
        t.start()
        self._threads.append(t)

    def close(self) -> None:
        self.stop.set()
        for t in self._threads:
            t.join(timeout=5.0)
        for sub in [*self._subs, *(x for x in (self.fleet, self._beat) if x is not None)]:
            sub.close() if hasattr(sub, "close") else sub.undeclare()
        if self._token is not None:     # start() may have failed before it declared the token
            self._token.undeclare()

    def _on_frame(self, sample) -> None:
        f = wire.decode(sample.payload, wire.Frame)
        if f is None:
            return
        with self.lock:
            self.frame = f
            self.past.record(f.t_s, f.ids, np.column_stack([f.x_m, f.y_m]) if f.ids else np.empty((0, 2)))
            for i, x, y in zip(f.ids, f.x_m, f.y_m):
                if f.t_s - self.trail_t.get(i, -1e9) >= TRAIL_EVERY_S or f.t_s < self.trail_t[i]:
                    self.trail_t[i] = f.t_s
                    self.trails.setdefault(i, deque(maxlen=self.trail_len)).append((round(x, 4), round(y, 4)))

    def _on_density(self, sample) -> None:
        m = wire.decode(sample.payload, wire.DensityState)
        if m is None:
            return
        try:
            d = Density.from_dict(m.density)
        except (ZenswarmError, ValueError):
            return
        with self.lock:  # the holder's word replaces the scenario file's version 0 (or a repeat)
            self.states = sorted([*(s for s in self.states if s.version != m.version), m], key=lambda s: s.version)[-8:]
            self.densities = {s.version: d if s.version == m.version else self.densities[s.version] for s in self.states}
            self.past.add_state(m, d)

    def _on_alive(self, sample) -> None:
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn:
            with self.lock:
                group = self.alive.setdefault(kn[0], set())
                (group.add if sample.kind == zenoh.SampleKind.PUT else group.discard)(kn[1])

    def _on_haptic(self, sample) -> None:
        m = wire.decode(sample.payload, wire.HapticForce)
        if m is not None:
            with self.lock:
                self.haptic = m

    def _on_uav(self, sample) -> None:
        m = wire.decode(sample.payload, wire.VehicleState)
        if m is not None:
            with self.lock:
                self.uavs[m.id] = m
                if m.t_s - self.trail_t.get(m.id, -1e9) >= TRAIL_EVERY_S or m.t_s < self.trail_t[m.id]:
                    self.trail_t[m.id] = m.t_s
                    self.trails.setdefault(m.id, deque(maxlen=self.trail_len)).append((round(m.x_m, 3), round(m.y_m, 3)))

    def _on_claim(self, sample) -> None:
        m = wire.decode(sample.payload, wire.PursuerClaim)
        if m is not None:
            with self.lock:
                self.claims[m.id] = m

    def _on_target(self, sample) -> None:
        m = wire.decode(sample.payload, wire.TargetState)
        if m is not None:
            with self.lock:
                if self.target is None or m.t_s - self.target.t_s >= TRAIL_EVERY_S:
                    self.target_trail.append((round(m.x_m, 3), round(m.y_m, 3)))
                self.target = m

    def _on_event(self, sample) -> None:
        m = wire.decode(sample.payload, wire.PursuitEvent)
        if m is not None:
            with self.lock:
                self.events.append({"kind": m.kind, "t": m.t_s, "pursuer": m.pursuer})

    # ---- what the API returns --------------------------------------------------------------------
    def sim_time(self) -> float | None:
        t = self.client.t
        if t is None and self.target is not None:
            t = self.target.t_s
        return t

    def _robots(self) -> list[dict]:
        if self.world.kind == "pursuit":
            return [{"id": i, "x": round(u.x_m, 4), "y": round(u.y_m, 4), "z": round(u.z_m, 3), "ready": u.ready}
                    for i, u in sorted(self.uavs.items())]
        f = self.frame
        if f is None:
            return []
        return [{"id": i, "x": round(x, 4), "y": round(y, 4), "theta": round(th, 4)}
                for i, x, y, th in zip(f.ids, f.x_m, f.y_m, f.theta_rad)]

    def _density_now(self, t: float) -> tuple[wire.DensityState, Density]:
        state = pick(self.states, t)
        return state, self.densities[state.version]

    def state(self) -> dict:
        """``GET /api/state``: sim time, robots, the density in force (components) and its version."""
        with self.lock:
            t = self.sim_time()
            state, density = self._density_now(t or 0.0)
            latest = self.states[-1]
            return {"t": t, "robots": self._robots(),
                    "density": components_by(density, t or 0.0, self.past.last_authors(t or 0.0)),
                    "density_floor": density.floor,
                    "density_version": state.version, "density_latest_version": latest.version,
                    "density_latest_from_t": latest.t_effective_s,
                    "alive": {k: len(v) for k, v in sorted(self.alive.items()) if v}, **self._fleet_state()}

    def _fleet_state(self) -> dict:
        """``/api/state``'s additions: the kind as the API spells it, the domain and the fleet's health."""
        return {"kind": API_KINDS[self.world.kind], "domain": np.round(self.world.domain, 4).tolist(),
                "processes": self.fleet.rows() if self.fleet is not None else []}

    def robot(self, i: int) -> dict | None:
        """``GET /api/robot?id=I``: robot i's position and its agent's own figures (None: no such robot)."""
        with self.lock:
            where = {r["id"]: r for r in self._robots()}.get(i)
        if where is None:
            return None
        figures = self.fleet.robot(i) if self.fleet is not None else None
        return {"id": i, "x": where["x"], "y": where["y"], **(figures or {"figures": None})}

    # ---- the scene, a few times a second ---------------------------------------------------------
    def _compute_loop(self) -> None:
        period = 1.0 / self.rate_hz
        last_t = None
        while not self.stop.wait(period):
            try:
                body = self._scene(last_t)
                data = json.dumps(body, separators=(",", ":"), allow_nan=False).encode()
            except Exception:  # noqa: BLE001 - one bad frame must not end the live view
                log.exception("console scene failed")
                continue
            last_t = body["state"]["t"]
            with self.changed:
                self.scene_bytes, self.scene_seq = data, self.scene_seq + 1
                self.changed.notify_all()

    def _scene(self, last_t) -> dict:
        st = self.state()
        t = st["t"] or 0.0
        with self.lock:
            _, density = self._density_now(t)
            trails = {str(i): list(tr) for i, tr in self.trails.items()}
            haptic, target, events = self.haptic, self.target, list(self.events)
            claims = dict(self.claims)
            target_trail = list(self.target_trail)
            devices = sorted(self.alive.get("device", set()))
            edits, tl = self.past.edits()[:EDITS_SHOWN], timeline(self.past, replay=False)
        out = {"state": st, "trails": trails, "world": self.world_info(), "edits": edits, "timeline": tl}
        ids = [r["id"] for r in st["robots"]]
        pos = [(r["x"], r["y"]) for r in st["robots"]]
        if self.world.kind == "pursuit":
            newest = max((c.t_s for c in claims.values()), default=0.0)
            active = sorted(i for i, c in claims.items() if c.active and c.t_s >= newest - (c.valid_s or 0.5))
            capture = next((e for e in events if e["kind"] == "capture"), None)
            tau = 0.0
            if target is not None and target.chase_start_s is not None:
                end = capture["t"] if capture is not None else target.t_s     # the chase clock stops at capture
                tau = max(end - target.chase_start_s, 0.0)
            out["pursuit"] = {
                **scene.pursuit_scene(self.world.domain, ids, pos, active, (target.x_m, target.y_m) if target else (0, 0),
                                      self.world.wind, tau, self.world.airspeed_m_s),
                "active": active, "chase_time": tau if target is not None and target.chase_start_s is not None else None,
                "target": None if target is None else {"x": target.x_m, "y": target.y_m, "vx": target.vx_m_s,
                                                       "vy": target.vy_m_s, "captured": target.captured},
                "target_trail": target_trail, "events": events,
                "capture": None if capture is None else {
                    "pursuer": capture["pursuer"], "t": capture["t"],
                    "after_s": tau if target is not None and target.chase_start_s is not None else None}}
            return out
        if self.world.kind == "leader_follower":
            out["leader"] = self._leader_view(haptic, devices)
            return out
        cov = scene.coverage_scene(self.world.domain, ids, pos, density, t)
        with self.lock:
            if cov["centroid_error"] is not None and t != last_t:
                self.past.record_error(t, cov["centroid_error"])
            cov["history"] = self.past.error_series(t)
        out["coverage"] = cov
        return out

    def _leader_view(self, haptic: wire.HapticForce | None, devices: list[str]) -> dict:
        """The leader, its graph and marks, the last haptic force and M~ over time."""
        lf, device = self.world.leader_follower, self.device
        limit = device.limit if device is not None else BrowserDevice.limit
        with self.lock:
            if haptic is not None and (not self.history or self.history[-1][0] != haptic.tick):
                force = float(np.hypot(haptic.fx_dev, haptic.fz_dev)) / limit
                self.history.append((haptic.tick, round(self.sim_time() or 0.0, 3),
                                     round(haptic.m_tilde, 4) if haptic.moving else None, round(force, 4)))
            history = [h[1:] for h in self.history]
        return {"ids": list(lf.leaders), "edges": [list(e) for e in lf.edges], "marks": [list(m) for m in lf.marks],
                "followers": len(lf.positions) - len(lf.leaders), "limit_m": limit, "devices": devices,
                "driven_here": device is not None, "stick": list(device.stick) if device is not None else [0.0, 0.0],
                "history": history,
                "haptic": None if haptic is None else {
                    "moving": haptic.moving, "m_tilde": haptic.m_tilde, "m_max": haptic.m_max,
                    "magnitude": haptic.magnitude, "force": [haptic.fx_dev, haptic.fz_dev],
                    "best": [haptic.best_x, haptic.best_y], "tick": haptic.tick}}

    def scene_at(self, t: float) -> dict:
        """``GET /api/scene?t=``: the scene as it was at sim time t (the look back)."""
        with self.lock:   # the snapshots are immutable: copy the few references, compute outside the lock
            past = self.past.frozen()
        return scene_at(self.world, past, t, self.swarm, author=self.client.author)

    def world_info(self) -> dict:
        xmin, xmax, ymin, ymax = scene.window(self.world.domain)
        return {"kind": self.world.kind, "domain": np.round(self.world.domain, 4).tolist(),
                "window": [xmin, xmax, ymin, ymax], "swarm": self.swarm, "author": self.client.author}

    # ---- the leader, from the page ---------------------------------------------------------------
    def drive(self, x: float, z: float) -> dict:
        """``POST /api/leader``: the stick position; the first call starts the browser device,
        unless another device holds the leader."""
        if self.world.kind != "leader_follower":
            raise ZenswarmError("this swarm runs no leader-follower scenario (start the console with its --scenario)")
        with self.lock:
            others = sorted(self.alive.get("device", set()))
            if self.device is None and others:
                raise ZenswarmError("the leader is already driven by another device (the scenario's scripted "
                                    "path or a terminal); set device = \"keyboard\" in [leader_follower] to drive here")
            if self.device is None:
                self.device = BrowserDevice()
                t = threading.Thread(target=self._run_device, name="console-device", daemon=True)
                t.start()
                self._threads.append(t)
            self.device.set(x, z)
            return {"stick": list(self.device.stick), "deflection_m": list(self.device.sample(0.0))}

    def _run_device(self) -> None:
        from zenswarm.operator.haptic import DeviceProcess

        lf = self.world.leader_follower
        try:
            DeviceProcess(lf, self.device, self.client.opts, self.stop, self.world.duration_s or 1e9).run()
        except ZenswarmError as exc:
            log.warning("console device stopped: %s", exc)
