"""Multi-host by configuration: hosts on two Zenoh routers connected to each other (loopback).

Plain tcp (``--insecure``): this is about routing between routers; tests/test_security.py covers TLS."""

import numpy as np
import pytest
from runtime_helpers import scenario, spawn, stop, wait_until, zenswarm
from test_runtime_faults import _port_open

from zenswarm.core import keys, wire
from zenswarm.core.session import SessionOptions, free_port, open_session
from zenswarm.runtime.monitor import coverage_metrics


def _router(endpoint, *connect):
    proc = spawn("-m", "zenswarm.runtime.hub", "--endpoint", endpoint, "--insecure",
                 *[a for c in connect for a in ("--connect", c)])
    assert "hub listening" in proc.stdout.readline(), proc.stderr.read() if proc.poll() is not None else ""
    return proc


def _run(path, swarm, routers_of_hosts, sim_router):
    """simworld on ``sim_router``, host 0-2 and host 3-5 each connected to its own router; the last frame."""
    watch = open_session(SessionOptions(swarm=swarm, endpoint=sim_router, insecure=True))
    last = {}
    sub = watch.declare_subscriber(keys.sim_frame(swarm), lambda s: last.update(f=wire.decode(s.payload, wire.Frame)))
    hosts = []
    try:
        sim = zenswarm("sim", str(path), "--client", "--duration", "3", "--swarm", swarm, "--endpoint", sim_router,
                       "--insecure")
        for ids, router in zip(("0-2", "3-5"), routers_of_hosts):
            hosts.append(zenswarm("host", "--scenario", str(path), "--ids", ids, "--swarm", swarm, "--connect", router,
                                  "--insecure"))
        _, err = sim.communicate(timeout=120)
        assert sim.returncode == 0, err[-2000:]
    finally:
        outs = [stop(h) for h in hosts]
        sub.undeclare()
        watch.close()
    assert all('"agents"' in out for out, _ in outs), [err[-1500:] for _, err in outs]
    f = last["f"]
    return f, np.stack([f.x_m, f.y_m], axis=1)


@pytest.mark.processes
def test_hosts_split_between_two_connected_routers_converge_as_with_one(tmp_path):
    a, b = f"tcp/127.0.0.1:{free_port()}", f"tcp/127.0.0.1:{free_port()}"
    path, _ = scenario(tmp_path, duration=3.0, swarm="multi", endpoint=a, exchange="all", insecure=True)
    ra = _router(a)
    rb = _router(b, a)                                  # the second router connects to the first
    try:
        assert wait_until(lambda: _port_open(a) and _port_open(b), 30)
        f1, one = _run(path, "multi", (a, a), a)
        f2, two = _run(path, "multi", (a, b), a)
    finally:
        stop(rb)
        stop(ra)
    scn_domain = [[0, 0], [1, 0], [1, 1], [0, 1]]
    from zenswarm.core.scenario import load_scenario

    density = load_scenario(path).density_field()
    err1, _ = coverage_metrics(scn_domain, one, density, f1.t_s)
    err2, _ = coverage_metrics(scn_domain, two, density, f2.t_s)
    assert f1.t_s == f2.t_s == 3.0
    assert err2 < 1.5 * err1 + 0.01, (err1, err2)
    assert np.abs(one - two).max() < 0.02, np.abs(one - two).max()
