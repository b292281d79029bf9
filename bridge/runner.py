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

Errors are counted, never fatal: a malformed datagram (``bad_datagrams``), a send that fails
(``send_errors``), a vehicle that refuses its bring-up (``link.error``, logged once).

Latency probe (setpoint-to-motion): when an agent's command changes by more than
``probe_min_m_s``, the runner remembers the agent's wall-clock stamp and the vehicle's velocity;
the first LOCAL_POSITION_NED whose velocity has moved 10 % of the way towards the change closes
the probe. This is what the summary reports as setpoint-to-motion latency: agent -> Zenoh ->
bridge -> MAVLink -> vehicle dynamics (tau = 0.3 s lag included) -> telemetry. Its first leg,
agent stamp to the bridge's receipt, is kept beside it (``to_bridge_s``): what the rest leaves
is the MAVLink side's share.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from dataclasses import dataclass

import numpy as np

from zenswarm.bridge.link import LinkSettings, VehicleLink
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.mavlink_udp import HOST, parse_datagram

log = logging.getLogger(__name__)


@dataclass
class _Probe:
    stamp_wall: float
    v0: np.ndarray
    dv: np.ndarray


class BridgeRunner:
    def __init__(self, ids, flavour: str = "px4", send_base: int = 14540, listen_base: int = 14580,
                 settings: LinkSettings = LinkSettings(), on_state=None, on_alive=None,
                 probe_min_m_s: float = 0.2, host: str = HOST):
        # ids: the vehicle ids this bridge links (an int N: all of 0..N-1); internally row k is vehicle ids[k]
        self.ids = list(range(ids)) if isinstance(ids, int) else list(ids)
        count = len(self.ids)
        self._row = {vid: k for k, vid in enumerate(self.ids)}
        self.links = [VehicleLink(vid + 1, flavour, settings) for vid in self.ids]
        self.remotes = [(HOST, listen_base + vid) for vid in self.ids]
        self.socks: list[socket.socket] = []
        self.selector = selectors.DefaultSelector()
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
        self.lock = threading.Lock()
        self.bad_datagrams = [0] * count
        self.send_errors = [0] * count
        self.probe_min = probe_min_m_s
        self._last_cmd = [np.zeros(3) for _ in range(count)]
        self._probes: list[_Probe | None] = [None] * count
        self.latencies_s: list[list[float]] = [[] for _ in range(count)]
        self.to_bridge_s: list[float] = []  # agent stamp -> bridge, of every probe opened
        self._alive = [False] * count
        self._reported_errors: set[int] = set()

    # --------------------------------------------------------------- from agents (any thread)
    def links_vehicle(self, vehicle_id: int) -> bool:
        return vehicle_id in self._row

    def set_velocity(self, vehicle_id: int, velocity_world_m_s, stamp_wall: float | None = None) -> None:
        index = self._row[vehicle_id]
        v = np.zeros(3)
        given = np.asarray(velocity_world_m_s, dtype=float).reshape(-1)
        v[: len(given)] = given
        now = time.monotonic()
        with self.lock:
            link = self.links[index]
            link.set_velocity(v, now)
            dv = v - self._last_cmd[index]
            if (self._probes[index] is None and link.ready and stamp_wall is not None
                    and float(np.linalg.norm(dv)) > self.probe_min):
                self._probes[index] = _Probe(stamp_wall, link.telemetry.velocity_m_s.copy(), dv)
                self.to_bridge_s.append(time.time() - stamp_wall)
            self._last_cmd[index] = v

    # --------------------------------------------------------------- loop
    def run(self, stop: threading.Event, tick_s: float = 0.01) -> None:
        next_tick = time.monotonic()
        while not stop.is_set():
            for key, _ in self.selector.select(max(0.0, next_tick - time.monotonic())):
                self._receive(key.data)
            now = time.monotonic()
            if now >= next_tick:
                self._poll(now)
                next_tick = max(next_tick + tick_s, now)

    def _receive(self, i: int) -> None:
        sock = self.socks[i]
        while True:
            try:
                data, addr = sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.bad_datagrams[i] += 1
                return
            self.remotes[i] = addr
            messages, bad = parse_datagram(self.parsers[i], data)
            self.bad_datagrams[i] += bad
            now = time.monotonic()
            with self.lock:
                link = self.links[i]
                for msg in messages:
                    link.on_message(msg, now)
                    if msg.get_type() == "LOCAL_POSITION_NED":
                        self._close_probe(i, link)
                        if self.on_state is not None:
                            self.on_state(self.ids[i], link, now)

    def _close_probe(self, i: int, link: VehicleLink) -> None:
        probe = self._probes[i]
        if probe is None:
            return
        moved = link.telemetry.velocity_m_s - probe.v0
        if float(moved @ probe.dv) >= 0.1 * float(probe.dv @ probe.dv):
            self.latencies_s[i].append(time.time() - probe.stamp_wall)
            self._probes[i] = None
        elif time.time() - probe.stamp_wall > 5.0:
            self._probes[i] = None  # never reached (saturated by wind, or overridden): drop it

    def _poll(self, now: float) -> None:
        with self.lock:
            for i, link in enumerate(self.links):
                out = link.poll(now)
                for msg in out:
                    data = msg.pack(link.mav)
                    link.mav.seq = (link.mav.seq + 1) % 256
                    try:
                        self.socks[i].sendto(data, self.remotes[i])
                    except OSError:
                        self.send_errors[i] += 1
                if link.alive != self._alive[i]:
                    self._alive[i] = link.alive
                    log.info("vehicle %d link %s", i + 1, "up" if link.alive else "lost")
                    if self.on_alive is not None:
                        self.on_alive(self.ids[i], link.alive)
                if link.error is not None and i not in self._reported_errors:
                    self._reported_errors.add(i)
                    log.error("%s", link.error)

    def stats(self) -> list[dict]:
        with self.lock:
            return [{"system_id": link.system_id, "step": link.step, "alive": link.alive,
                     "bad_datagrams": self.bad_datagrams[i], "send_errors": self.send_errors[i],
                     "error": str(link.error) if link.error else None,
                     "loss_vehicle_times_s": list(link.loss_vehicle_times_s), **link.counters}
                    for i, link in enumerate(self.links)]

    def close(self) -> None:
        for sock in self.socks:
            sock.close()
        self.selector.close()
