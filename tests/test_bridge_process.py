"""The bridge as a process with 3 simulated vehicles: telemetry on Zenoh, setpoints forwarded,
link loss as liveliness loss, and recovery when the vehicles come back."""

import json
import subprocess
import sys
import threading
import time

import pytest
import zenoh
from mavlink_helpers import free_port_offset

from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, free_port, open_session

pytestmark = pytest.mark.processes

SCENARIO = """
[domain]
polygon = [[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]
[agents]
positions = [[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]]
[uav]
port_offset = {offset}
"""


def fleet(path):
    proc = subprocess.Popen([sys.executable, "-m", "zenswarm.simworld.uav_fleet", "--scenario", str(path)],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert proc.stdout.readline().startswith("{")
    return proc


def wait_for(predicate, timeout):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def test_bridge_with_three_vehicles(tmp_path):
    path = tmp_path / "three.toml"
    path.write_text(SCENARIO.format(offset=free_port_offset(3)))  # fixed ports collide between test runs
    zport = free_port()
    vehicles = fleet(path)
    bridge = subprocess.Popen([sys.executable, "-m", "zenswarm.cli.main", "bridge", str(path), "--hub",
                               "--endpoint", f"tcp/127.0.0.1:{zport}", "--insecure"], stdout=subprocess.PIPE,
                              stderr=subprocess.DEVNULL, text=True)
    lock = threading.Lock()
    states, alive = {}, {}
    try:
        assert bridge.stdout.readline().startswith("{")
        session = open_session(SessionOptions(endpoint=f"tcp/127.0.0.1:{zport}", insecure=True), "client")

        def on_state(sample):
            msg = wire.decode(sample.payload, wire.VehicleState)
            with lock:
                states[msg.id] = msg

        def on_alive(sample):
            with lock:
                alive[str(sample.key_expr).rsplit("/", 1)[1]] = sample.kind == zenoh.SampleKind.PUT

        session.declare_subscriber(keys.uav_state("default"), on_state)
        session.liveliness().declare_subscriber(keys.alive("default", "uav"), on_alive, history=True)
        assert wait_for(lambda: len(states) == 3 and all(s.ready for s in states.values()), 40), states
        assert (states[1].x_m, states[1].y_m) == pytest.approx((3.0, 0.0), abs=0.2)  # world frame via HOME_POSITION
        assert (states[2].x_m, states[2].y_m) == pytest.approx((0.0, 3.0), abs=0.2)
        assert wait_for(lambda: alive == {"0": True, "1": True, "2": True}, 30)
        pub = session.declare_publisher(keys.uav_setpoint("default", 1))
        for _ in range(25):
            pub.put(wire.encode(wire.VehicleSetpoint(id=1, vx_m_s=0.5, vy_m_s=0.0, stamp=time.time())))
            time.sleep(0.1)
        with lock:
            assert states[1].vx_m_s == pytest.approx(0.5, abs=0.1)
            assert abs(states[0].vx_m_s) < 0.1 and abs(states[2].vx_m_s) < 0.1
        vehicles.kill()
        vehicles.wait()
        # 3 s without heartbeat; the deadlines are generous for a loaded machine (waits end when true)
        assert wait_for(lambda: alive == {"0": False, "1": False, "2": False}, 30), alive
        vehicles = fleet(path)  # power-cycled vehicles come back on the ground
        assert wait_for(lambda: alive == {"0": True, "1": True, "2": True}, 30), alive
        session.close()
    finally:
        vehicles.terminate()
        bridge.terminate()
        out, _ = bridge.communicate(timeout=10)
        vehicles.communicate(timeout=10)
    summary = json.loads(out.strip().splitlines()[-1])
    v = summary["vehicles"]
    assert [x["link_losses"] for x in v] == [1, 1, 1]
    assert all(x["bad_datagrams"] == 0 for x in v) and v[1]["setpoints_sent"] > 25
    assert summary["latency_setpoint_to_motion"]["n"] >= 1
