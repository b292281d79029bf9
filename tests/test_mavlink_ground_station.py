"""One ground station sees and commands the whole simulated fleet (PX4 SITL's port 14550 layout).

`zenswarm sim` brings up the vehicles of a scenario with a [uav] table; each also streams to the
ground-station port and answers commands from there. A pymavlink station listening on that port
(a free one here, 14550 by default) hears every system id of scenarios/pursuit_wind.toml and arms
one vehicle by its system id; the others stay disarmed.
"""

from __future__ import annotations

import json
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

pytestmark = pytest.mark.processes

ROOT = Path(__file__).resolve().parents[1]
OFFSET = 2600  # vehicle i: 17140 + i / 17180 + i onboard, 21170 + i ground station


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FleetGroundStation:
    """A ground station on one UDP port that tells the vehicles apart by system id."""

    def __init__(self, port: int):
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="common")
        self.heartbeats: dict[int, object] = {}

    def listen(self, until=lambda msg: False, timeout: float = 20.0):
        """Read the fleet's messages until ``until(msg)`` holds for one (returned) or time runs out."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            if msg.get_type() == "HEARTBEAT":
                self.heartbeats[msg.get_srcSystem()] = msg
            if until(msg):
                return msg
        return None

    def command(self, sysid: int, cmd: int, *params: float) -> int:
        """COMMAND_LONG addressed to one system id; pymavlink sends it to every vehicle it heard from,
        and only the addressed one acts on it (MAVLink routing by target_system)."""
        p = list(params) + [0.0] * (7 - len(params))
        self.conn.mav.command_long_send(sysid, 1, cmd, 0, *p)
        ack = self.listen(lambda m: m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == sysid
                          and m.command == cmd, timeout=5.0)
        assert ack is not None, f"no COMMAND_ACK from system {sysid}"
        return ack.result

    def armed(self, sysid: int) -> bool:
        return bool(self.heartbeats[sysid].base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)


def test_one_ground_station_sees_all_twelve_vehicles_and_arms_one(tmp_path):
    gcs_port = free_udp_port()
    text = (ROOT / "scenarios" / "pursuit_wind.toml").read_text()
    text = text.replace("port_offset = 0", f"port_offset = {OFFSET}\ngcs_port = {gcs_port}")
    scenario = tmp_path / "pursuit.toml"
    scenario.write_text(text)
    station = FleetGroundStation(gcs_port)
    proc = subprocess.Popen([sys.executable, "-m", "zenswarm.cli.main", "sim", str(scenario), "--endpoint",
                             "tcp/127.0.0.1:1", "--insecure"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert json.loads(proc.stdout.readline()) == {"ready": True, "count": 12}
        station.listen(lambda m: len(station.heartbeats) == 12)
        assert sorted(station.heartbeats) == list(range(1, 13))
        # every vehicle talks from its own port: 18570 + offset + (system id - 1)
        assert {port for _, port in station.conn.clients} == {18570 + OFFSET + i for i in range(12)}
        assert not any(station.armed(s) for s in station.heartbeats)

        assert station.command(5, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0) == mav.MAV_RESULT_ACCEPTED
        station.heartbeats.clear()
        station.listen(lambda m: len(station.heartbeats) == 12 and station.armed(5))
        assert [s for s in sorted(station.heartbeats) if station.armed(s)] == [5]
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=30)
    vehicles = json.loads(out.strip().splitlines()[-1])["vehicles"]
    assert [v["armed"] for v in vehicles] == [i == 4 for i in range(12)]
    assert all(v["gcs_sent"] > 0 for v in vehicles)
    assert vehicles[4]["gcs_peer"][1] == gcs_port
    # people starting it by hand are told where the fleet listens and where it sends
    assert re.search(rf"12 simulated px4 vehicles .*ground station -> udp {gcs_port}", err), err
