"""A UAV chase deployed over two machines, as a lab with a companion computer runs one: two network
namespaces on one bridge (``netns_helpers.Lab``), ``base`` (router, the simulated fleet, the evader,
and the bridge and pursuers of UAVs 0-5) and ``uav-a`` (router, the bridge and pursuers of UAVs
6-11), each started by its own ``zenswarm launch --deployment lab.toml --machine NAME --credentials
BUNDLE``. The MAVLink links of UAVs 6-11 cross the link between the machines (the fleet at
10.231.0.1, their bridge at 10.231.0.2), as a companion computer's autopilot link would; Zenoh
crosses it between the two routers, mutual TLS and default-deny access control on both."""

import json

import pytest
from netns_helpers import Lab, unavailable
from test_pursuit_scenario import copy_scenario

pytestmark = [pytest.mark.netns, pytest.mark.processes,
              pytest.mark.skipif(unavailable() is not None, reason=unavailable() or "")]

PORT = 7447


@pytest.fixture
def lab():
    try:
        lab = Lab(2)
    except RuntimeError as exc:
        pytest.skip(f"cannot create network namespaces here: {exc}")
    try:
        yield lab
    finally:
        lab.close()


@pytest.mark.timeout(900)
def test_a_companion_computer_bridges_and_flies_its_uavs_over_the_network(lab, tmp_path):
    import subprocess
    import sys

    path = copy_scenario(tmp_path)
    dep = tmp_path / "lab.toml"
    dep.write_text(f"""
[[machine]]
name = "base"
addresses = ["{lab.addresses[0]}"]
roles = ["hub", "sim", "operator"]
ids = "0-5"
port = {PORT}
[[machine]]
name = "uav-a"
addresses = ["{lab.addresses[1]}"]
ids = "6-11"
connect = ["base"]
port = {PORT}
""")
    done = subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "credentials", "init", "--deployment", str(dep),
                           "--dir", str(tmp_path / "c")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr

    def launch(k, name):
        return lab.start(k, "-m", "zenswarm.cli.main", "launch", str(path), "--deployment", str(dep), "--machine",
                         name, "--credentials", str(tmp_path / "c" / "bundles" / name), "--summary",
                         str(tmp_path / f"{name}.json"))

    companion = launch(1, "uav-a")
    base = launch(0, "base")
    out, err = base.communicate(timeout=600)
    assert base.returncode == 0, err[-3000:]
    c_out, c_err = companion.communicate(timeout=120)
    assert companion.returncode == 0, c_err[-3000:]
    chase = json.loads((tmp_path / "base.json").read_text())
    far = json.loads((tmp_path / "uav-a.json").read_text())
    bridge = next(r for r in far["processes"] if r["kind"] == "bridge")
    print(f"\nchase over two namespaces: captured {chase['captured']} by {chase.get('captured_by')} at "
          f"{chase.get('capture_time_s')} s, active {chase['active_sequence']}, ready at start "
          f"{chase['vehicles_ready_at_start']}; setpoints at the vehicles "
          f"{[v['setpoints'] for v in chase['vehicles_commanded']]}; uav-a's bridge sent {bridge['setpoints_sent']}")
    assert chase["vehicles_ready_at_start"] == 12 and chase["captured"], chase["active_sequence"]
    assert all(v["setpoints"] > 0 for v in chase["vehicles_commanded"]), chase["vehicles_commanded"]
    assert far["completed"] and bridge["identity"] == "bridge-6-11"
    assert all(n > 0 for n in bridge["setpoints_sent"]), bridge
