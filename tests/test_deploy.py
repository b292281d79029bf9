"""Deployments without processes: the file's strict schema, each machine's plan, the bundles, the
routers' access control, revocation lists, and the dry run of ``zenswarm launch --deployment``."""

import json
import textwrap

import pytest
import zenoh
from cryptography import x509
from runtime_helpers import zenswarm

from zenswarm.core import keys
from zenswarm.core.acl import acl_config, allowed
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.identity import parse_identity, read_revoked
from zenswarm.core.session import san_of
from zenswarm.runtime.credentials import init_deployment, list_credentials, revoke
from zenswarm.runtime.deploy import enforced_by, host_groups, machine_identities, parse_deployment, plan

LAB = """
[[machine]]
name = "base"
addresses = ["10.231.0.1", "base.lab"]
roles = ["hub", "sim", "operator"]
[[machine]]
name = "rack-a"
addresses = ["10.231.0.2"]
ids = "0-9"
hosts = 2
connect = ["base"]
[[machine]]
name = "rack-b"
addresses = ["10.231.0.3"]
ids = "10-11"
connect = ["base", "rack-a"]
"""


def lab(**changes):
    text = LAB
    for old, new in changes.items():
        text = text.replace(old.replace("_", " "), new)
    return text


@pytest.mark.parametrize("text, message", [
    (LAB.replace('ids = "0-9"', 'idz = "0-9"'), "unknown key 'idz' in [machine]"),
    (LAB.replace('ids = "10-11"', 'ids = "9-11"'), "robot 9 is on two machines (rack-a and rack-b)"),
    (LAB.replace('connect = ["base", "rack-a"]', 'connect = ["rack-z"]'),
     "machine 'rack-b' connects to unknown machine 'rack-z'"),
    (LAB.replace('ids = "10-11"', 'ids = "10-11"\nroles = ["sim"]'), "role 'sim' is placed twice (machines base, rack-b)"),
    (LAB.replace('roles = ["hub", "sim", "operator"]', 'roles = ["hub", "simulator"]'), "unknown role 'simulator'"),
    (LAB.replace('name = "rack-b"', 'name = "rack-a"'), "machine 'rack-a' is listed twice"),
    (LAB.replace('connect = ["base", "rack-a"]', 'connect = []'), "machine 'rack-b' is not connected to 'base'"),
    (LAB.replace('ids = "0-9"', 'ids = "0-4,3-9"'), "lists an id twice"),
    (LAB.replace('hosts = 2', 'hosts = 11'), "hosts = 11 but only 10 robots"),
    (LAB.replace('name = "rack-a"', 'name = "Rack A"'), "machine name 'Rack A'"),
])
def test_a_bad_deployment_is_one_line_naming_the_problem(text, message):
    with pytest.raises(ZenswarmError) as err:
        parse_deployment(text, "lab.toml")
    assert message in str(err.value) and "\n" not in str(err.value), str(err.value)
    assert str(err.value).startswith("lab.toml")


def test_ids_must_cover_the_scenario_exactly():
    dep = parse_deployment(LAB)
    with pytest.raises(ZenswarmError, match="robots 12-13 of the scenario's 14 are on no machine"):
        plan(dep, "base", 14)
    with pytest.raises(ZenswarmError, match=r"robots 10-11 are placed \(on rack-b\) but the scenario has only 10"):
        plan(dep, "base", 10)
    with pytest.raises(ZenswarmError, match="no machine 'rack-q'"):
        plan(dep, "rack-q", 12)


def test_each_machine_plans_its_router_and_its_hosts_with_failover_endpoints():
    dep = parse_deployment(LAB)
    plans = {m.name: plan(dep, m.name, 12) for m in dep.machine}
    assert plan(dep, "rack-b", 12) == plans["rack-b"]                           # pure
    b = plans["rack-b"]
    assert b.router.identity == "router-rack-b" and b.router.listen == ("tls/10.231.0.3:7447", "tls/127.0.0.1:7447")
    assert b.router.connect == ("tls/10.231.0.1:7447", "tls/10.231.0.2:7447")
    assert [(q.name, q.identity, q.ids) for q in b.processes] == [("host-10-11", "agents-10-11", (10, 11))]
    assert b.processes[0].endpoints == ("tls/127.0.0.1:7447", "tls/10.231.0.1:7447", "tls/10.231.0.2:7447")
    assert [(q.name, q.ids) for q in plans["rack-a"].processes] == [("host-0-4", tuple(range(5))),
                                                                    ("host-5-9", tuple(range(5, 10)))]
    assert [q.kind for q in plans["base"].processes] == ["sim"] and plans["base"].runs_sim
    # every robot is on exactly one machine's hosts
    hosted = sorted(i for p in plans.values() for q in p.processes for i in q.ids)
    assert hosted == list(range(12))
    assert all(p.robots == plans["base"].robots for p in plans.values())
    assert json.loads(json.dumps(b.to_json()))["processes"][0]["ids"] == "10-11"


