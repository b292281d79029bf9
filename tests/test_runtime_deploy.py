"""A deployment run with real processes on this machine's loopback: two "machines" (127.0.0.1 and
127.0.0.2, one router each, mutual TLS) each started by its own ``zenswarm launch --deployment``;
and the hub's certificate naming every address it is dialled by, with the one-line error when a
client dials a name it lacks. tests/test_netns_deploy.py runs the same over network namespaces."""

import json

import pytest
from runtime_helpers import hub, stop, zenswarm

from zenswarm.core.identity import swarm_identities
from zenswarm.core.session import SessionOptions, free_port
from zenswarm.runtime.credentials import ensure_credentials, ensure_swarm_credentials

SCENARIO = """
[agents]
count = 6
seed = 3
[control]
law = "tvd-d1"
dt = 0.05
[sim]
mode = "lockstep"
[network]
swarm = "dep"
"""

DEPLOYMENT = """
[[machine]]
name = "base"
addresses = ["127.0.0.1"]
roles = ["hub", "sim", "operator"]
ids = "0-2"
port = {p0}
[[machine]]
name = "rack-a"
addresses = ["127.0.0.2"]
ids = "3-5"
connect = ["base"]
port = {p1}
"""


def _provision(tmp_path) -> None:
    """The scenario, the two-machine deployment on free ports and its credentials in ``tmp_path``."""
    (tmp_path / "s.toml").write_text(SCENARIO)
    (tmp_path / "lab.toml").write_text(DEPLOYMENT.format(p0=free_port(), p1=free_port()))
    p = zenswarm("credentials", "init", "--deployment", str(tmp_path / "lab.toml"), "--dir", str(tmp_path / "c"))
    assert p.wait(60) == 0, p.stderr.read()


@pytest.mark.processes
def test_two_machines_run_one_swarm_and_the_sims_machine_writes_the_whole_summary(tmp_path):
    _provision(tmp_path)

    def machine(name, *extra):
        return zenswarm("launch", str(tmp_path / "s.toml"), "--deployment", str(tmp_path / "lab.toml"), "--machine",
                        name, "--credentials", str(tmp_path / "c" / "bundles" / name), "--duration", "3",
                        "--headless", "--quiet", *extra)

    rack = machine("rack-a")
    base = machine("base", "--summary", str(tmp_path / "run.json"))
    try:
        out, err = base.communicate(timeout=150)
        assert base.returncode == 0, err[-2000:]
        rack_out, rack_err = rack.communicate(timeout=60)        # it ends by itself when the run ends
        assert rack.returncode == 0, rack_err[-2000:]
    finally:
        stop(rack)
        stop(base)
    summary = json.loads((tmp_path / "run.json").read_text())
    assert summary["completed"] and summary["secure"] and summary["t_end_s"] == pytest.approx(3.0)
    assert [(a["id"], a["machine"]) for a in summary["agents"]] == [(i, "base" if i < 3 else "rack-a") for i in range(6)]
    assert all(a["ticks"] > 0 for a in summary["agents"])       # the far robots ran, as their stats say
    assert [(r["machine"], r["identity"], r["ids"]) for r in summary["processes"]] == [
        ("base", "agents-0-2", [0, 1, 2]), ("rack-a", "agents-3-5", [3, 4, 5])]
    assert all(r["pid"] for r in summary["processes"])
    err = summary["centroid_error"]
    assert err[-1] < 0.5 * err[0], err                            # the swarm converged across the routers
    assert "result: 6 agents" in rack_out


