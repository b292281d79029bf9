"""UAV pursuit over a deployment: a companion computer runs its UAVs' bridge and pursuers, the sim's
machine the fleet and the evader. The plan without processes, the bridges' per-UAV rights, and a
chase over two "machines" on loopback (127.0.0.1 and 127.0.0.2, one router each, mutual TLS, the
MAVLink of UAVs 6-11 crossing from the fleet at 127.0.0.1 to their bridge at 127.0.0.2)."""

import json

import pytest
from runtime_helpers import stop, zenswarm
from test_pursuit_scenario import copy_scenario
from test_security import permits

from zenswarm.core import keys
from zenswarm.core.acl import acl_config
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import parse_identity
from zenswarm.core.session import free_port
from zenswarm.runtime.deploy import enforced_by, parse_deployment
from zenswarm.runtime.deploy_pursuit import pursuit_plan

DEPLOYMENT = """
[[machine]]
name = "base"
addresses = ["127.0.0.1"]
roles = ["hub", "sim", "operator"]
ids = "0-5"
port = {p0}
[[machine]]
name = "uav-a"
addresses = ["127.0.0.2"]
ids = "6-11"
connect = ["base"]
port = {p1}
"""


def test_each_uav_is_bridged_and_flown_on_the_machine_its_ids_name():
    dep = parse_deployment(DEPLOYMENT.format(p0=7447, p1=7448))
    base, comp = pursuit_plan(dep, "base", 12), pursuit_plan(dep, "uav-a", 12)
    assert [(q.kind, q.identity, q.ids) for q in comp.processes] == [
        ("bridge", "bridge-6-11", tuple(range(6, 12))), ("pursuers", "agents-6-11", tuple(range(6, 12)))]
    assert [q.kind for q in base.processes] == ["fleet", "bridge", "pursuers", "evader"]
    fleet = base.processes[0]
    assert fleet.args == ("--bridge-at", "6-11=127.0.0.2", "--mavlink-address", "127.0.0.1")
    assert comp.processes[0].args == ("--ids", "6-11", "--mavlink-address", "127.0.0.2")
    assert all(q.endpoints == ("tls/127.0.0.1:7448", "tls/127.0.0.1:7447") for q in comp.processes)
    # each router enforces the identities attached to it, the UAV ones included
    assert {"fleet", "evader", "bridge-0-5", "agents-0-5", "bridge-6-11", "agents-6-11"} <= set(base.base.router.enforces)
    assert {"bridge-6-11", "agents-6-11"} <= set(comp.base.router.enforces)
    assert "fleet" not in comp.base.router.enforces
    with pytest.raises(ZenswarmError, match=r"robots 6-11 are placed \(on uav-a\) but the scenario has only 6"):
        pursuit_plan(dep, "uav-a", 6)
    names_only = parse_deployment(DEPLOYMENT.format(p0=7447, p1=7448).replace('["127.0.0.2"]', '["uav-a.lab"]'))
    with pytest.raises(ZenswarmError, match="machine 'uav-a' links UAVs over MAVLink/UDP across machines and needs "
                                            "an IP address"):
        pursuit_plan(names_only, "base", 12)


@pytest.mark.parametrize("name, key, ok", [
    ("bridge-6-11", keys.uav_state("lab", 6), True),           # a companion computer's bridge: its own UAVs
    ("bridge-6-11", keys.uav_state("lab", 5), False),          # never another machine's
    ("bridge-6-11", keys.uav_state("lab"), False),             # nor all at once
    ("bridge-6-11", keys.uav_setpoint("lab", 7), False),       # it carries setpoints, never makes them
])
def test_a_bridge_of_some_uavs_publishes_only_their_telemetry(name, key, ok):
    dep = parse_deployment(DEPLOYMENT.format(p0=7447, p1=7448))
    acl = acl_config("lab", enforced_by(dep, "uav-a"))
    assert permits(acl, name, "ingress", "put", key) is ok


def test_a_bridge_of_some_uavs_hears_only_their_setpoints_and_holds_only_their_tokens():
    acl = acl_config("lab", [parse_identity("bridge-6-11")])
    hears = lambda key: permits(acl, "bridge-6-11", "egress", "put", key)  # noqa: E731
    assert hears(keys.uav_setpoint("lab", 11)) and not hears(keys.uav_setpoint("lab", 5))
    token = lambda key: permits(acl, "bridge-6-11", "ingress", "liveliness_token", key)  # noqa: E731
    assert token(keys.alive("lab", "uav", 6)) and not token(keys.alive("lab", "uav", 0))


