"""The simworld process: pymunk robots, motion capture, the clock and the shared density.

Thin shell (pattern: ``with session``, callbacks decode and hand over): the physics is
``simworld.world``, the lockstep/watchdog logic ``simworld.lockstep``, the density state
``simworld.density_keeper``. Per tick k it publishes ``Clock``, one ``Pose`` per robot (mocap) and
one ``Frame``; in lockstep it then waits for every live agent's tick-k ``Command`` (or
``sim.tick_timeout_s``), in real time it sleeps to the next period and takes the latest commands
younger than ``sim.watchdog_s``. Then it steps the physics by dt.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from zenswarm.core import keys, running_scenario, wire
from zenswarm.core.clock_offset import ClockOffsets
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.health import HealthBeat
from zenswarm.core.presence import Presence, link_lease_s
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.simworld.density_keeper import DensityKeeper
from zenswarm.simworld.lockstep import Gate, Watchdog
from zenswarm.simworld.world import World

log = logging.getLogger(__name__)

#: the current density (once edited) is published again this often: a host that missed the edit and
#: its repeat on rejoining (its routes to the sim not yet back) takes it then (agents take a version once)
DENSITY_REPEAT_S = 2.0


@dataclass(frozen=True)
class SimSettings:
    mode: str                 # lockstep | realtime
    dt_s: float
    duration_s: float | None  # None: until stopped
    role: str                 # hub | client
    wait_for_agents: bool = True
    density_log: Path | None = None  # the density edit log (restored at start, appended per accepted edit)
    scenario_file: Path | None = None  # answered on keys.scenario: the swarm says what it runs


def settings_from(scenario, mode: str | None, duration: float | None, role: str) -> SimSettings:
    dt = scenario.sim.dt_s or scenario.control.dt
    return SimSettings(mode or scenario.sim.mode, dt, duration, role)


class Sim:
    def __init__(self, scenario, opts: SessionOptions, settings: SimSettings, stop: threading.Event):
        self.scn, self.opts, self.cfg, self.stop = scenario, opts, settings, stop
        s = scenario.sim
        self.rng = np.random.default_rng(s.seed)     # the headings first, then the mocap noise
        self.world = World.for_scenario(scenario, self.rng)
        self.n = len(self.world)
        self.gate = Gate()
        self.watchdog = Watchdog(s.watchdog_s)
        self.keeper = DensityKeeper(scenario.density_field(), lead_s=2 * settings.dt_s if settings.mode == "lockstep"
                                    else max(0.2, 2 * settings.dt_s), log=settings.density_log)
        self.stats = wire.WireStats()
        self.live: set[int] = set()
        self.presence = Presence(self.n, link_lease_s(opts.zenoh_cfg))
        self.clocks = ClockOffsets()      # each commanding source's clock, for the ages
        self.tick, self.t = 0, 0.0
        self._lock = threading.Lock()
        self.ros2 = None      # a ROS 2 run: simworld/ros2_side.py's SimRos2, made in run()
        self.last_poses: np.ndarray | None = None   # the tick's (n, 3) poses, real robots' included
        if scenario.ros2.enabled and scenario.ros2.robot and settings.mode == "lockstep":
            raise ZenswarmError("[[ros2.robot]]: real robots run in real time; set sim.mode = \"realtime\" or pass --realtime")

    # callbacks: decode, validate, hand over ---------------------------------------------------------
    def _on_cmd(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.Command, self.stats)
        if msg is None:
            return
        if keys.agent_id_of(str(sample.key_expr)) != msg.id or msg.id >= self.n:
            self.stats.drop("unknown-id", f"{sample.key_expr}: id {msg.id}")
            return
        late_s = self.clocks.age_s(msg.id, msg.stamp, time.time())   # a skewed clock cancels (core/clock_offset.py)
        if late_s > self.scn.network.max_age_s:
            self.stats.drop("stale", f"cmd from {msg.id} late by {late_s:.3f} s")
            return
        v = (msg.vx_m_s, msg.vy_m_s)
        self.gate.command(msg.tick, msg.id, v)
        self.watchdog.command(msg.id, v, time.monotonic())

    def _on_cmd_batch(self, sample) -> None:
        """A host's commands for its robots: only ids in the range the key names count (wire.unpack)."""
        rng = keys.id_range_of(str(sample.key_expr))
        msg = wire.decode(sample.payload, wire.CommandBatch, self.stats)
        if msg is None or rng is None:
            if rng is None:
                self.stats.drop("unexpected-key", str(sample.key_expr))
            return
        late_s = self.clocks.age_s(rng, msg.stamp, time.time())
        if late_s > self.scn.network.max_age_s:
            self.stats.drop("stale", f"cmds {rng[0]}-{rng[1]} late by {late_s:.3f} s")
            return
        arr = wire.unpack(msg, rng, self.stats)
        if arr is None:
            return
        now = time.monotonic()
        cmds = {i: (vx, vy) for i, vx, vy in zip(arr["id"].tolist(), arr["a"].tolist(), arr["b"].tolist()) if i < self.n}
        self.gate.command_many(msg.tick, cmds)
        for i, v in cmds.items():
            self.watchdog.command(i, v, now)

    def _on_alive(self, sample) -> None:
        with self._lock:
            known = self.presence.on_token(sample) is not None
        if known:
            self._refresh_live()

    def _on_beat(self, sample) -> None:
        with self._lock:
            self.presence.on_beat(sample, time.monotonic(), self.stats)

    def _refresh_live(self) -> set[int]:
        """The robots in the swarm now: a token, and beats not silent for the lease (core/presence.py)."""
        with self._lock:
            live = set(np.flatnonzero(self.presence.present(time.monotonic())).tolist())
            joined, self.live = live - self.live, live
        self.gate.set_live(live)
        if joined and self.keeper.current.version > 0:
            # an agent back from a partition (or a restart) missed the edits published meanwhile:
            # repeat the current state; agents take each version once, so the others ignore it
            self.session.put(keys.density_state(self.opts.swarm), wire.encode(self.keeper.current))
        return live

    def _on_density_query(self, query) -> None:
        for state in self.keeper.states:
            query.reply(keys.density_state(self.opts.swarm), wire.encode(state))

    def _on_edit(self, query) -> None:
        payload = query.payload
        edit = wire.decode(payload, wire.DensityEdit, self.stats) if payload is not None else None
        if edit is None:
            reply = wire.EditReply(ok=False, message="malformed density edit")
        else:
            reply = self._apply_edit(edit)
        query.reply(keys.density_edit(self.opts.swarm), wire.encode(wire.stamped(reply)))

    def _apply_edit(self, edit: wire.DensityEdit) -> wire.EditReply:
        """One edit, from an operator's query or from ROS 2's clicked point: applied, published, logged."""
        ok, message, state = self.keeper.apply(edit, self.t)
        if ok:
            self.session.put(keys.density_state(self.opts.swarm), wire.encode(state))
            log.info("density edit %s %s -> v%d", edit.op, edit.name, state.version)
        return wire.EditReply(ok=ok, message=message, version=state.version, t_effective_s=state.t_effective_s)

    # main loop -----------------------------------------------------------------------------------------
    def run(self) -> dict:
        import zenoh

        swarm = self.opts.swarm
        self.session = session = open_session(self.opts, role=self.cfg.role)
        try:
            token = session.liveliness().declare_token(keys.alive(swarm, "sim", "0"))
            subs = [
                session.declare_subscriber(keys.agent_cmd(swarm), self._on_cmd),
                session.declare_subscriber(keys.cmd_batch(swarm), self._on_cmd_batch),
                session.liveliness().declare_subscriber(keys.alive(swarm, "agent"), self._on_alive, history=True),
                session.declare_subscriber(keys.health(swarm), self._on_beat),
                session.declare_queryable(keys.density_state(swarm), self._on_density_query),
                session.declare_queryable(keys.density_edit(swarm), self._on_edit),
            ]
            if self.cfg.scenario_file is not None:
                subs.append(running_scenario.serve(session, swarm, self.cfg.scenario_file))
            subs.append(HealthBeat(session, self.opts, "sim", figures=lambda: {
                "ticks": self.tick, "drops": sum(self.stats.by_reason.values())}).start())
            pose_pubs = [session.declare_publisher(keys.sim_pose(swarm, i), congestion_control=zenoh.CongestionControl.DROP)
                         for i in range(self.n)]
            frame_pub = session.declare_publisher(keys.sim_frame(swarm))
            clock_pub = session.declare_publisher(keys.sim_clock(swarm))
            if self.scn.ros2.enabled:   # rosbags' types: imported only by a ROS 2 run
                from zenswarm.simworld.ros2_side import SimRos2

                self.ros2 = SimRos2(session, self.scn, self.n, self.cfg.dt_s, self._apply_edit)
            print(f"sim: {self.n} robots, {self.cfg.mode}, dt {self.cfg.dt_s} s, pid {os.getpid()}", flush=True)
            if self.keeper.current.version > 0:
                session.put(keys.density_state(swarm), wire.encode(self.keeper.current))
                print(f"sim: density v{self.keeper.current.version} restored from {self.cfg.density_log}", flush=True)
            self._wait_for_agents()
            result = self._loop(pose_pubs, frame_pub, clock_pub)
            for sub in subs:
                sub.undeclare()
            token.undeclare()
            return result
        finally:
            session.close()

    def _wait_for_agents(self) -> None:
        if not self.cfg.wait_for_agents:
            return
        deadline = time.monotonic() + self.scn.sim.start_timeout_s
        while not self.stop.is_set() and time.monotonic() < deadline:
            if len(self._refresh_live()) >= self.n:
                break
            time.sleep(0.05)
        with self._lock:
            print(f"sim: {len(self.live)}/{self.n} agents alive, starting", flush=True)

    def _publish(self, pose_pubs, frame_pub, clock_pub) -> None:
        now = time.time()
        poses = self.world.poses()
        noise = self.scn.sim.mocap_noise_m
        xy = poses[:, :2] + (self.rng.normal(0, noise, (self.n, 2)) if noise > 0 else 0.0)
        ids = list(range(self.n))
        if self.ros2 is not None:   # real ROS 2 robots: their own poses (no mocap noise), while they are heard
            poses, present = self.ros2.poses(poses)
            real = list(self.ros2.real.ids)
            xy[real], ids = poses[real, :2], np.flatnonzero(present).tolist()
            for i in real:
                self.world.place(i, *poses[i])
        self.last_poses = poses
        clock_pub.put(wire.encode(wire.Clock(stamp=now, tick=self.tick, t_s=self.t, dt_s=self.cfg.dt_s, mode=self.cfg.mode)))
        for i in ids:
            pose_pubs[i].put(wire.encode(wire.Pose(stamp=now, tick=self.tick, t_s=self.t, id=i, x_m=float(xy[i, 0]),
                                                   y_m=float(xy[i, 1]), theta_rad=float(poses[i, 2]))))
        frame_pub.put(wire.encode(wire.Frame(stamp=now, tick=self.tick, t_s=self.t, ids=ids,
                                             x_m=xy[ids, 0].tolist(), y_m=xy[ids, 1].tolist(),
                                             theta_rad=poses[ids, 2].tolist())))
        if self.ros2 is not None:
            self.ros2.publish(self.tick, now, ids, xy[ids], poses[ids, 2])
            self.ros2.publish_density(self.keeper.current, self.keeper.density_at(self.t), self.t)

    def _loop(self, pose_pubs, frame_pub, clock_pub) -> dict:
        dt, lockstep = self.cfg.dt_s, self.cfg.mode == "lockstep"
        timeouts, started = 0, time.monotonic()
        next_wall = next_repeat = time.monotonic()
        while not self.stop.is_set():
            live = self._refresh_live()
            self.gate.begin(self.tick, live)
            if self.keeper.current.version > 0 and time.monotonic() >= next_repeat:
                next_repeat = time.monotonic() + DENSITY_REPEAT_S
                self.session.put(keys.density_state(self.opts.swarm), wire.encode(self.keeper.current))
            self._publish(pose_pubs, frame_pub, clock_pub)
            if self.cfg.duration_s is not None and self.t >= self.cfg.duration_s - 1e-9:
                break  # the final pose is published, so observers see t = duration
            if lockstep:
                if not self.gate.wait(self.scn.sim.tick_timeout_s):
                    timeouts += 1
                    log.warning("tick %d: no command from %s within %.2f s", self.tick, sorted(self.gate.missing()),
                                self.scn.sim.tick_timeout_s)
                commands = self.gate.commands()
            else:
                next_wall += dt
                delay = next_wall - time.monotonic()
                if delay > 0:
                    self.stop.wait(delay)
                else:
                    next_wall = time.monotonic()  # overrun: do not try to catch up
                commands = self.watchdog.commands(time.monotonic())
            if self.ros2 is not None:   # real robots' commands go out as Twist; the world moves the others
                commands = self.ros2.drive(commands, self.last_poses)
            self.world.step(commands, dt)
            self.tick += 1
            self.t = self.tick * dt
        wall = time.monotonic() - started
        return {"ticks": self.tick, "t_s": self.t, "wall_s": wall, "tick_timeouts": timeouts,
                "dropped": dict(self.stats.by_reason)}