def test_host_groups_split_a_machine_evenly_and_never_across_a_gap():
    dep = parse_deployment(LAB.replace('ids = "0-9"\nhosts = 2', 'ids = "0-4,8-9"\nhosts = 3')
                           .replace('ids = "10-11"', 'ids = "5-7,10-11"'))
    assert host_groups(dep.by_name("rack-a")) == [(0, 2), (3, 4), (8, 9)]
    assert host_groups(dep.by_name("rack-b")) == [(5, 7), (10, 11)]


def test_each_router_enforces_its_own_clients_and_those_that_fail_over_to_it():
    dep = parse_deployment(LAB)
    names = {m.name: [i.name for i in enforced_by(dep, m.name)] for m in dep.machine}
    # base: its sim and operator, every machine's hosts (all connect to it), and the routers
    routers = ["router-base", "router-rack-a", "router-rack-b"]
    rack_a = ["agents-0-4", "agents-5-9", "bridge-0-4", "bridge-5-9"]
    assert names["base"] == ["sim", "operator", "fleet", "evader", *rack_a, "agents-10-11", "bridge-10-11", *routers]
    assert names["rack-a"] == [*rack_a, "agents-10-11", "bridge-10-11", *routers]
    assert names["rack-b"] == ["agents-10-11", "bridge-10-11", *routers]
    acl = acl_config("lab", [parse_identity(n) for n in names["rack-b"]])
    relay = allowed(acl, "router-base", "ingress", "put")
    # the relay of the whole swarm, beside its own health beat (which that relay covers already)
    assert relay == ["zenswarm/lab/**", "zenswarm/lab/health/router-base/*"]
    assert "zenswarm/lab/**" in allowed(acl, "router-base", "egress", "liveliness_token")
    assert not any("delete" in r["messages"] for r in acl["rules"])
    # a host is held to its robots by the router it attaches to
    assert zenoh.KeyExpr(allowed(acl, "agents-10-11", "ingress", "put")[0]).includes(
        zenoh.KeyExpr(keys.agent_cmd("lab", 10)))
    assert not any(zenoh.KeyExpr(k).includes(zenoh.KeyExpr(keys.agent_cmd("lab", 3)))
                   for k in allowed(acl, "agents-10-11", "ingress", "put"))
    assert allowed(acl, "agents-0-4", "ingress", "put") == []         # placed elsewhere: nothing here


def test_bundles_hold_only_their_machines_identities_and_never_the_ca_key(tmp_path):
    dep = parse_deployment(LAB)
    issued, bundles = init_deployment(dep, tmp_path / "creds")
    assert sorted(issued) == sorted({i.name for m in dep.machine for i in machine_identities(dep, m.name)})
    for m in dep.machine:
        held = sorted(p.name for p in bundles[m.name].iterdir() if p.is_dir())
        assert held == sorted(i.name for i in machine_identities(dep, m.name))
        assert (bundles[m.name] / "ca.pem").read_bytes() == (tmp_path / "creds" / ".ca" / "ca.pem").read_bytes()
    every = [p.name for p in (tmp_path / "creds" / "bundles").rglob("*")]
    assert "ca-key.pem" not in every and ".ca" not in every
    cert = x509.load_pem_x509_certificate((bundles["base"] / "router-base" / "cert.pem").read_bytes())
    assert set(san_of(cert)) == {"router-base", "10.231.0.1", "base.lab", "127.0.0.1", "localhost"}
    assert sorted(p.name for p in bundles["base"].iterdir() if p.is_dir()) == ["evader", "fleet", "operator",
                                                                               "router-base", "sim"]
    assert init_deployment(dep, tmp_path / "creds")[0] == []             # kept, bundles rebuilt
    rows = {r["identity"]: r for r in list_credentials(tmp_path / "creds")}
    assert rows["agents-10-11"]["machine"] == "rack-b" and rows["router-base"]["machine"] == "base"
    assert len(rows["sim"]["fingerprint"].split(":")) == 32 and rows["sim"]["expires"].endswith("Z")


def test_a_new_address_reissues_only_that_routers_certificate(tmp_path):
    dep = parse_deployment(LAB)
    init_deployment(dep, tmp_path / "c")
    moved = parse_deployment(LAB.replace('"10.231.0.3"', '"10.231.0.3", "rack-b.lab"'))
    assert init_deployment(moved, tmp_path / "c")[0] == ["router-rack-b"]


