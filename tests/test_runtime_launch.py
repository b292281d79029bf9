"""Whole runs through ``zenswarm launch``: real processes, real Zenoh sessions on loopback."""

import json
import signal

import pytest
from runtime_helpers import launch, scenario, wait_until, zenswarm

from zenswarm.core.session import free_port, port_in_use


@pytest.mark.processes
def test_six_agent_lockstep_run_converges_and_summary_has_the_contract_keys(tmp_path):
    # one run: every agent runs the batched exchange whatever [network] exchange says (it was run once
    # per old exchange, "addressed" and "regions", which are now the same run twice)
    path, _ = scenario(tmp_path, duration=3.0, exchange="regions")
    proc, out, err, s = launch(path, tmp_path / "run.json", "--record", str(tmp_path / "run.rrd"))
    assert proc.returncode == 0, err[-2000:]
    assert (tmp_path / "run.rrd").stat().st_size > 10_000           # the headless viewer recorded frames
    rep = zenswarm("report", str(tmp_path / "run.json"), "--png", str(tmp_path / "run.png"), "--json")
    rep_out, rep_err = rep.communicate(timeout=60)
    assert rep.returncode == 0, rep_err
    assert (tmp_path / "run.png").stat().st_size > 10_000 and '"agents": 6' in rep_out
    assert "result:" in out and "t = " in out and '[network] exchange = "regions" is ignored' in out
    err_series = s["centroid_error"]
    assert err_series[-1] < err_series[0] / 10, err_series
    assert s["cost"][-1] < s["cost"][0]
    assert len(s["t"]) == len(s["cost"]) == len(err_series)
    assert {"p50", "p99"} <= set(s["age_ms"]) and s["age_ms"]["p99"] >= s["age_ms"]["p50"] >= 0
    assert [a["id"] for a in s["agents"]] == list(range(6))
    for a in s["agents"]:
        assert a["pid"] > 0 and a["sent"] > 0 and a["received"] > 0 and a["dropped_malformed"] == 0
        assert {"age_p50_ms", "age_p99_ms", "dropped_stale"} <= set(a)
    assert s["completed"] and not s["events"]


def test_misspelt_scenario_key_exits_nonzero_naming_it(tmp_path):
    path, _ = scenario(tmp_path)
    bad = tmp_path / "typo.toml"
    bad.write_text(path.read_text().replace('mode = "lockstep"', 'mdoe = "lockstep"'))
    out = zenswarm("launch", str(bad), "--headless")
    stdout, stderr = out.communicate(timeout=60)
    assert out.returncode == 2
    assert "unknown key 'mdoe' in [sim]" in stderr and stderr.count("\n") == 1


@pytest.mark.processes
def test_a_second_swarm_on_the_same_endpoint_does_not_interfere(tmp_path):
    # plain tcp: a secure hub serves one swarm (its CA and access control); swarms share only a plain one
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    a, _ = scenario(tmp_path, "a", duration=2.0, swarm="alpha", endpoint=endpoint, exchange="all", insecure=True)
    text = a.read_text().replace('swarm = "alpha"', 'swarm = "beta"').replace(
        "positions = [[0.1, 0.1], [0.2, 0.15], [0.15, 0.3], [0.35, 0.2], [0.3, 0.35], [0.12, 0.5]]",
        "positions = [[0.9, 0.9], [0.8, 0.7], [0.6, 0.9]]")
    b = tmp_path / "b.toml"
    b.write_text(text)
    results = {}
    # alpha owns the hub and runs until beta (lockstep, 2 s of sim time) is over, then gets Ctrl-C:
    # beta starts once alpha's hub listens, whatever the start-up takes on a loaded machine (fixed
    # delays and an 8 s alpha made beta miss the hub there, and host its own)
    alpha = zenswarm("launch", str(a), "--headless", "--summary", str(tmp_path / "alpha.json"), "--realtime",
                     "--duration", "600", "--insecure")
    try:
        assert wait_until(lambda: port_in_use(endpoint), 120)
        results["beta"] = launch(b, tmp_path / "beta.json", "--insecure", timeout=300)
    finally:
        alpha.send_signal(signal.SIGINT)
        out, err = alpha.communicate(timeout=120)
    results["alpha"] = (alpha, out, err, json.loads((tmp_path / "alpha.json").read_text()))
    assert alpha.returncode == 130 and results["alpha"][3]["interrupted"], err[-2000:]
    for name, n in (("alpha", 6), ("beta", 3)):
        proc, out, err, s = results[name]
        assert proc.returncode == (130 if name == "alpha" else 0), (name, err[-2000:])
        assert len(s["agents"]) == n
        for agent in s["agents"]:
            # per sim tick: own pose, and one state + one law message from each of the n - 1 others
            # (sim ticks: in real time an agent also hears the ticks it skipped itself)
            assert agent["received"] <= (s["ticks"] + 2) * (1 + 2 * (n - 1)) + 10, (name, agent, s["ticks"])
            assert agent["dropped_malformed"] == 0
    assert "joining it" in results["beta"][1]


@pytest.mark.processes
@pytest.mark.parametrize("law", ["khop", "tvd-c"])
def test_khop_agents_and_the_tvd_c_coordinator_converge_too(tmp_path, law):
    path, _ = scenario(tmp_path, law=law, duration=2.0)
    creds = tmp_path / "creds"   # an explicit folder of identities: each child gets its own from it
    proc, out, err, s = launch(path, tmp_path / "run.json", "--quiet", "--credentials", str(creds))
    assert proc.returncode == 0, err[-2000:]
    assert s["law"] == law and s["centroid_error"][-1] < s["centroid_error"][0] / 5
    assert s["secure"] and s["credentials"] == str(creds) and f"launch: credentials in {creds}" in out
    assert {"hub", "sim", "viewer", "coordinator", "agent-5"} <= {p.name for p in creds.iterdir()}
