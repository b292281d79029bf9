"""UAV pursuit on the secure default: its identities, their rows in the access control, and a rogue
pursuer refused by the hub with real processes; a secure chase captures as an insecure one does."""

import time

import pytest
from runtime_helpers import hub, spawn, wait_until
from test_pursuit_scenario import copy_scenario
from test_security import permits

from zenswarm.bridge.pursuit_launch import launch_pursuit
from zenswarm.core import keys
from zenswarm.core.acl import acl_config
from zenswarm.core.identity import parse_identity, pursuit_identities
from zenswarm.core.session import SessionOptions, free_port, open_session
from zenswarm.runtime.credentials import ensure_credentials

SW = "uav"


@pytest.mark.parametrize("name, key, ok", [
    ("agent-2", keys.uav_setpoint(SW, 2), True),               # a pursuer commands its own UAV
    ("agent-2", keys.pursuit_claim(SW, 2), True),              # and claims as itself
    ("agent-2", keys.uav_setpoint(SW, 3), False),              # another pursuer's UAV
    ("agent-2", keys.pursuit_claim(SW, 3), False),             # claiming as another pursuer
    ("agent-2", keys.uav_setpoint(SW), False),                 # every UAV at once (a wildcard put)
    ("agent-2", keys.uav_state(SW, 2), False),                 # forging its own telemetry
    ("agent-2", keys.target_state(SW), False),
    ("agent-2", keys.target_command(SW), False),
    ("agent-2", keys.pursuit_event(SW), False),
    ("agents-2-4", keys.uav_setpoint(SW, 4), True),            # a host of pursuers: exactly its range
    ("agents-2-4", keys.uav_setpoint(SW, 5), False),
    ("agents-2-4", keys.pursuit_claim(SW, 1), False),
    ("bridge", keys.uav_state(SW, 7), True),
    ("bridge", keys.uav_setpoint(SW, 7), False),
    ("bridge", keys.target_state(SW), False),
    ("fleet", keys.target_state(SW), True),
    ("fleet", keys.uav_setpoint(SW, 0), False),
    ("fleet", keys.pursuit_event(SW), False),
    ("evader", keys.target_command(SW), True),
    ("evader", keys.pursuit_event(SW), True),
    ("evader", keys.target_state(SW), False),                  # it commands the target; the world moves it
    ("evader", keys.pursuit_claim(SW, 0), False),
    ("evader", keys.uav_setpoint(SW, 0), False),
])
def test_each_uav_identity_may_publish_exactly_its_own_keys(name, key, ok):
    acl = acl_config(SW, pursuit_identities([[0], [1], [2], [2, 3, 4]]))
    assert permits(acl, name, "ingress", "put", key) is ok


def test_each_uav_identity_hears_what_it_needs_and_a_pursuer_holds_only_its_own_token():
    acl = acl_config(SW, pursuit_identities([[0], [1], [2]]))
    hears = lambda name, key: permits(acl, name, "egress", "put", key)  # noqa: E731
    assert hears("bridge", keys.uav_setpoint(SW, 2)) and hears("agent-2", keys.uav_state(SW, 2))
    assert hears("agent-2", keys.pursuit_claim(SW, 0)) and hears("agent-2", keys.target_state(SW))
    assert not hears("agent-2", keys.uav_setpoint(SW, 0))     # nobody else's commands
    assert hears("fleet", keys.target_command(SW)) and hears("fleet", keys.pursuit_event(SW))
    assert hears("evader", keys.uav_state(SW, 1)) and hears("evader", keys.pursuit_claim(SW, 1))
    token = lambda name, key: permits(acl, name, "ingress", "liveliness_token", key)  # noqa: E731
    assert token("agent-2", keys.alive(SW, "pursuer", 2)) and not token("agent-2", keys.alive(SW, "pursuer", 0))
    assert token("bridge", keys.alive(SW, "uav", 5)) and not token("agent-2", keys.alive(SW, "uav", 2))
    assert parse_identity("fleet").role == "fleet" and parse_identity("evader").role == "evader"


