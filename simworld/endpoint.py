"""Real UDP sockets for simulated autopilots: one socket per vehicle, all served by one loop.

Each vehicle has two links, as a PX4 SITL instance does:

- the *onboard* link (offboard API, MAVSDK, the bridge): vehicle i binds ``127.0.0.1:listen_base + i``
  and sends to ``127.0.0.1:send_base + i`` (defaults 14580 + i and 14540 + i);
- the *ground-station* link: vehicle i binds ``127.0.0.1:gcs_local_base + i`` (18570 + i) and sends
  to the one ground-station port ``gcs_port`` (14550), so a single QGroundControl, MAVProxy or
  pymavlink station listening there sees the whole fleet and commands each vehicle by system id
  (its replies go back to the vehicle's own port, which the datagram's source address names).

A vehicle whose bridge runs on another machine (a companion computer of a deployment,
``runtime/deploy_pursuit.py``) has a *route* (local address, bridge address): its onboard link
binds the local address (this machine's, as the companion computer dials it) and sends to the
bridge's. Each link also answers whichever address last wrote to it, so a client may connect from any port;
a reply goes out on the link its request came in on. With more than 40 vehicles the default
onboard bases overlap (14540 + 40 = 14580): pass other bases.

``Fleet.run(stop)`` is the imperative shell: it waits on the sockets until the next tick, hands
every datagram to the vehicle's pure ``Autopilot`` and sends what it returns; each tick steps every
vehicle at once (``AutopilotArrays.advance``) and sends each vehicle's telemetry due, one datagram
per message. (One datagram per vehicle and tick, as PX4 sends a transmit cycle, was tried: at 200
vehicles with Zenoh and the pursuers beside it, 36-53 % of the frames went missing and no vehicle
finished its bring-up; one per message, 1.8 %.) Malformed datagrams are counted
(``bad_datagrams``), never fatal.
"""

from __future__ import annotations

import logging
import selectors
import socket
import threading
import time
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mav

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.mavlink_udp import HOST, parse_datagram
from zenswarm.simworld.autopilot import Autopilot, AutopilotConfig, fleet_autopilots

log = logging.getLogger(__name__)

DEFAULT_SEND_BASE = 14540
DEFAULT_LISTEN_BASE = 14580
DEFAULT_GCS_PORT = 14550  # the ground station's port: every vehicle's telemetry goes there
DEFAULT_GCS_LOCAL_BASE = 18570  # vehicle i's own end of its ground-station link (PX4 SITL's layout)
#: The simulated autopilots' loop (physics, rules, telemetry) rate. At 50 Hz a setpoint waited up
#: to 20 ms for the step that flies it, motion showed in 20 ms quanta and 20 Hz telemetry went out
#: 40 and 60 ms apart; at 100 Hz (PX4's controllers run at 250 Hz and more) setpoint-to-motion's
#: p99 fell from 116 to 94 ms at 50 UAVs (probes the machine's load did not delay, docs/uav.md), at
#: about the same fleet CPU (the step is one array operation; the telemetry, per message, is most of it).
TICK_HZ = 100.0


@dataclass(frozen=True)
class Ports:
    """UDP ports of a fleet; ``gcs_port = 0`` turns the ground-station links off.

    >>> Ports.with_offset(1000)
    Ports(send_base=15540, listen_base=15580, gcs_port=14550, gcs_local_base=19570)
    """

    send_base: int = DEFAULT_SEND_BASE
    listen_base: int = DEFAULT_LISTEN_BASE
    gcs_port: int = DEFAULT_GCS_PORT
    gcs_local_base: int = DEFAULT_GCS_LOCAL_BASE

    @staticmethod
    def with_offset(offset: int, gcs_port: int = DEFAULT_GCS_PORT) -> "Ports":
        """All of a fleet's own ports shifted by ``offset``; the ground station's port stays where it is."""
        return Ports(DEFAULT_SEND_BASE + offset, DEFAULT_LISTEN_BASE + offset, gcs_port,
                     DEFAULT_GCS_LOCAL_BASE + offset)

    def check(self, count: int) -> None:
        ranges = {"send": self.send_base, "listen": self.listen_base}
        if self.gcs_port:
            ranges["ground-station local"] = self.gcs_local_base
        for name, base in ranges.items():
            if not (0 < base and base + count - 1 <= 65535):
                raise ZenswarmError(f"{count} vehicles: {name} ports {base}+i leave the UDP range 1..65535; "
                                    f"choose a smaller uav.port_offset")
        names = list(ranges)
        for a, name_a in enumerate(names):
            for name_b in names[a + 1:]:
                if abs(ranges[name_a] - ranges[name_b]) < count:
                    raise ZenswarmError(f"{count} vehicles: {name_a} ports {ranges[name_a]}+i and {name_b} ports "
                                        f"{ranges[name_b]}+i overlap; choose bases at least {count} apart")
        if self.gcs_port and self.gcs_local_base <= self.gcs_port < self.gcs_local_base + count:
            raise ZenswarmError(f"uav.gcs_port {self.gcs_port} lies among the vehicles' own ground-station ports "
                                f"{self.gcs_local_base}+i")


def ports_of(scenario) -> Ports:
    """The ports of a scenario's [uav] table (port_offset, listen_base, gcs_port)."""
    ports = Ports.with_offset(scenario.uav.port_offset, scenario.uav.gcs_port)
    if scenario.uav.listen_base is not None:
        ports = replace(ports, listen_base=scenario.uav.listen_base)
    return ports