def test_the_dry_run_prints_a_companion_computers_part(tmp_path):
    path = copy_scenario(tmp_path)
    (tmp_path / "lab.toml").write_text(DEPLOYMENT.format(p0=7447, p1=7448))
    p = zenswarm("launch", str(path), "--deployment", str(tmp_path / "lab.toml"), "--machine", "uav-a", "--dry-run",
                 "--json")
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    plan = json.loads(out)
    assert [(q["name"], q["identity"], q["ids"]) for q in plan["processes"]] == [
        ("bridge-6-11", "bridge-6-11", "6-11"), ("pursuers-6-11", "agents-6-11", "6-11")]


@pytest.mark.processes
@pytest.mark.timeout(900)
def test_a_chase_over_two_machines_with_a_companion_computer(tmp_path):
    path = copy_scenario(tmp_path)
    (tmp_path / "lab.toml").write_text(DEPLOYMENT.format(p0=free_port(), p1=free_port()))
    p = zenswarm("credentials", "init", "--deployment", str(tmp_path / "lab.toml"), "--dir", str(tmp_path / "c"))
    assert p.wait(300) == 0, p.stderr.read()

    def machine(name, *extra):
        return zenswarm("launch", str(path), "--deployment", str(tmp_path / "lab.toml"), "--machine", name,
                        "--credentials", str(tmp_path / "c" / "bundles" / name), "--summary",
                        str(tmp_path / f"{name}.json"), *extra)

    companion = machine("uav-a")
    base = machine("base")
    try:
        out, err = base.communicate(timeout=600)
        assert base.returncode == 0, err[-3000:]
        c_out, c_err = companion.communicate(timeout=120)        # it ends when it hears the referee's end
        assert companion.returncode == 0, c_err[-3000:]
    finally:
        stop(companion)
        stop(base)
    chase = json.loads((tmp_path / "base.json").read_text())
    assert chase["vehicles_ready_at_start"] == 12, chase
    assert chase["captured"], chase["active_sequence"]
    # the vehicles' own count: every one was commanded, wherever its bridge and pursuer ran
    assert [v["id"] for v in chase["vehicles_commanded"]] == list(range(12))
    assert all(v["setpoints"] > 0 for v in chase["vehicles_commanded"]), chase["vehicles_commanded"]
    assert [(r["name"], r["identity"], r["ids"]) for r in chase["processes"]] == [
        ("fleet", "fleet", []), ("bridge-0-5", "bridge-0-5", list(range(6))),
        ("pursuers-0-5", "agents-0-5", list(range(6))), ("evader", "evader", [])]
    far = json.loads((tmp_path / "uav-a.json").read_text())
    assert far["completed"] and far["ended"] in ("the referee reported capture", "the referee reported timeout")
    bridge = next(r for r in far["processes"] if r["kind"] == "bridge")
    assert bridge["identity"] == "bridge-6-11" and len(bridge["setpoints_sent"]) == 6
    assert all(n > 0 for n in bridge["setpoints_sent"]), bridge
    assert "result: machine uav-a: 6 UAVs bridged" in c_out


@pytest.mark.processes
def test_a_companion_computer_that_hears_no_world_gives_up_naming_the_sims_machine(tmp_path):
    path = copy_scenario(tmp_path)
    p0 = free_port()
    (tmp_path / "lab.toml").write_text(DEPLOYMENT.format(p0=p0, p1=free_port()))
    p = zenswarm("credentials", "init", "--deployment", str(tmp_path / "lab.toml"), "--dir", str(tmp_path / "c"))
    assert p.wait(300) == 0, p.stderr.read()
    companion = zenswarm("launch", str(path), "--deployment", str(tmp_path / "lab.toml"), "--machine", "uav-a",
                         "--credentials", str(tmp_path / "c" / "bundles" / "uav-a"), "--wait-sim", "5")  # no base
    try:
        out, err = companion.communicate(timeout=300)
    finally:
        stop(companion)
    assert companion.returncode == 1, err[-3000:]
    said = [ln for ln in err.splitlines() if "no word" in ln]
    assert said == [f"launch: uav-a: no word of the world from the sim's machine base (tls/127.0.0.1:{p0}) in 5 s: "
                    f"is its launcher running, and its router reachable? stopping"], err[-3000:]
