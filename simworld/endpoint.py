"""Real UDP sockets for simulated autopilots: one socket per vehicle, all served by one loop.

Vehicle i binds ``127.0.0.1:listen_base + i`` and sends to ``127.0.0.1:send_base + i`` (PX4 SITL's
onboard-link layout: defaults 14580 + i and 14540 + i), and also answers whichever address last
wrote to it, so a ground station may connect from any port. With more than 40 vehicles the
default bases overlap (14540 + 40 = 14580): pass other bases.

``Fleet.run(stop)`` is the imperative shell: it waits on the sockets until the next tick, hands
every datagram to the vehicle's pure ``Autopilot`` and sends what it returns. Malformed datagrams
are counted (``bad_datagrams``), never fatal.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.mavlink_udp import HOST, parse_datagram
from zenswarm.simworld.autopilot import Autopilot, AutopilotConfig

log = logging.getLogger(__name__)

DEFAULT_SEND_BASE = 14540
DEFAULT_LISTEN_BASE = 14580


@dataclass(frozen=True)
class Ports:
    send_base: int = DEFAULT_SEND_BASE
    listen_base: int = DEFAULT_LISTEN_BASE

    @staticmethod
    def with_offset(offset: int) -> "Ports":
        return Ports(DEFAULT_SEND_BASE + offset, DEFAULT_LISTEN_BASE + offset)

    def check(self, count: int) -> None:
        sends = set(range(self.send_base, self.send_base + count))
        listens = set(range(self.listen_base, self.listen_base + count))
        if sends & listens:
            raise ZenswarmError(f"{count} vehicles: send ports {self.send_base}+i and listen ports "
                                f"{self.listen_base}+i overlap; choose bases at least {count} apart")


def ports_of(scenario) -> Ports:
    """The ports of a scenario's [uav] table (port_offset, listen_base)."""
    ports = Ports.with_offset(scenario.uav.port_offset)
    if scenario.uav.listen_base is not None:
        ports = Ports(ports.send_base, scenario.uav.listen_base)
    return ports


class _Link:
    """One vehicle's socket, parser and counters."""

    def __init__(self, autopilot: Autopilot, index: int, ports: Ports):
        self.autopilot = autopilot
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            self.sock.bind((HOST, ports.listen_base + index))
        except OSError as exc:
            self.sock.close()
            raise ZenswarmError(f"vehicle {index}: cannot bind udp {HOST}:{ports.listen_base + index} "
                                f"({exc.strerror}); another simulator running? choose another port base") from None
        self.remote = (HOST, ports.send_base + index)
        self.peer: tuple[str, int] | None = None
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.out = autopilot.encoder.mav
        self.sent = 0
        self.sent_to_peer = 0  # sent since a ground station / bridge first wrote to us (loss figures)
        self.bad_datagrams = 0
        self.send_errors = 0

    def send(self, messages) -> None:
        for msg in messages:
            data = msg.pack(self.out)
            self.out.seq = (self.out.seq + 1) % 256
            for addr in (self.remote, self.peer):
                if addr is None or (addr is self.peer and addr == self.remote):
                    continue
                try:
                    self.sock.sendto(data, addr)
                    self.sent += 1
                    if self.peer is not None:
                        self.sent_to_peer += 1
                except OSError:
                    self.send_errors += 1  # e.g. ECONNREFUSED on loopback: nobody listening yet

    def receive(self, now: float) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            self.peer = addr
            messages, bad = parse_datagram(self.parser, data)
            self.bad_datagrams += bad
            for msg in messages:
                self.send(self.autopilot.handle(msg, now))

    def close(self) -> None:
        self.sock.close()


class Fleet:
    """N simulated autopilots on real sockets, stepped in real time by one thread."""

    def __init__(self, configs: list[AutopilotConfig], wind, ports: Ports = Ports(), tick_hz: float = 50.0,
                 clock=time.monotonic):
        ports.check(len(configs))
        self.clock = clock
        self.t0 = clock()
        self.tick_s = 1.0 / tick_hz
        self.links: list[_Link] = []
        try:
            for config in configs:
                self.links.append(_Link(Autopilot(config, wind, now=0.0), config.index, ports))
        except Exception:
            self.close()
            raise
        self.selector = selectors.DefaultSelector()
        for link in self.links:
            self.selector.register(link.sock, selectors.EVENT_READ, link)
        self.lock = threading.Lock()  # guards autopilots against readers in other threads

    @property
    def autopilots(self) -> list[Autopilot]:
        return [link.autopilot for link in self.links]

    def now(self) -> float:
        return self.clock() - self.t0

    def run(self, stop: threading.Event, on_tick=None) -> None:
        """Serve until ``stop`` is set; ``on_tick(now, fleet)`` runs after every physics tick."""
        next_tick = self.now()
        while not stop.is_set():
            timeout = max(0.0, next_tick - self.now())
            for key, _ in self.selector.select(timeout):
                with self.lock:
                    key.data.receive(self.now())
            now = self.now()
            if now >= next_tick:
                with self.lock:
                    for link in self.links:
                        link.send(link.autopilot.tick(now))
                if on_tick is not None:
                    on_tick(now, self)
                next_tick = max(next_tick + self.tick_s, now)

    def stats(self) -> list[dict]:
        out = []
        for l in self.links:
            ap = l.autopilot
            span = (ap.last_setpoint_s - ap.first_setpoint_s) if ap.first_setpoint_s is not None else 0.0
            rate = (ap.counters["setpoints"] - 1) / span if span > 0 else 0.0
            out.append({"system_id": ap.config.system_id, "sent": l.sent, "sent_to_peer": l.sent_to_peer,
                        "bad_datagrams": l.bad_datagrams,
                        "send_errors": l.send_errors, "setpoint_rate_hz": round(rate, 2),
                        "failsafe_times_s": [round(t, 2) for t, e in ap.events if e.startswith("failsafe")],
                        **ap.counters})
        return out

    def close(self) -> None:
        for link in self.links:
            link.close()
        sel = getattr(self, "selector", None)
        if sel is not None:
            sel.close()
