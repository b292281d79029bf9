"""The bridge's imperative shell: one UDP socket and one ``VehicleLink`` per UAV, one loop.

Vehicle i is reached as PX4 SITL's offboard link expects: the bridge binds
``host:send_base + i`` (where the vehicle sends, 14540 + i; ``host`` is 127.0.0.1 unless the
vehicle's link comes from another machine) and answers to the address the vehicle's datagrams come
from (14580 + i for the simulated ones). A runner links the vehicles ``ids`` (all of a fleet, or a
companion computer's share of it: several bridges split one fleet by id); it reports and takes
commands by vehicle id. Nothing here knows Zenoh:
``set_velocity`` takes the agents' setpoints, ``on_state(index, link, now)`` hands telemetry out,
and ``on_alive(index, alive)`` reports link loss and recovery; bridge/zenoh_bridge.py wires them
to the wire language.

One loop, batched where 200 vehicles made it count (measured at 200, docs/uav.md): the agents'
setpoints are queued by ``set_velocity`` (any thread, no lock) and taken by the loop before its
poll; a link is polled only when it is due (``VehicleLink.next_poll_at``: every 10 ms tick during
bring-up, about 11 times a second streaming); LOCAL_POSITION_NED (half of what arrives) and the
setpoints sent are read and packed by bridge/frames.py, the messages the link ignores (two in
five) only counted, the rest parsed by pymavlink.

Errors are counted, never fatal: a malformed datagram (``bad_datagrams``), a send that fails
(``send_errors``), a vehicle that refuses its bring-up (``link.error``, logged once).

Latency probe (setpoint-to-motion, bridge/motion_probe.py): when an agent's command changes by
more than ``probe_min_m_s``, the runner remembers the agent's wall-clock stamp and the vehicle's
velocity; the first LOCAL_POSITION_NED whose velocity has covered 10 % of the change from that
velocity to the command closes the probe. This is what the summary reports as setpoint-to-motion
latency: agent -> Zenoh -> bridge -> MAVLink -> vehicle dynamics -> telemetry; beside it, each
probe's floor (the vehicle model's own time for that 10 %, ``floors_s``) and its first leg, agent
stamp to the bridge's receipt (``to_bridge_s``).

A setpoint wakes the loop (a byte on a socket pair, once per batch) and goes out at once, not at
the next 10 ms tick: forwarding waited 5 ms on average for the tick, 10 at worst.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from collections import deque

import numpy as np
from pymavlink.dialects.v20 import common as mav

from zenswarm.bridge.frames import frame_id, unpack_local_position_ned
from zenswarm.bridge.link import IGNORED_IDS, LinkSettings, VehicleLink, vector3
from zenswarm.bridge.motion_probe import MotionProbes
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.mavlink_udp import HOST, parse_datagram

log = logging.getLogger(__name__)
LOCAL_POSITION_NED = mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED


class BridgeRunner:
    def __init__(self, ids, flavour: str = "px4", send_base: int = 14540, listen_base: int = 14580,
                 settings: LinkSettings = LinkSettings(), on_state=None, on_alive=None,
                 probe_min_m_s: float = 0.2, host: str = HOST, tau_s: float = 0.3, accel_max_m_s2: float = 3.0):
        # ids: the vehicle ids this bridge links (an int N: all of 0..N-1); internally row k is vehicle ids[k];
        # tau_s, accel_max_m_s2: the airframe's velocity lag and acceleration cap, for each probe's floor
        self.ids = list(range(ids)) if isinstance(ids, int) else list(ids)
        count = len(self.ids)
        self._row = {vid: k for k, vid in enumerate(self.ids)}
        self.links = [VehicleLink(vid + 1, flavour, settings) for vid in self.ids]
        self.remotes = [(HOST, listen_base + vid) for vid in self.ids]
        self.socks: list[socket.socket] = []
        self.selector = selectors.DefaultSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self._woken = False   # a wake-up byte is on its way: one per batch of setpoints
        self.selector.register(self._wake_r, selectors.EVENT_READ, None)
        for k, vid in enumerate(self.ids):
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            sock.setblocking(False)
            try:
                sock.bind((host, send_base + vid))
            except OSError as exc:
                sock.close()
                self.close()
                raise ZenswarmError(f"bridge: cannot bind udp {host}:{send_base + vid} for vehicle {vid} "
                                    f"({exc.strerror}); is another bridge or ground station on it?") from None
            self.socks.append(sock)
            self.selector.register(sock, selectors.EVENT_READ, k)
        self.parsers = [VehicleLink(0).mav for _ in range(count)]
        for p in self.parsers:
            p.robust_parsing = True
        self.on_state, self.on_alive = on_state, on_alive
        self.bad_datagrams = [0] * count
        self.send_errors = [0] * count
        self._inbox: deque = deque()   # (index, velocity, agent stamp, monotonic, wall) from the agents' thread
        self._due = np.zeros(count)    # when each link's poll next has work (VehicleLink.next_poll_at)
        self._last_cmd = [(0.0, 0.0, 0.0)] * count
        self.probes = MotionProbes(count, tau_s, accel_max_m_s2, probe_min_m_s)
        self.latencies_s = self.probes.latencies_s   # per vehicle, of every closed probe
        self.to_bridge_s: list[float] = []  # agent stamp -> bridge, of every probe opened
        self._alive = [False] * count
        self._reported_errors: set[int] = set()

    # --------------------------------------------------------------- from agents (any thread)
    def links_vehicle(self, vehicle_id: int) -> bool:
        return vehicle_id in self._row

    def set_velocity(self, vehicle_id: int, velocity_world_m_s, stamp_wall: float | None = None) -> None:
        """Queue an agent's setpoint and wake the loop, which forwards it at once."""
        self._inbox.append((self._row[vehicle_id], velocity_world_m_s, stamp_wall, time.monotonic(), time.time()))
        if not self._woken:   # the loop clears it before it takes the inbox: nothing appended after waits
            self._woken = True
            try:
                self._wake_w.send(b"\0")
            except OSError:   # full (the loop is stalled: it takes everything when it runs) or closed
                pass

    def _take_setpoints(self) -> None:
        inbox = self._inbox
        for _ in range(len(inbox)):    # deque.popleft is atomic: appends meanwhile wake the loop again
            i, velocity, stamp_wall, now, wall = inbox.popleft()
            link = self.links[i]
            link.set_velocity(velocity, now)
            v, last = vector3(velocity), self._last_cmd[i]
            if (link.ready and stamp_wall is not None
                    and self.probes.on_setpoint(i, stamp_wall, v, last, link.telemetry.velocity_m_s.tolist())):
                self.to_bridge_s.append(wall - stamp_wall)
            self._last_cmd[i] = v
            self._due[i] = 0.0

    # --------------------------------------------------------------- loop
    def run(self, stop: threading.Event, tick_s: float = 0.01) -> None:
        next_tick = time.monotonic()
        while not stop.is_set():
            woken = False
            for key, _ in self.selector.select(max(0.0, next_tick - time.monotonic())):
                if key.data is None:
                    woken = self._drain_wake()
                else:
                    self._receive(key.data)
            now = time.monotonic()
            if now >= next_tick or woken:
                self._take_setpoints()
                self._poll(now)    # only the links due: those with a new setpoint, between ticks
            if now >= next_tick:
                next_tick = max(next_tick + tick_s, now)

    def _drain_wake(self) -> bool:
        try:
            while self._wake_r.recv(4096):
                pass
        except (BlockingIOError, InterruptedError):
            pass
        self._woken = False
        return True

    def _receive(self, i: int) -> None:
        sock, link = self.socks[i], self.links[i]
        while True:
            try:
                data, addr = sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.bad_datagrams[i] += 1
                return
            self.remotes[i] = addr
            now = time.monotonic()
            head = frame_id(data)     # one valid MAVLink 2 frame: most datagrams
            if head is not None and head[2] == LOCAL_POSITION_NED:   # poll needs nothing from it while ready
                link.on_local_position(head[0], head[1], *unpack_local_position_ned(data), now)
                self._on_position(i, link, now)
                continue
            if head is not None and head[2] in IGNORED_IDS:
                link.on_ignored(head[0])
                continue
            messages, bad = parse_datagram(self.parsers[i], data)
            self.bad_datagrams[i] += bad
            for msg in messages:
                link.on_message(msg, now)
                if msg.get_type() == "LOCAL_POSITION_NED":
                    self._on_position(i, link, now)
            if messages:
                self._due[i] = 0.0

    def _on_position(self, i: int, link: VehicleLink, now: float) -> None:
        self.probes.on_velocity(i, link.telemetry.velocity_m_s.tolist(), time.time())
        if self.on_state is not None:
            self.on_state(self.ids[i], link, now)

    def _poll(self, now: float) -> None:
        for i in np.flatnonzero(self._due <= now).tolist():
            link = self.links[i]
            for msg in link.poll(now):
                data = msg.pack(link.mav)
                link.mav.seq = (link.mav.seq + 1) % 256
                try:
                    self.socks[i].sendto(data, self.remotes[i])
                except OSError:
                    self.send_errors[i] += 1
            if link.alive != self._alive[i]:
                self._alive[i] = link.alive
                log.info("vehicle %d link %s", link.system_id, "up" if link.alive else "lost")   # as its errors name it
                if self.on_alive is not None:
                    self.on_alive(self.ids[i], link.alive)
            if link.error is not None and i not in self._reported_errors:
                self._reported_errors.add(i)
                log.error("%s", link.error)
            self._due[i] = link.next_poll_at(now)

    def stats(self) -> list[dict]:
        """Per-vehicle counters; call it from the loop's thread (or once the loop has returned)."""
        return [{"system_id": link.system_id, "step": link.step, "alive": link.alive,
                 "bad_datagrams": self.bad_datagrams[i], "send_errors": self.send_errors[i],
                 "error": str(link.error) if link.error else None,
                 "loss_vehicle_times_s": list(link.loss_vehicle_times_s), **link.counters}
                for i, link in enumerate(self.links)]

    def close(self) -> None:
        for sock in (*self.socks, self._wake_r, self._wake_w):
            sock.close()
        self.selector.close()