def test_a_revoked_identity_is_listed_everywhere_and_left_out_of_every_access_control(tmp_path):
    dep = parse_deployment(LAB)
    init_deployment(dep, tmp_path / "creds")
    written = revoke(tmp_path / "creds", "agents-10-11")
    assert len(written) == 4
    for bundle in ("base", "rack-a", "rack-b"):
        assert read_revoked(tmp_path / "creds" / "bundles" / bundle) == {"agents-10-11"}
    assert {r["identity"] for r in list_credentials(tmp_path / "creds") if r["revoked"]} == {"agents-10-11"}
    init_deployment(dep, tmp_path / "creds")                             # a rebuilt bundle keeps the list
    assert read_revoked(tmp_path / "creds" / "bundles" / "rack-a") == {"agents-10-11"}
    with pytest.raises(ZenswarmError, match="no identity 'agents-99-100'"):
        revoke(tmp_path / "creds", "agents-99-100")


def test_credentials_and_the_dry_run_from_the_command_line(tmp_path):
    (tmp_path / "lab.toml").write_text(LAB)
    scn = tmp_path / "s.toml"
    scn.write_text(textwrap.dedent("""
        [agents]
        count = 12
        [network]
        swarm = "lab"
    """))
    p = zenswarm("credentials", "init", "--deployment", str(tmp_path / "lab.toml"), "--dir", str(tmp_path / "c"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and "rack-b: " in out, err
    p = zenswarm("credentials", "list", "--dir", str(tmp_path / "c"), "--json")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and {r["machine"] for r in json.loads(out)} == {"base", "rack-a", "rack-b"}, err
    p = zenswarm("launch", str(scn), "--deployment", str(tmp_path / "lab.toml"), "--machine", "rack-a", "--dry-run")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0, err
    assert out.splitlines()[0].startswith("machine rack-a: router router-rack-a listening on tls/10.231.0.2:7447")
    assert "host-5-9: robots 5-9, as agents-5-9, via tls/127.0.0.1:7447, tls/10.231.0.1:7447" in out
    p = zenswarm("launch", str(scn), "--deployment", str(tmp_path / "lab.toml"), "--machine", "base", "--dry-run",
                 "--json")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and json.loads(out)["runs_sim"] and json.loads(out)["processes"][0]["kind"] == "sim", err
    bad = tmp_path / "bad.toml"
    bad.write_text(LAB.replace('ids = "10-11"', 'ids = "10-12"'))
    p = zenswarm("launch", str(scn), "--deployment", str(bad), "--machine", "base", "--dry-run")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.count("\n") == 1 and "robots 12 are placed (on rack-b)" in err, err
    p = zenswarm("credentials", "revoke", "agents-0-4", "--dir", str(tmp_path / "c"))
    out, err = p.communicate(timeout=60)
    assert p.returncode == 0 and read_revoked(tmp_path / "c" / "bundles" / "rack-b") == {"agents-0-4"}, err


def test_a_clock_offset_is_recovered_to_within_the_smallest_transit_and_never_overestimated():
    import numpy as np

    from zenswarm.core.clock_offset import ClockOffsets

    rng = np.random.default_rng(4)
    truth = {"m1": 0.0, "m2": -0.35, "m3": 2.0}
    c = ClockOffsets(window_s=60.0)
    smallest, ages = {}, {}
    for machine, offset in truth.items():
        transits = rng.exponential(0.003, 300) + 0.0002
        late = rng.choice(np.arange(100, 300), 10, replace=False)
        transits[late] += 1.5                                    # a few badly delayed messages
        got = []
        for k, transit in enumerate(transits):
            received = 1000.0 + 0.05 * k
            got.append(c.age_s(machine, stamp=received - transit + offset, received=received))
        smallest[machine], ages[machine] = transits.min(), (np.array(got), transits, late)
    for machine, estimate in c.offsets().items():
        assert estimate <= truth[machine] + 1e-12                # a delay only ever lowers it
        assert truth[machine] - estimate == pytest.approx(smallest[machine], abs=1e-9)
        got, transits, late = ages[machine]
        # once the fastest message is in the window, an age is the delay beyond it, on any clock
        fastest = int(np.argmin(transits))
        assert got[fastest:] == pytest.approx(transits[fastest:] - transits.min(), abs=1e-9)
        assert (got >= -1e-12).all() and (got[late] > 1.4).all() and (np.delete(got, late) < 0.1).all()
    assert c.flagged() == ["m2", "m3"] and c.flagged(limit_s=1.0) == ["m3"]


def test_an_offset_is_forgotten_after_its_window():
    from zenswarm.core.clock_offset import ClockOffsets

    c = ClockOffsets(window_s=10.0, buckets=5)
    c.add("m3", stamp=102.0, received=100.0)                     # 2 s ahead, then set right (chrony steps it)
    for k in range(1, 30):
        c.add("m3", stamp=100.0 + k - 0.001, received=100.0 + k)
        assert c.offset("m3") == pytest.approx(2.0 if k < 10 else -0.001)
