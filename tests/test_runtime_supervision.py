"""The launcher stops everything it started: on Ctrl-C (SIGINT) and even when it is SIGKILLed."""

import json
import os
import signal
from pathlib import Path

import pytest
from runtime_helpers import scenario, wait_until, zenswarm

from zenswarm.core import keys, wire
from zenswarm.core.session import open_session, port_in_use


def _children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            if ppid == pid:
                out.append(int(p.name))
    return out


def _gone(pids) -> bool:
    for pid in pids:
        try:
            os.kill(pid, 0)
            state = (Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0])
            if state != "Z":
                return False
        except (ProcessLookupError, FileNotFoundError):
            continue
    return True


def _running(path, opts, summary=None):
    args = ["launch", str(path), "--headless", "--realtime", "--quiet"]
    if summary:
        args += ["--summary", str(summary)]
    proc = zenswarm(*args)
    assert wait_until(lambda: port_in_use(opts.endpoint), 60)
    session = open_session(opts)
    t = [0.0]
    sub = session.declare_subscriber(keys.sim_clock(opts.swarm), lambda s: t.__setitem__(
        0, getattr(wire.decode(s.payload, wire.Clock), "t_s", t[0])))
    assert wait_until(lambda: t[0] >= 0.5, 90)
    sub.undeclare()
    session.close()
    return proc


@pytest.mark.processes
def test_sigint_stops_every_child_and_still_writes_the_summary(tmp_path):
    path, opts = scenario(tmp_path, duration=60.0, swarm="sigint")
    proc = _running(path, opts, tmp_path / "s.json")
    children = _children(proc.pid)
    assert len(children) >= 8  # hub, sim, 6 agents
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["interrupted"] and not s["events"]
    assert wait_until(lambda: _gone(children), 10)


@pytest.mark.processes
def test_sigkilled_launcher_leaves_no_orphans(tmp_path):
    path, opts = scenario(tmp_path, duration=60.0, swarm="sigkill")
    proc = _running(path, opts)
    children = _children(proc.pid)
    assert len(children) >= 8
    proc.kill()
    proc.communicate(timeout=30)
    assert wait_until(lambda: _gone(children), 15), [c for c in children if not _gone([c])]


@pytest.mark.processes
def test_a_killed_hub_is_restarted_and_the_run_goes_on(tmp_path):
    path, opts = scenario(tmp_path, duration=6.0, swarm="hubkill")
    proc = _running(path, opts, tmp_path / "h.json")
    hubs = [c for c in _children(proc.pid) if "zenswarm.runtime.hub" in Path(f"/proc/{c}/cmdline").read_text()]
    assert len(hubs) == 1
    os.kill(hubs[0], signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err[-2000:]
    s = json.loads((tmp_path / "h.json").read_text())
    assert s["hub_restarts"] == 1 and [e["process"] for e in s["events"]] == ["hub"]
    assert s["completed"] and s["t"][-1] > 5.0
    assert s["centroid_error"][-1] < s["centroid_error"][0] / 5
