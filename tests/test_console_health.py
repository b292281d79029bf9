"""The fleet's health (issue 23, item 3) on a real run started by ``zenswarm launch S --console``:
``/api/state`` lists every process (machine, role, ids, identity, rate, age p99, drops, restarts,
alive); ``operator status --json`` prints the same rows; a process stopped with SIGSTOP is marked
stalled and one killed is marked dead (the launcher restarts it, and the new row counts the
restart); a robot's own figures come from its agent. The time from SIGSTOP to the mark is printed,
not asserted (the machine is shared).
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from launched_console import launched_console
from runtime_helpers import wait_until

from zenswarm.core.scenario import load_scenario
from zenswarm.coverage.integrals import global_quantities

N = 6


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *args], capture_output=True, text=True,
                          timeout=60)


def _rows(c, role=None):
    return [p for p in c.state()["processes"] if role is None or p["role"] == role]


def _credentials(lines) -> str:
    return next(m.group(1) for ln in lines if (m := re.search(r"credentials in (\S+)", ln)))


@pytest.mark.processes
def test_the_fleet_panel_rows_status_and_a_robots_figures(tmp_path):
    with launched_console(tmp_path, count=N, swarm="health", extra=("--agents-per-process", "1"),
                          launch_table="restart_agents = true\n") as (c, launch, lines, path, opts):
        assert wait_until(lambda: len(_rows(c, "agent")) == N and all(p["state"] == "ok" for p in _rows(c)), 60), \
            _rows(c)
        state = c.state()
        assert state["kind"] == "coverage" and state["domain"] == [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]
        rows = state["processes"]
        roles = sorted(p["role"] for p in rows)
        assert roles == sorted(["launcher", "hub", "sim", "console", *["agent"] * N]), roles
        agents = _rows(c, "agent")
        assert sorted(i for p in agents for i in p["ids"]) == list(range(N))          # every robot, once
        assert all(p["identity"] == f"agent-{p['ids'][0]}" and p["alive"] and p["restarts"] == 0 for p in agents)
        assert {p["machine"] for p in rows} == {socket.gethostname()}
        assert wait_until(lambda: all(p["rate_hz"] > 5 for p in _rows(c, "agent") + _rows(c, "sim")), 30), _rows(c)
        assert next(p for p in rows if p["role"] == "hub")["rate_hz"] is None    # a router has no loop to time
        assert next(p for p in rows if p["role"] == "launcher")["identity"] == "viewer"   # its observer's identity
        for p in rows:
            assert set(p) >= {"machine", "role", "ids", "identity", "rate_hz", "age_p99_ms", "drops", "restarts",
                              "alive"}

        # a robot's own figures. Cells from complete views tile the square, so their masses add up to the
        # density's mass over it; an agent that missed a neighbour's message (load) has a larger cell, so
        # the sum can only exceed it, but for the motion between the agents' stats (up to a second old;
        # past the start, when cells change fastest)
        assert wait_until(lambda: c.state()["t"] > 5.0, 60)
        assert wait_until(lambda: all((c.call("GET", f"/api/robot?id={i}")[1].get("cell_mass") or 0) > 0
                                      for i in range(N)), 30)
        figs = [c.call("GET", f"/api/robot?id={i}")[1] for i in range(N)]
        assert all(f["rate_hz"] > 0 and f["distance_to_centroid_m"] >= 0 and len(f["command_m_s"]) == 2 for f in figs)
        # neighbours are other robots (an agent that heard nobody in its last tick, under load, lists none)
        assert any(f["neighbours"] for f in figs) and all(set(f["neighbours"]) <= set(range(N)) - {i}
                                                          for i, f in enumerate(figs)), figs
        scn = load_scenario(path)
        st = c.state()
        pos = np.array([[r["x"], r["y"]] for r in sorted(st["robots"], key=lambda r: r["id"])])
        assert st["density_version"] == 0        # the scenario's own density, at the console's sim time
        whole = sum(q.mass for q in global_quantities(scn.domain_polygon(), pos, scn.density_field(), st["t"], 1e-6))
        got = sum(f["cell_mass"] for f in figs)
        print(f"\ncell masses: {got:.4f} summed over the agents' stats, {whole:.4f} over the square at t = {st['t']:.2f} s")
        assert got > 0.85 * whole and max(f["cell_mass"] for f in figs) < whole, (got, whole)
        assert c.call("GET", "/api/robot?id=99")[0] == 404 and c.call("GET", "/api/robot?id=x")[0] == 400

        # the same rows from the terminal, the session options typed after the subcommand
        creds = _credentials(lines)
        session = ["--swarm", opts.swarm, "--endpoint", opts.endpoint, "--credentials", f"{creds}/operator"]
        done = _cli("operator", "status", "--json", *session)
        assert done.returncode == 0, done.stderr
        status = json.loads(done.stdout)
        assert sorted((p["role"], p["pid"]) for p in status["processes"]) == sorted((p["role"], p["pid"]) for p in rows)
        text = _cli("operator", "status", *session)
        assert text.returncode == 0 and "machine" in text.stdout and "agent-3" in text.stdout, text

        # the issue's own line: options after the subcommand (the mean on the square's corner)
        done = _cli("operator", "density", "add", "hot", "--mean", "1,1", "--sigma", "0.1", *session)
        assert done.returncode == 0 and done.stdout.startswith("ok:"), done
        # and another identity typed there is the one used: an agent may not edit the density
        done = _cli("operator", "density", "add", "cold", "--mean", "0.5,0.5", "--sigma", "0.1", "--swarm", opts.swarm,
                    "--endpoint", opts.endpoint, "--credentials", f"{creds}/agent-0")
        assert done.returncode == 2 and "not authorised: identity 'agent-0'" in done.stderr, done.stderr

        # SIGSTOP: stalled (token still there, beats stopped); SIGCONT: ok again
        victim = next(p for p in _rows(c, "agent") if p["ids"] == [2])
        os.kill(victim["pid"], signal.SIGSTOP)
        t0 = time.monotonic()
        try:
            assert wait_until(lambda: next(p for p in _rows(c, "agent") if p["pid"] == victim["pid"])["state"]
                              == "stalled", 30, interval=0.02)
            marked = time.monotonic() - t0
        finally:
            os.kill(victim["pid"], signal.SIGCONT)
        assert wait_until(lambda: next(p for p in _rows(c, "agent") if p["pid"] == victim["pid"])["state"] == "ok", 30)

        # SIGKILL: dead (the token goes with its session); the launcher restarts it, and says so
        dead = next(p for p in _rows(c, "agent") if p["ids"] == [4])
        os.kill(dead["pid"], signal.SIGKILL)
        t0 = time.monotonic()
        assert wait_until(lambda: any(p["pid"] == dead["pid"] and p["state"] == "dead" for p in _rows(c)), 30,
                          interval=0.02), _rows(c)
        died = time.monotonic() - t0
        assert wait_until(lambda: any(p["ids"] == [4] and p["state"] == "ok" and p["restarts"] == 1
                                      for p in _rows(c, "agent")), 60), _rows(c, "agent")
        print(f"\nhealth marks: stalled {marked * 1000:.0f} ms after SIGSTOP, dead {died * 1000:.0f} ms after "
              f"SIGKILL ({N} agents, 20 Hz, load {os.getloadavg()[0]:.1f})")

