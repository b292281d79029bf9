"""The leader and follower agent roles of the leader-follower loop (one process per robot).

Thin shell around ``hsi.roles`` (pattern: ``with session``, callbacks only decode and store). Per
sim tick k, on its own mocap ``Pose``:

1. publish its ``AgentState`` (position at tick k) on its state key;
2. follower: wait (lockstep, at most ``network.round_timeout_s``) for the tick-k state of every
   live neighbour, then command ``keep_distances`` over the neighbours heard within
   ``network.max_age_s``; leader: wait likewise for the device's tick-k ``LeaderInput`` (only
   while a device is alive) and command its velocity, or zero when the input is stale;
3. publish the tick-k ``Command`` (simworld's lockstep gate waits for it).
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time

from zenswarm.core import keys, wire
from zenswarm.core.ages import AgeHistogram
from zenswarm.core.geometry import plausible_position
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.hsi.followers import desired_lengths, neighbour_table
from zenswarm.hsi.roles import follower_command, leader_command

log = logging.getLogger(__name__)


class Inbox:
    """What the callbacks hand to the loop; one condition variable wakes it."""

    def __init__(self):
        self.cond = threading.Condition()
        self.pose: wire.Pose | None = None
        self.states: dict[int, wire.AgentState] = {}
        self.inputs: dict[int, wire.LeaderInput] = {}
        self.latest_input: wire.LeaderInput | None = None
        self.live_agents: set[int] = set()
        self.device_alive = False

    def put(self, **changes) -> None:
        with self.cond:
            for name, value in changes.items():
                setattr(self, name, value)
            self.cond.notify_all()


class LeaderFollowerAgent:
    def __init__(self, scenario, settings, agent_id: int, opts: SessionOptions, stop: threading.Event, session=None):
        self.scn, self.lf, self.id, self.opts, self.stop = scenario, settings, agent_id, opts, stop
        self.session = session          # a host's shared session (agents/thread_host.py), else its own
        self.role = "leader" if agent_id in settings.leaders else "follower"
        edges = [tuple(e) for e in settings.edges]
        self.desired = neighbour_table(edges, desired_lengths(settings.positions, edges), agent_id)
        self.lockstep = scenario.sim.mode == "lockstep"
        self.domain = scenario.domain_polygon()
        self.inbox = Inbox()
        self.stats = wire.WireStats()
        self.ages = AgeHistogram()
        self.sent = 0

    # callbacks ---------------------------------------------------------------------------------------
    def _on_pose(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.Pose, self.stats)
        if msg is not None and msg.id == self.id:
            self.inbox.put(pose=msg)

    def _on_state(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.AgentState, self.stats)
        if msg is None or msg.id not in self.desired or keys.agent_id_of(str(sample.key_expr)) != msg.id:
            return
        if not plausible_position(self.domain, msg.x_m, msg.y_m):  # a follower would chase it at vmax
            self.stats.drop("out-of-domain", f"agent {msg.id} reports ({msg.x_m:.6g}, {msg.y_m:.6g})")
            return
        self.ages.add(wire.age_s(msg))
        with self.inbox.cond:
            old = self.inbox.states.get(msg.id)
            if old is None or msg.tick >= old.tick:
                self.inbox.states[msg.id] = msg
            self.inbox.cond.notify_all()

    def _on_input(self, sample) -> None:
        msg = wire.decode(sample.payload, wire.LeaderInput, self.stats)
        if msg is None or msg.id != self.id:
            return
        self.ages.add(wire.age_s(msg))
        with self.inbox.cond:
            self.inbox.inputs[msg.tick] = msg
            for old in [t for t in self.inbox.inputs if t < msg.tick - 50]:
                del self.inbox.inputs[old]
            if self.inbox.latest_input is None or msg.seq > self.inbox.latest_input.seq:
                self.inbox.latest_input = msg
            self.inbox.cond.notify_all()

    def _on_alive(self, sample) -> None:
        kind_name = keys.alive_of(str(sample.key_expr))
        if kind_name is None:
            return
        put = str(sample.kind).endswith("PUT")      # zenoh 1.x SampleKind has no .name
        with self.inbox.cond:
            kind, name = kind_name
            if kind == "agent" and name.isdigit():
                (self.inbox.live_agents.add if put else self.inbox.live_agents.discard)(int(name))
            elif kind == "device":
                self.inbox.device_alive = put
            self.inbox.cond.notify_all()

    # loop --------------------------------------------------------------------------------------------
    def _region(self, x: float, y: float) -> tuple[int, int]:
        size = self.scn.network.region_size_m
        return (math.floor(x / size), math.floor(y / size))

    def _follower_velocity(self, pose: wire.Pose):
        ib = self.inbox
        with ib.cond:
            if self.lockstep:
                def ready():
                    return all(j in ib.states and ib.states[j].tick >= pose.tick
                               for j in self.desired if j in ib.live_agents)
                ib.cond.wait_for(ready, self.scn.network.round_timeout_s)
            heard = {j: ((m.x_m, m.y_m), m.stamp) for j, m in ib.states.items()}
        return follower_command((pose.x_m, pose.y_m), heard, self.desired, time.time(), self.lf,
                                self.scn.network.max_age_s)

    def _leader_velocity(self, pose: wire.Pose):
        ib = self.inbox
        with ib.cond:
            if self.lockstep:
                ib.cond.wait_for(lambda: pose.tick in ib.inputs or not ib.device_alive,
                                 self.scn.network.round_timeout_s)
            msg = ib.inputs.get(pose.tick, ib.latest_input)
        if msg is None:
            return (0.0, 0.0)
        return leader_command((msg.vx_m_s, msg.vy_m_s), msg.stamp, time.time(), self.scn.network.max_age_s)

    def run(self) -> dict:
        swarm = self.opts.swarm
        own = self.session is None
        session = open_session(self.opts, role="client") if own else self.session
        token, subs = None, []
        try:
            token = session.liveliness().declare_token(keys.alive(swarm, "agent", self.id))
            subs += [session.declare_subscriber(keys.sim_pose(swarm, self.id), self._on_pose),
                     session.liveliness().declare_subscriber(keys.alive(swarm), self._on_alive, history=True)]
            if self.role == "follower":
                subs.append(session.declare_subscriber(keys.agent_state_sub(swarm), self._on_state))
            else:
                subs.append(session.declare_subscriber(keys.leader_input(swarm), self._on_input))
            cmd_pub = session.declare_publisher(keys.agent_cmd(swarm, self.id))
            if own:       # a process of its own: its row of the fleet's health (ticks: commands sent)
                subs.append(HealthBeat(session, self.opts, "agent", [self.id], lambda: {"ticks": self.sent}).start())
            last_tick = -1
            while not self.stop.is_set():
                with self.inbox.cond:
                    self.inbox.cond.wait_for(lambda: self.inbox.pose is not None and self.inbox.pose.tick > last_tick,
                                             0.5)
                    pose = self.inbox.pose
                if pose is None or pose.tick <= last_tick:
                    continue
                last_tick = pose.tick
                session.put(keys.agent_state(swarm, self.id, self._region(pose.x_m, pose.y_m)),
                            wire.encode(wire.AgentState(stamp=time.time(), tick=pose.tick, id=self.id,
                                                        x_m=pose.x_m, y_m=pose.y_m)))
                v = self._follower_velocity(pose) if self.role == "follower" else self._leader_velocity(pose)
                cmd_pub.put(wire.encode(wire.Command(stamp=time.time(), tick=pose.tick, id=self.id,
                                                     vx_m_s=float(v[0]), vy_m_s=float(v[1]))))
                self.sent += 1
        finally:
            for sub in subs:
                sub.undeclare()
            if token is not None:
                token.undeclare()
            if own:
                session.close()
        return {"id": self.id, "pid": os.getpid(), "role": self.role, "commands": self.sent, "sent": self.sent,
                "received": self.stats.received, "dropped_malformed": self.stats.malformed,
                "dropped_stale": self.stats.stale, "age_p50_ms": self.ages.percentile_ms(50),
                "age_p99_ms": self.ages.percentile_ms(99), "dropped": dict(self.stats.by_reason)}