@pytest.mark.processes
def test_the_hub_answers_at_every_address_in_its_certificate_and_a_name_it_lacks_is_said_in_one_line(tmp_path):
    port = free_port()
    folder, _ = ensure_swarm_credentials("san", [[0]], tmp_path / "creds", hub_addresses=["127.0.0.2"])
    opts = SessionOptions(swarm="san", endpoint=f"tls/0.0.0.0:{port}", credentials=folder / "hub")
    other = tmp_path / "other"
    ensure_credentials(other, swarm_identities([[0]]))

    def status(address, identity=folder / "operator"):
        return zenswarm("operator", "--swarm", "san", "--endpoint", f"tls/{address}:{port}", "--credentials",
                        str(identity), "status", "--json")

    with hub(opts):
        runs = {a: status(a) for a in ("127.0.0.1", "127.0.0.2", "127.0.0.3")}
        runs["other CA"] = status("127.0.0.1", other / "operator")
        results = {a: (p, *p.communicate(timeout=90)) for a, p in runs.items()}
    for address in ("127.0.0.1", "127.0.0.2"):                  # both are in the hub's SAN
        p, out, err = results[address]
        assert p.returncode == 0 and json.loads(out)["alive"]["hub"] == ["0"], err
    p, out, err = results["127.0.0.3"]
    assert p.returncode == 2 and err.count("\n") == 1, err
    assert "the router's certificate (hub) does not name 127.0.0.3, the address dialled (it names 127.0.0.1, " \
           "127.0.0.2)" in err
    assert "refused the TLS handshake" not in err
    p, out, err = results["other CA"]
    assert p.returncode == 2 and "is not issued by this identity's CA" in err, err


@pytest.mark.processes
def test_the_sims_machine_names_the_robots_still_missing_and_their_machine(tmp_path):
    _provision(tmp_path)
    base = zenswarm("launch", str(tmp_path / "s.toml"), "--deployment", str(tmp_path / "lab.toml"), "--machine",
                    "base", "--credentials", str(tmp_path / "c" / "bundles" / "base"), "--wait-robots", "30",
                    "--headless")                                  # rack-a never starts
    try:
        out, err = base.communicate(timeout=120)
    finally:
        stop(base)
    assert base.returncode == 1, err[-2000:]
    missing = [ln for ln in out.splitlines() if "missing" in ln]
    # base's own host is alive by then unless the machine is very busy (then "0-2 (base), " leads)
    assert len(missing) == 1 and missing[0].startswith("launch: robots still missing after 30 s: "), out
    assert missing[0].endswith(": 3-5 (rack-a)") or missing[0].endswith(": 0-2 (base), 3-5 (rack-a)"), out
    wrong = zenswarm("launch", str(tmp_path / "s.toml"), "--deployment", str(tmp_path / "lab.toml"), "--machine",
                     "base", "--credentials", str(tmp_path / "c" / "bundles" / "rack-a"))
    out, err = wrong.communicate(timeout=60)
    assert wrong.returncode == 2 and err.count("\n") == 1 and "not the bundle of machine 'base' (missing" in err, err


@pytest.mark.processes
def test_a_one_machine_launch_on_another_address_issues_its_hub_a_certificate_naming_it(tmp_path):
    from cryptography import x509

    from zenswarm.core.session import san_of

    (tmp_path / "s.toml").write_text(SCENARIO.replace('swarm = "dep"', 'swarm = "other"'))
    p = zenswarm("launch", str(tmp_path / "s.toml"), "--endpoint", f"tls/127.0.0.2:{free_port()}", "--duration", "1",
                 "--headless", "--quiet", "--credentials", str(tmp_path / "creds"))
    out, err = p.communicate(timeout=150)
    assert p.returncode == 0 and "result: 6 agents" in out, err[-2000:]
    cert = x509.load_pem_x509_certificate((tmp_path / "creds" / "hub" / "cert.pem").read_bytes())
    assert {"127.0.0.1", "127.0.0.2"} <= set(san_of(cert))


@pytest.mark.processes
def test_a_robot_machine_that_never_hears_the_sims_clock_gives_up_naming_the_sims_machine(tmp_path):
    _provision(tmp_path)
    rack = zenswarm("launch", str(tmp_path / "s.toml"), "--deployment", str(tmp_path / "lab.toml"), "--machine",
                    "rack-a", "--credentials", str(tmp_path / "c" / "bundles" / "rack-a"), "--wait-sim", "5",
                    "--headless", "--quiet")                       # base never starts
    try:
        out, err = rack.communicate(timeout=300)
    finally:
        stop(rack)
    assert rack.returncode == 1, err[-2000:]
    said = [ln for ln in (out + err).splitlines() if "no clock" in ln]
    assert said == [f"launch: rack-a: no clock from the sim's machine base (tls/127.0.0.1:{_port(tmp_path, 'base')}) "
                    f"in 5 s: is its launcher running, and its router reachable? stopping"], out + err


def _port(tmp_path, machine: str) -> int:
    from zenswarm.runtime.deploy import load_deployment

    return load_deployment(tmp_path / "lab.toml").by_name(machine).port
