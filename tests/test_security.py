"""Secure by default: identities, the generated access control, and every refusal with real processes.

The refusal matrix (docs/runtime.md, Security) is checked here: no certificate, another CA's
certificate and plain tcp are refused at connection; an agent identity publishing another robot's
keys, commanding it, forging poses, density or liveliness is dropped by the hub; an agent identity
editing the density is told "not authorised" (tests/test_runtime_operator.py, beside the operator
identity succeeding).
"""

import json
import math
import os
import stat
import time

import pytest
import zenoh
from runtime_helpers import cli_session, hub, scenario, spawn, stop, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.acl import acl_config, allowed
from zenswarm.core.identity import parse_identity, swarm_identities
from zenswarm.core.session import SessionOptions, free_port, open_session, port_in_use
from zenswarm.runtime.credentials import ensure_credentials

SW = "sec"


def permits(acl, name, flow, message, key) -> bool:
    """Does ``acl`` let identity ``name`` send (ingress) or receive (egress) ``message`` on ``key``?
    Zenoh's own key-expression inclusion, independent of how the table was built."""
    return any(zenoh.KeyExpr(rule).includes(zenoh.KeyExpr(key)) for rule in allowed(acl, name, flow, message))


def test_the_access_control_is_a_pure_function_of_the_swarm_and_its_identities():
    ids = swarm_identities([[0], [1], [2, 3, 4]])
    a, b = acl_config(SW, ids), acl_config(SW, list(ids))
    assert a == b and json.loads(json.dumps(a)) == a
    assert a["default_permission"] == "deny" and {r["permission"] for r in a["rules"]} == {"allow"}
    assert {s["id"] for s in a["subjects"]} == {i.name for i in ids}
    assert all(s["cert_common_names"] == [s["id"]] for s in a["subjects"])   # certificates, never zids
    assert not any("delete" in r["messages"] for r in a["rules"])


@pytest.mark.parametrize("name, key, ok", [
    ("agent-2", keys.batch(SW, (0, 1), 2, 2), True),
    ("agent-2", keys.agent_cmd(SW, 2), True),
    ("agent-2", keys.agent_stats(SW, 2), True),
    ("agent-2", keys.batch(SW, (0, 1), 3, 3), False),         # another robot's exchange entries
    ("agent-2", keys.agent_cmd(SW, 3), False),                # commanding another robot
    ("agent-2", keys.agent_cmd(SW), False),                   # every robot at once (a wildcard put)
    ("agent-2", keys.swarm_all(SW), False),
    ("agent-2", keys.sim_pose(SW, 2), False),                 # forging its own mocap pose
    ("agent-2", keys.density_state(SW), False),
    ("agent-2", keys.leader_input(SW), False),
    ("agents-2-4", keys.agent_cmd(SW, 4), True),              # a host speaks for exactly its range
    ("agents-2-4", keys.agent_cmd(SW, 5), False),
    ("agents-2-4", keys.agent_cmd(SW, 1), False),
    ("sim", keys.sim_pose(SW, 7), True),
    ("sim", keys.sim_clock(SW), True),
    ("sim", keys.density_state(SW), True),
    ("sim", keys.agent_cmd(SW, 1), False),
    ("operator", keys.leader_input(SW), True),
    ("operator", keys.density_state(SW), False),              # edits go through the holder, never around it
    ("operator", keys.agent_cmd(SW, 1), False),
    ("viewer", keys.sim_frame(SW), False),
    ("coordinator", keys.agent_cmd(SW, 4), True),
    ("coordinator", keys.sim_pose(SW, 4), False),
])
def test_each_identity_may_publish_exactly_its_own_keys(name, key, ok):
    acl = acl_config(SW, swarm_identities([[0], [1], [2], [2, 3, 4]]))
    assert permits(acl, name, "ingress", "put", key) is ok


def test_only_the_operator_may_edit_the_density_and_only_the_sim_holds_it():
    acl = acl_config(SW, swarm_identities([[0], [1]]))
    edit = keys.density_edit(SW)
    assert [n for n in ("operator", "sim", "viewer", "agent-0", "coordinator", "bridge", "hub")
            if permits(acl, n, "ingress", "query", edit)] == ["operator"]
    assert [n for n in ("operator", "sim", "viewer", "agent-0", "coordinator", "bridge", "hub")
            if permits(acl, n, "ingress", "declare_queryable", edit)] == ["sim"]
    assert [n for n in ("operator", "sim", "viewer", "agent-0", "agent-1")
            if permits(acl, n, "ingress", "liveliness_token", keys.alive(SW, "agent", 1))] == ["agent-1"]
    # a robot hears its own pose, not the others' (nor may it subscribe to everything)
    assert permits(acl, "agent-1", "egress", "put", keys.sim_pose(SW, 1))
    assert not permits(acl, "agent-1", "egress", "put", keys.sim_pose(SW, 0))
    assert not permits(acl, "agent-1", "ingress", "declare_subscriber", keys.swarm_all(SW))
    assert permits(acl, "viewer", "ingress", "declare_subscriber", keys.swarm_all(SW))


