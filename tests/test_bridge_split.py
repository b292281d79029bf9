"""Several bridges split one fleet (``zenswarm bridge --ids``), as companion computers do: two
bridges over disjoint ids, each with its own identity under the hub's access control, serve one
simulated fleet of real MAVLink/UDP vehicles, and every vehicle flies its own setpoint."""

import json
import subprocess
import sys
import threading
import time

import pytest
from mavlink_helpers import free_port_offset
from runtime_helpers import stop, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.identity import Identity, agent_identity, bridge_identity
from zenswarm.core.session import SessionOptions, free_port, open_session
from zenswarm.runtime.credentials import ensure_credentials

SW = "split"
SCENARIO = """
[domain]
polygon = [[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]
[agents]
positions = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0], [3.0, 3.0]]
[uav]
port_offset = {offset}
gcs_port = 0
"""


def test_an_id_outside_the_scenario_is_one_line(tmp_path):
    path = tmp_path / "four.toml"
    path.write_text(SCENARIO.format(offset=free_port_offset(4)))
    p = zenswarm("bridge", str(path), "--ids", "2-7", "--insecure", "--endpoint", f"tcp/127.0.0.1:{free_port()}")
    out, err = p.communicate(timeout=300)   # a loaded machine: starting Python alone took 57 s once
    assert p.returncode == 2, err
    assert err.strip().splitlines() == ["error: --ids 2-7: ids must be in 0..3 for this scenario"]


@pytest.mark.processes
def test_two_bridges_over_disjoint_ids_serve_one_fleet(tmp_path):
    path = tmp_path / "four.toml"
    path.write_text(SCENARIO.format(offset=free_port_offset(4)))
    port = free_port()
    folder = tmp_path / "c"
    ensure_credentials(folder, [Identity("hub", "hub"), bridge_identity([0, 1]), bridge_identity([2, 3]),
                                agent_identity(range(4))], SW)
    session_args = ["--swarm", SW, "--endpoint", f"tls/127.0.0.1:{port}"]
    hub = subprocess.Popen([sys.executable, "-m", "zenswarm.runtime.hub", *session_args, "--credentials",
                            str(folder / "hub")], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    fleet = subprocess.Popen([sys.executable, "-m", "zenswarm.simworld.uav_fleet", "--scenario", str(path)],
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    bridges = []
    lock = threading.Lock()
    states: dict[int, wire.VehicleState] = {}
    try:
        assert "hub listening" in hub.stdout.readline()
        assert fleet.stdout.readline().startswith("{")
        for ids in ("0-1", "2-3"):
            lo, hi = map(int, ids.split("-"))
            bridges.append(zenswarm("bridge", str(path), "--ids", ids, *session_args, "--credentials",
                                    str(folder / bridge_identity(range(lo, hi + 1)).name)))
        for b in bridges:
            ready = json.loads(b.stdout.readline())
            assert ready["ready"]
        session = open_session(SessionOptions(SW, f"tls/127.0.0.1:{port}", credentials=folder / "agents-0-3"),
                               "client")

        def on_state(sample):
            msg = wire.decode(sample.payload, wire.VehicleState)
            if msg is not None:
                with lock:
                    states[msg.id] = msg

        for i in range(4):       # its rights name each of its UAVs, not the wildcard
            session.declare_subscriber(keys.uav_state(SW, i), on_state)
        assert wait_until(lambda: len(states) == 4 and all(s.ready for s in states.values()), 120), states
        pubs = [session.declare_publisher(keys.uav_setpoint(SW, i)) for i in range(4)]
        wanted = {i: (0.3 + 0.1 * i, -0.2) for i in range(4)}     # a different velocity for every vehicle

        def flying():
            for i, pub in enumerate(pubs):
                pub.put(wire.encode(wire.VehicleSetpoint(id=i, vx_m_s=wanted[i][0], vy_m_s=wanted[i][1],
                                                         stamp=time.time())))
            with lock:
                return all(abs(states[i].vx_m_s - vx) < 0.05 and abs(states[i].vy_m_s - vy) < 0.05
                           for i, (vx, vy) in wanted.items())

        assert wait_until(flying, 30, interval=0.1), {i: (s.vx_m_s, s.vy_m_s) for i, s in states.items()}
        session.close()
    finally:
        outs = [stop(b, 30)[0] for b in bridges]
        fleet_out, _ = stop(fleet, 30)
        stop(hub)
    summaries = [json.loads(o.strip().splitlines()[-1]) for o in outs]
    assert [s["ids"] for s in summaries] == [[0, 1], [2, 3]]
    assert [[v["system_id"] for v in s["vehicles"]] for s in summaries] == [[1, 2], [3, 4]]
    assert all(v["setpoints_sent"] > 0 and v["bad_datagrams"] == 0 for s in summaries for v in s["vehicles"])
    vehicles = json.loads(fleet_out.strip().splitlines()[-1])["vehicles"]
    assert [v["setpoints"] > 0 for v in vehicles] == [True] * 4    # the vehicles' own count: each one commanded
