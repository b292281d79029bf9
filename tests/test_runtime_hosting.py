"""Hosting (agents/host.py): K agents per process over one Zenoh session, real processes on loopback."""

import json
import os
import signal

import numpy as np
import pytest
from runtime_helpers import launch, scenario, stop, wait_until, zenswarm
from test_runtime_faults import _port_open, _watch


@pytest.mark.processes
def test_a_hosted_run_converges_like_one_process_per_robot_and_the_summary_says_who_ran_where(tmp_path):
    path, _ = scenario(tmp_path, duration=3.0, exchange="all")
    runs = {}
    for k in ("1", "3"):
        proc, out, err, s = launch(path, tmp_path / f"k{k}.json", "--agents-per-process", k)
        assert proc.returncode == 0, err[-2000:]
        runs[k] = s
    one, hosted = runs["1"], runs["3"]
    assert hosted["agents_per_process"] == 3 and hosted["exchange"] == "batch"
    # processes: who ran which robots; agents[].pid is the hosting process
    assert sorted(tuple(p["ids"]) for p in hosted["processes"]) == [(0, 1, 2), (3, 4, 5)]
    pid_of = {i: p["pid"] for p in hosted["processes"] for i in p["ids"]}
    assert all(a["pid"] == pid_of[a["id"]] for a in hosted["agents"])
    assert len({p["pid"] for p in one["processes"]}) == 6 and all(len(p["ids"]) == 1 for p in one["processes"])
    # final_positions: one [x, y] per robot id, the monitor's last frame
    for s in (one, hosted):
        pos = np.array(s["final_positions"])
        assert pos.shape == (6, 2) and np.all((pos > 0) & (pos < 1))
    err1, errh = one["centroid_error"], hosted["centroid_error"]
    assert errh[-1] < errh[0] / 10, errh
    assert errh[-1] < 1.5 * err1[-1] + 0.01, (errh[-1], err1[-1])
    # lockstep: the same law on the same inputs moves the robots to (almost) the same places (once in
    # this session's runs at load ~30 the gap exceeded 2 cm: a round or tick timing out under load)
    assert np.abs(np.array(one["final_positions"]) - np.array(hosted["final_positions"])).max() < 0.05
    for a in hosted["agents"]:
        assert a["ticks"] > 50 and a["received"] > 0 and a["dropped_malformed"] == 0 and a["failed"] is None


def _run_hosts(tmp_path, path, opts, *host_args_per_process):
    """simworld (hosting the hub) and one ``zenswarm host`` per argument list, started by hand on plain
    tcp (``opts`` insecure: a hub started alone issues no host identities; the launcher does, and the
    launched tests below run secure); returns the hosts' summaries."""
    sim = zenswarm("sim", str(path), "--duration", "3", *opts.to_args())
    hosts = []
    try:
        assert wait_until(lambda: _port_open(opts.endpoint), 60)
        hosts = [zenswarm("host", "--scenario", str(path), *args, *opts.to_args()) for args in host_args_per_process]
        sim_out, sim_err = sim.communicate(timeout=120)
        assert sim.returncode == 0, sim_err[-2000:]
    finally:
        outs = [stop(h) for h in hosts]
        stop(sim)
    return [json.loads(out.strip().splitlines()[-1]) for out, _ in outs], [err for _, err in outs]