def test_credentials_are_created_once_reused_and_repaired(tmp_path):
    folder = tmp_path / "creds"
    ids = swarm_identities([[0], [1]])
    assert ensure_credentials(folder, ids) == [i.name for i in ids]
    assert ensure_credentials(folder, ids) == []                       # valid ones are kept
    assert ensure_credentials(folder, swarm_identities([[0], [1], [2]])) == ["agent-2"]
    (folder / "agent-1" / "cert.pem").write_text("garbage")
    assert ensure_credentials(folder, ids) == ["agent-1"]
    other = tmp_path / "other"
    ensure_credentials(other, ids[:2])
    (folder / "operator").rename(tmp_path / "old")
    (other / "operator").rename(folder / "operator")                    # another CA's identity
    assert ensure_credentials(folder, ids) == ["operator"]
    from cryptography import x509

    hub_cert = x509.load_pem_x509_certificate((folder / "hub" / "cert.pem").read_bytes())
    san = hub_cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert "127.0.0.1" in [str(a) for a in san.get_values_for_type(x509.IPAddress)]
    assert stat.S_IMODE(os.stat(folder / "agent-0" / "key.pem").st_mode) == 0o600
    assert not (folder / "agent-0" / "ca-key.pem").exists() and (folder / ".ca" / "ca-key.pem").exists()
    assert parse_identity("agents-0-1").ids == (0, 1)


def test_plain_tcp_without_insecure_is_refused_in_one_line():
    p = zenswarm("operator", "--endpoint", "tcp/127.0.0.1:7447", "status")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.count("\n") == 1, err
    assert "plain tcp" in err and "--insecure" in err
    p = zenswarm("operator", "--insecure", "--credentials", "/nowhere/operator", "status")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "contradict" in err, err


@pytest.mark.processes
def test_sim_alone_hosts_a_secure_hub_and_the_operator_finds_its_identity(tmp_path):
    path, opts = scenario(tmp_path, swarm="alone")
    sim = zenswarm("sim", str(path), "--realtime", "--no-wait", "--duration", "60", *cli_session(opts))
    try:
        assert sim.stdout.readline().startswith("sim: credentials in "), stop(sim)
        assert " robots, " in sim.stdout.readline(), stop(sim)   # its density holder is declared
        op = zenswarm("operator", *cli_session(opts), "density", "list", "--json")  # no --credentials
        out, err = op.communicate(timeout=60)
        assert op.returncode == 0 and json.loads(out)["version"] == 0, err
    finally:
        stop(sim)


def test_no_override_reopens_a_plain_door(tmp_path):
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.session import zenoh_config

    folder = tmp_path / "creds"
    ensure_credentials(folder, swarm_identities([[0]]))
    hub_opts = SessionOptions(swarm=SW, credentials=folder / "hub")
    conf = zenoh_config(hub_opts, "hub")                                   # the secure hub as it runs
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    assert json.loads(conf.get_json("transport/link/protocols")) == ["tls"]
    for override in ('listen/endpoints:["tls/127.0.0.1:7447","tcp/127.0.0.1:7448"]',   # a second, plain listener
                     'transport/link/protocols:["tls","tcp"]'):
        with pytest.raises(ZenswarmError, match="plain tcp|protocols"):
            zenoh_config(hub_opts.with_(zenoh_cfg=(override,)), "hub")
    file = tmp_path / "z.json5"
    file.write_text('{mode: "router", listen: {endpoints: ["tcp/0.0.0.0:7447"]}}')
    with pytest.raises(ZenswarmError, match="tcp/0.0.0.0:7447 is plain tcp"):
        zenoh_config(hub_opts.with_(zenoh_config=file), "hub")
    assert json.loads(zenoh_config(hub_opts.with_(zenoh_config=file, credentials=None, insecure=True),
                                   "hub").get_json("listen/endpoints")) == ["tcp/0.0.0.0:7447"]