ROGUE = """
import sys, time
from pathlib import Path
from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, open_session
sw, endpoint, identity = sys.argv[1:4]
s = open_session(SessionOptions(swarm=sw, endpoint=endpoint, credentials=Path(identity)))
time.sleep(1.0)   # let the listeners' subscriptions reach this client's routes
setpoint = lambda i: wire.encode(wire.stamped(wire.VehicleSetpoint(id=i, vx_m_s=3.0, vy_m_s=3.0)))
claim = lambda i: b"forged claim"
token = s.liveliness().declare_token(keys.alive(sw, "pursuer", 0))        # pretending pursuer 0 is alive
for _ in range(20):
    s.put(keys.uav_setpoint(sw, 1), setpoint(1))                          # its own: allowed
    s.put(keys.pursuit_claim(sw, 1), claim(1))
    s.put(keys.uav_setpoint(sw, 0), setpoint(0))                          # pursuer 0's: dropped by the hub
    s.put(keys.pursuit_claim(sw, 0), claim(0))
    s.put(keys.uav_setpoint(sw), setpoint(0))                             # wildcard keys
    s.put(keys.swarm_all(sw), setpoint(0))
    s.put(keys.target_command(sw), b"forged target command")
    s.put(keys.pursuit_event(sw), b"forged capture")
    time.sleep(0.05)
print("done", flush=True)
time.sleep(1.0)
token.undeclare()
s.close()
"""


@pytest.mark.processes
def test_a_pursuer_identity_cannot_command_another_uav_nor_claim_as_another_pursuer(tmp_path):
    """What the bridge (its setpoint subscription), the evader and the fleet hear of a rogue pursuer."""
    folder = tmp_path / "creds"
    ensure_credentials(folder, pursuit_identities([[0], [1]]))
    opts = SessionOptions(swarm=SW, endpoint=f"tls/127.0.0.1:{free_port()}", credentials=folder / "hub")
    heard: dict[str, set] = {"bridge": set(), "evader": set(), "fleet": set()}
    tokens: set = set()
    with hub(opts):
        sessions = {name: open_session(opts.with_(credentials=folder / name)) for name in heard}
        try:
            note = lambda name: lambda s: heard[name].add(str(s.key_expr))  # noqa: E731
            sessions["bridge"].declare_subscriber(keys.uav_setpoint(SW), note("bridge"))
            sessions["evader"].declare_subscriber(keys.pursuit_claim(SW), note("evader"))
            sessions["fleet"].declare_subscriber(keys.target_command(SW), note("fleet"))
            sessions["fleet"].declare_subscriber(keys.pursuit_event(SW), note("fleet"))
            sessions["evader"].liveliness().declare_subscriber(keys.alive(SW, "pursuer"),
                                                                lambda s: tokens.add(str(s.key_expr)), history=True)
            time.sleep(0.5)
            rogue = spawn("-c", ROGUE, SW, opts.endpoint, str(folder / "agent-1"))
            out, err = rogue.communicate(timeout=90)
            assert rogue.returncode == 0 and "done" in out, err
            wait_until(lambda: heard["bridge"] and heard["evader"], 5)
        finally:
            for s in sessions.values():
                s.close()
    assert heard == {"bridge": {keys.uav_setpoint(SW, 1)}, "evader": {keys.pursuit_claim(SW, 1)}, "fleet": set()}
    assert keys.alive(SW, "pursuer", 0) not in tokens


@pytest.mark.processes   # it was not marked, so it ran beside the other process tests, against conftest's rule
@pytest.mark.timeout(900)
def test_a_secure_chase_captures_as_an_insecure_one_does(tmp_path, section_34_chase):
    """The section-3.4 chase, secure (the default) and ``insecure``: both bring every vehicle up and
    capture, by a pursuer the relay made active. The run is real time, not lockstep: which pursuer
    leads and when it captures follow the processes' scheduling (tests/test_pursuit_scenario.py
    checks them against the offline reference)."""
    path = copy_scenario(tmp_path)
    secure, creds = section_34_chase      # the same run as test_pursuit_scenario.py's relay
    plain = launch_pursuit(path, zenoh_port=free_port(), insecure=True)
    for name, run in (("secure", secure), ("insecure", plain)):
        assert run["captured"] and run["vehicles_ready_at_start"] == 12, (name, run["active_sequence"])
        assert run["captured_by"] in run["active_sequence"], name
        assert all(v["vehicle_setpoints"] > 0 and v["bad_datagrams"] == 0 for v in run["mavlink"]), name
    names = {p.name for p in creds.iterdir()}
    assert {"hub", "bridge", "fleet", "evader", *(f"agent-{i}" for i in range(12))} <= names