@pytest.mark.processes
@pytest.mark.parametrize("restart", [False, True])
def test_an_exception_in_one_hosted_agents_law_is_contained(tmp_path, restart):
    path, opts = scenario(tmp_path, duration=3.0, swarm="fault", exchange="all", insecure=True)
    extra = ["--restart-agents"] if restart else []
    (a, b), (_, err_b) = _run_hosts(tmp_path, path, opts, ["--ids", "0-2"], ["--ids", "3-5", "--fault", "4@10", *extra])
    rows = {r["id"]: r for r in a["agents"] + b["agents"]}
    assert "injected fault in agent 4's law at tick 10" in err_b and "Traceback" in err_b
    for i, r in rows.items():
        if i != 4:
            assert r["ticks"] > 50 and r["failed"] is None, r       # the others kept running
    if restart:
        assert rows[4]["restarts_in_host"] == 1 and rows[4]["ticks"] > 50 and rows[4]["failed"] is None
    else:
        assert rows[4]["failed"].startswith("RuntimeError") and rows[4]["ticks"] == 10
        # its neighbours re-tiled without it: none of them keeps it as a Voronoi neighbour
        assert all(4 not in r["neighbors"] for i, r in rows.items() if i != 4)


@pytest.mark.processes
def test_killing_a_host_loses_its_agents_and_the_others_retile(tmp_path):
    path, opts = scenario(tmp_path, duration=10.0, swarm="killhost", exchange="all")
    proc = zenswarm("launch", str(path), "--headless", "--agents-per-process", "3", "--summary", str(tmp_path / "k.json"))
    session = None
    try:
        assert wait_until(lambda: proc.poll() is None and _port_open(opts.endpoint), 60)
        session, subs, state = _watch(opts)
        assert wait_until(lambda: state["t"] >= 2.0 and 4 in state["pids"], 90), state
        os.kill(state["pids"][4], signal.SIGKILL)                     # the host of robots 3, 4, 5
        out, err = proc.communicate(timeout=150)
    finally:
        if session is not None:
            session.close()
        if proc.poll() is None:
            stop(proc)
    assert proc.returncode == 0, err[-2000:]
    s = json.loads((tmp_path / "k.json").read_text())
    assert [e["process"] for e in s["events"]] == ["host-3-5"] and "host-3-5" in out
    t, cost, alive = s["t"], s["cost"], s["alive"]
    k = next(i for i, n in enumerate(alive) if n == 3)
    final, peak = cost[-1], max(cost[k:k + 5])
    later = next(c for tt, c in zip(t, cost) if tt >= t[k] + 2.0)
    assert peak > final and later - final <= 0.1 * (peak - final), (t[k], peak, later, final)


@pytest.mark.processes
def test_forged_batches_lose_the_entries_their_key_does_not_name(tmp_path):
    import threading
    import time

    from zenswarm.core import keys, wire
    from zenswarm.core.session import open_session

    path, opts = scenario(tmp_path, duration=3.0, swarm="forge", exchange="all", insecure=True)  # the receivers' checks, not the ACL
    done = threading.Event()

    def forge():
        assert wait_until(lambda: _port_open(opts.endpoint), 60)
        session = open_session(opts)
        key = keys.batch(opts.swarm, (0, 0), 3, 5)      # robots 3-5 live in the other host
        try:
            while not done.wait(0.05):
                entries = wire.pack([0, 4], [0.5, float("nan")], [0.5, 0.5], [0.1, 0.1])   # 0: not 3-5; 4: NaN
                for lo, hi in ((3, 5), (3, 4)):                                              # (3, 4): not the key's
                    session.put(key, wire.encode(wire.ExchangeBatch(stamp=time.time(), tick=10**6, round=0, lo=lo,
                                                                    hi=hi, entries=entries)))
                session.put(key, b"\x93garbage")
        finally:
            session.close()

    forger = threading.Thread(target=forge, daemon=True)
    forger.start()
    try:
        (a, b), _ = _run_hosts(tmp_path, path, opts, ["--ids", "0-2"], ["--ids", "3-5"])
    finally:
        done.set()
        forger.join(10)
    assert a["dropped"]["out-of-range"] > 0 and a["dropped"]["non-finite"] > 0, a["dropped"]
    assert a["dropped"]["key-mismatch"] > 0 and a["dropped"].get("malformed", 0) + a["dropped"].get("schema", 0) > 0
    assert all(r["ticks"] > 50 and r["failed"] is None for r in a["agents"] + b["agents"])