NO_CERT = """
import json, sys, zenoh
conf = zenoh.Config()
for k, v in {"mode": "client", "connect/endpoints": [sys.argv[1]], "scouting/multicast/enabled": False,
             "transport/link/protocols": ["tls"], "transport/link/tls/root_ca_certificate": sys.argv[2]}.items():
    conf.insert_json5(k, json.dumps(v))
try:
    zenoh.open(conf).close()
    print("connected")
except zenoh.ZError:
    print("refused")
"""


def _secure_hub(tmp_path, groups):
    folder = tmp_path / "creds"
    ensure_credentials(folder, swarm_identities(groups))
    opts = SessionOptions(swarm=SW, endpoint=f"tls/127.0.0.1:{free_port()}", credentials=folder / "hub")
    return folder, opts


@pytest.mark.processes
def test_no_certificate_another_cas_certificate_and_plain_tcp_are_refused(tmp_path):
    folder, opts = _secure_hub(tmp_path, [[0]])
    other = tmp_path / "other"
    ensure_credentials(other, swarm_identities([[0]]))
    base = ["--swarm", SW, "--endpoint", opts.endpoint]
    with hub(opts):
        clients = {
            "operator": zenswarm("operator", *base, "--credentials", str(folder / "operator"), "status", "--json"),
            "other CA": zenswarm("operator", *base, "--credentials", str(other / "operator"), "status"),
            "plain tcp": zenswarm("operator", "--swarm", SW, "--insecure", "--endpoint",
                                  opts.endpoint.replace("tls/", "tcp/"), "status"),
            "no certificate": spawn("-c", NO_CERT, opts.endpoint, str(folder / "operator" / "ca.pem")),
        }
        results = {name: (p, *p.communicate(timeout=90)) for name, p in clients.items()}
    p, out, err = results["operator"]
    assert p.returncode == 0 and json.loads(out)["alive"]["hub"] == ["0"], err    # the right identity gets in
    p, out, err = results["other CA"]
    assert p.returncode == 2 and "is not issued by this identity's CA" in err and "same credentials folder" in err, err
    p, out, err = results["plain tcp"]
    assert p.returncode == 2 and "refused a plain connection" in err and "drop --insecure" in err, err
    p, out, err = results["no certificate"]
    assert out.strip() == "refused", (out, err)


ROGUE = """
import sys, time
from pathlib import Path
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
sw, endpoint, identity = sys.argv[1:4]
s = open_session(SessionOptions(swarm=sw, endpoint=endpoint, credentials=Path(identity)))
time.sleep(1.0)   # let the listener's subscription reach this client's routes
enc = lambda m: wire.encode(wire.stamped(m))
state = lambda i: enc(wire.ExchangeBatch(tick=1, round=0, lo=i, hi=i, entries=wire.pack([i], [0.9], [0.9], [0.1])))
cmd = lambda i: enc(wire.Command(tick=1, id=i, vx_m_s=0.4, vy_m_s=0.4))
token = s.liveliness().declare_token(keys.alive(sw, "agent", 3))           # pretending robot 3 is alive
for _ in range(20):
    s.put(keys.batch(sw, (0, 0), 2, 2), state(2))                         # its own: allowed
    s.put(keys.agent_cmd(sw, 2), cmd(2))
    s.put(keys.batch(sw, (0, 0), 3, 3), state(3))                         # robot 3's: dropped by the hub
    s.put(keys.agent_cmd(sw, 3), cmd(3))
    s.put(keys.agent_cmd(sw), cmd(3))                                     # wildcard keys
    s.put(keys.swarm_all(sw), cmd(3))
    s.put(keys.sim_pose(sw, 2), b"forged pose")
    s.put(keys.density_state(sw), b"forged density")
    s.put(keys.leader_input(sw), b"forged leader input")
    s.delete(keys.batch(sw, (0, 0), 2, 2))                                # no identity may delete
    time.sleep(0.05)
print("done", flush=True)
time.sleep(1.0)
token.undeclare()
s.close()
"""