class _Channel:
    """One UDP link of a vehicle: its bound socket, where it sends, and who last wrote to it."""

    def __init__(self, name: str, index: int, local_port: int, remote_port: int,
                 route: tuple[str, str] = (HOST, HOST)):
        self.name = name
        local, remote = route
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        try:
            self.sock.bind((local, local_port))
        except OSError as exc:
            self.sock.close()
            raise ZenswarmError(f"vehicle {index}: cannot bind udp {local}:{local_port} for its {name} link "
                                f"({exc.strerror}); another simulator running? choose another port base") from None
        self.remote = (remote, remote_port)
        self.peer: tuple[str, int] | None = None
        self.sent = 0
        self.sent_to_peer = 0  # sent since a client first wrote to this link (loss figures)
        self.send_errors = 0

    def send(self, data: bytes) -> None:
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


class _Link:
    """One vehicle: its autopilot, its onboard and ground-station channels, parser and counters."""

    def __init__(self, autopilot: Autopilot, index: int, ports: Ports, route: tuple[str, str] = (HOST, HOST)):
        self.autopilot = autopilot
        self.onboard = _Channel("onboard", index, ports.listen_base + index, ports.send_base + index, route)
        self.channels = [self.onboard]
        if ports.gcs_port:
            try:
                self.channels.append(_Channel("ground-station", index, ports.gcs_local_base + index, ports.gcs_port))
            except ZenswarmError:
                self.onboard.sock.close()
                raise
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.out = autopilot.encoder.mav
        self.bad_datagrams = 0

    @property
    def sock(self) -> socket.socket:
        return self.onboard.sock

    @property
    def gcs(self) -> _Channel | None:
        return self.channels[1] if len(self.channels) > 1 else None

    def _pack(self, msg) -> bytes:
        data = msg.pack(self.out)
        self.out.seq = (self.out.seq + 1) % 256
        return data

    def send(self, messages, channels=None) -> None:
        """Telemetry goes out on every link; a reply only on the link its request came in on."""
        for msg in messages:
            data = self._pack(msg)
            for channel in channels or self.channels:
                channel.send(data)

    def receive(self, channel: _Channel, now: float) -> None:
        while True:
            try:
                data, addr = channel.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            channel.peer = addr
            messages, bad = parse_datagram(self.parser, data)
            self.bad_datagrams += bad
            for msg in messages:
                self.send(self.autopilot.handle(msg, now), (channel,))

    def close(self) -> None:
        for channel in self.channels:
            channel.sock.close()


class Fleet:
    """N simulated autopilots on real sockets, stepped in real time by one thread."""

    def __init__(self, configs: list[AutopilotConfig], wind, ports: Ports = Ports(), tick_hz: float = TICK_HZ,
                 clock=time.monotonic, routes: dict[int, tuple[str, str]] | None = None):
        """``routes``: vehicle id -> (local address, bridge address) for the vehicles whose bridge
        runs on another machine; the others stay on loopback."""
        routes = routes or {}
        ports.check(len(configs))
        self.clock = clock
        self.t0 = clock()
        self.tick_s = 1.0 / tick_hz
        self.links: list[_Link] = []
        members = fleet_autopilots(configs, wind, now=0.0)
        self.state = members[0].state if members else None
        try:
            for config, autopilot in zip(configs, members):
                self.links.append(_Link(autopilot, config.index, ports, routes.get(config.index, (HOST, HOST))))
        except Exception:
            self.close()
            raise
        self.selector = selectors.DefaultSelector()
        for link in self.links:
            for channel in link.channels:
                self.selector.register(channel.sock, selectors.EVENT_READ, (link, channel))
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
                link, channel = key.data
                with self.lock:
                    link.receive(channel, self.now())
            now = self.now()
            if now >= next_tick:
                with self.lock:
                    if self.state is not None:
                        self.state.advance(now)
                        for row, msg_ids in self.state.due(now):
                            link = self.links[row]
                            link.send(link.autopilot.telemetry(msg_ids, now))
                if on_tick is not None:
                    on_tick(now, self)
                next_tick = max(next_tick + self.tick_s, now)

    def stats(self) -> list[dict]:
        out = []
        for l in self.links:
            ap = l.autopilot
            span = (ap.last_setpoint_s - ap.first_setpoint_s) if ap.first_setpoint_s is not None else 0.0
            rate = (ap.counters["setpoints"] - 1) / span if span > 0 else 0.0
            gcs = l.gcs
            out.append({"system_id": ap.config.system_id, "sent": l.onboard.sent, "sent_to_peer": l.onboard.sent_to_peer,
                        "bad_datagrams": l.bad_datagrams,
                        "send_errors": l.onboard.send_errors, "setpoint_rate_hz": round(rate, 2),
                        "gcs_sent": gcs.sent if gcs else 0, "gcs_peer": list(gcs.peer) if gcs and gcs.peer else None,
                        "failsafe_times_s": [round(t, 2) for t, e in ap.events if e.startswith("failsafe")],
                        **ap.counters})
        return out

    def close(self) -> None:
        for link in self.links:
            link.close()
        sel = getattr(self, "selector", None)
        if sel is not None:
            sel.close()
