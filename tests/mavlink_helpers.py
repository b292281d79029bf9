"""Shared test helpers: start a simulated fleet as a process, talk to it as a ground station."""

from __future__ import annotations

import json
import random
import socket
import subprocess
import sys
import time

from pymavlink import mavutil

NAN = float("nan")


def free_port_offset(count: int) -> int:
    """A MAVLink port offset whose vehicle ports (14580 + offset + i), ground ports (14540 + offset + i)
    and ground-station ports (18570 + offset + i), i < count, are all free on loopback now. A fixed
    offset collides as soon as two test runs share a host (parallel CI jobs, several worktrees): the
    second fleet cannot bind."""
    rng = random.Random()
    for _ in range(200):
        offset = rng.randrange(1000, 65535 - 18570 - count)
        socks = []
        try:
            for port in [base + offset + i for base in (14540, 14580, 18570) for i in range(count)]:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return offset
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no free block of {count} MAVLink port pairs on loopback")


def start_fleet(count: int, offset: int, *extra: str) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, "-m", "zenswarm.simworld.uav_fleet", "--count", str(count),
                             "--port-offset", str(offset), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if not line.startswith("{"):
        proc.kill()
        raise RuntimeError(f"fleet did not start: {line!r} {proc.stderr.read()}")
    return proc


def stop_fleet(proc: subprocess.Popen) -> dict:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        raise
    return json.loads(out.strip().splitlines()[-1])


class GroundStation:
    """A pymavlink ground station on the vehicle's offboard port (14540 + offset + i)."""

    def __init__(self, offset: int, index: int = 0):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{14540 + offset + index}",
                                               source_system=255, source_component=190, dialect="common")
        self.system = index + 1

    def heartbeat(self, timeout=10.0):
        hb = self.conn.wait_heartbeat(timeout=timeout)
        assert hb is not None, "no heartbeat"
        return hb

    def command(self, cmd, *params, timeout=3.0):
        p = list(params) + [NAN] * (7 - len(params))
        self.conn.mav.command_long_send(self.system, 1, cmd, 0, *p)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ack = self.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
            if ack is not None and ack.command == cmd:
                return ack.result
        raise AssertionError(f"no COMMAND_ACK for {cmd}")

    def velocity(self, vn, ve, vd=0.0):
        self.conn.mav.set_position_target_local_ned_send(0, self.system, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED,
                                                         0b0000_1101_1100_0111, 0, 0, 0, vn, ve, vd, 0, 0, 0, 0, 0)

    def latest(self, kind, timeout=3.0):
        """The newest message of ``kind`` after draining what is queued."""
        msg = self.conn.recv_match(type=kind, blocking=True, timeout=timeout)
        while True:
            newer = self.conn.recv_match(type=kind, blocking=False)
            if newer is None:
                return msg
            msg = newer

    def stream(self, seconds, vn, ve, rate=10.0):
        """Send velocity setpoints at ``rate`` for ``seconds``; returns the heartbeats seen meanwhile."""
        end = time.monotonic() + seconds
        beats = []
        while time.monotonic() < end:
            self.velocity(vn, ve)
            tick = time.monotonic() + 1.0 / rate
            while time.monotonic() < tick:
                msg = self.conn.recv_match(blocking=True, timeout=max(0.0, tick - time.monotonic()))
                if msg is not None and msg.get_type() == "HEARTBEAT":
                    beats.append(msg)
        return beats

    def wait(self, predicate, kind, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(type=kind, blocking=True, timeout=0.5)
            if msg is not None and predicate(msg):
                return msg
        return None

    def close(self):
        self.conn.close()