@pytest.mark.processes
def test_an_agent_identity_is_held_to_its_own_robot_by_the_hub(tmp_path):
    folder, opts = _secure_hub(tmp_path, [[0], [1], [2], [3]])
    heard, tokens = {}, set()
    with hub(opts):
        viewer = open_session(opts.with_(credentials=folder / "viewer"))
        try:
            viewer.declare_subscriber(keys.swarm_all(SW), lambda s: heard.setdefault(
                (str(s.key_expr), s.kind == zenoh.SampleKind.PUT), 0))
            viewer.liveliness().declare_subscriber(keys.alive(SW), lambda s: tokens.add(str(s.key_expr)), history=True)
            rogue = spawn("-c", ROGUE, SW, opts.endpoint, str(folder / "agent-2"))
            out, err = rogue.communicate(timeout=90)
            assert rogue.returncode == 0 and "done" in out, err
            wait_until(lambda: len(heard) >= 2, 5)
        finally:
            viewer.close()
    beats = {k for k in heard if (keys.process_of(k[0]) or ("",))[0] == "hub"}     # the hub's own health beats
    assert set(heard) - beats == {(keys.batch(SW, (0, 0), 2, 2), True), (keys.agent_cmd(SW, 2), True)}, heard
    assert keys.alive(SW, "agent", 3) not in tokens and keys.alive(SW, "hub", "0") in tokens


# --- a rogue agent inside a running swarm -------------------------------------------------------------

HIJACK = """
import sys, time
from pathlib import Path
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
sw, endpoint, identity = sys.argv[1:4]
insecure = identity == "-"
s = open_session(SessionOptions(swarm=sw, endpoint=endpoint, insecure=insecure,
                                credentials=None if insecure else Path(identity)), wait_s=60)
tick = [-1]
def on_pose(sample):
    m = wire.decode(sample.payload, wire.Pose)
    if m is not None:
        tick[0] = m.tick
sub = s.declare_subscriber(keys.sim_pose(sw, 2), on_pose)                # its own robot's pose: allowed
cmd_pub = s.declare_publisher(keys.agent_cmd(sw, 3))
end = time.monotonic() + 120
while time.monotonic() < end:
    k = tick[0]
    if k >= 0:                                                            # robot 3: drive into the corner
        cmd_pub.put(wire.encode(wire.stamped(wire.Command(tick=k, id=3, vx_m_s=0.4, vy_m_s=-0.4))))
        s.put(keys.batch(sw, (0, 0), 3, 3), wire.encode(wire.stamped(wire.ExchangeBatch(
            tick=k, round=0, lo=3, hi=3, entries=wire.pack([3], [0.95], [0.05], [0.05])))))
    time.sleep(0.002)
"""


def _run(tmp_path, name, insecure=False, attack=False):
    """A 6-robot lockstep run (2 s of sim time), optionally with agent 2's identity hijacking robot 3;
    returns the summary and robot 3's last position as a viewer saw it."""
    path, opts = scenario(tmp_path, name, duration=2.0, swarm=name, insecure=insecure)
    launch = zenswarm("launch", str(path), "--headless", "--quiet", "--summary", str(tmp_path / f"{name}.json"),
                      *(["--insecure"] if insecure else []))
    last, rogue, session = {}, None, None
    try:
        assert wait_until(lambda: port_in_use(opts.endpoint), 60)   # the launcher issues identities first
        session = open_session(opts, wait_s=60)
        session.declare_subscriber(keys.sim_frame(name), lambda s: last.update(
            f=wire.decode(s.payload, wire.Frame) or last.get("f")))
        if attack:
            identity = "-" if insecure else str(opts.credentials.parent / "agent-2")
            rogue = spawn("-c", HIJACK, name, opts.endpoint, identity)
        out, err = launch.communicate(timeout=150)
        assert launch.returncode == 0, err[-2000:]
        time.sleep(0.2)
    finally:
        for p in (launch, rogue):
            if p is not None:
                stop(p)
        if session is not None:
            session.close()
    f = last["f"]
    return json.loads((tmp_path / f"{name}.json").read_text()), (f.x_m[3], f.y_m[3])


@pytest.mark.processes
def test_agent_twos_identity_cannot_move_robot_three_and_the_swarm_is_unaffected(tmp_path):
    from concurrent.futures import ThreadPoolExecutor

    # three swarms at once, each on its own hub (lockstep: their results do not depend on the load)
    with ThreadPoolExecutor(3) as pool:
        runs = [pool.submit(_run, tmp_path, "base"), pool.submit(_run, tmp_path, "held", attack=True),
                pool.submit(_run, tmp_path, "open", insecure=True, attack=True)]
        (base, p_base), (held, p_held), (_, p_open) = [r.result() for r in runs]
    dist = math.dist
    # without access control the same attack drags robot 3 away: the test can fail
    assert dist(p_open, p_base) > 0.1, (p_open, p_base)
    # with it, robot 3 ends where it ends unattacked and the swarm's error is the unattacked one
    assert dist(p_held, p_base) < 0.02, (p_held, p_base)
    assert held["centroid_error"][-1] == pytest.approx(base["centroid_error"][-1], rel=0.1, abs=0.005)
    assert held["completed"] and not held["events"]
