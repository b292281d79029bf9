"""Every launch path ends all its children when it is stopped: ``zenswarm launch`` of a
leader-follower team, a UAV pursuit and one machine of a deployment, each stopped by SIGTERM or
SIGINT while its whole tree runs; and a SIGKILLed launcher's children end too (PR_SET_PDEATHSIG).
A coverage team's launch is stopped so by tests/test_runtime_supervision.py (SIGINT, SIGKILL).
The tree is read from /proc (psutil) just before the signal; afterwards not one of those pids may
live, no process may still name the run's folder or port, and the run's Zenoh port is free."""

import re
import signal
import subprocess

import psutil
import pytest
from mavlink_helpers import free_port_offset
from runtime_helpers import scenario, stop, wait_until, zenswarm

from zenswarm.core.session import SessionOptions, free_port, port_in_use

pytestmark = pytest.mark.processes


def _tree(proc: subprocess.Popen) -> list[psutil.Process]:
    try:
        return psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _started(proc: subprocess.Popen, last: str, timeout: float = 120.0) -> list[psutil.Process]:
    """The launcher's whole tree once a child whose command line holds ``last`` (what it starts
    last) runs."""
    def up():
        for p in _tree(proc):
            try:
                if last in " ".join(p.cmdline()):
                    return True
            except psutil.NoSuchProcess:
                pass
        return False

    if not wait_until(up, timeout, interval=0.2):
        out, err = stop(proc)
        raise AssertionError(f"{last!r} never started\n{out[-2000:]}\n{err[-2000:]}")
    return _tree(proc)


def _survivors(tree: list[psutil.Process], marks: list[str]) -> list[str]:
    """Who is still running of ``tree``, or of any process whose command line names one of ``marks``."""
    alive = []
    for p in tree:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                alive.append(f"{p.pid} {' '.join(p.cmdline())}")
        except psutil.NoSuchProcess:
            pass
    for p in psutil.process_iter(["pid", "cmdline"]):
        line = " ".join(p.info["cmdline"] or [])
        if any(m in line for m in marks) and "pytest" not in line:
            alive.append(f"{p.info['pid']} {line}")
    return sorted(set(alive))


def _signal_and_check(proc, last: str, endpoint: str, marks: list[str], signum=signal.SIGTERM, code=130,
                      ready=lambda: True, min_tree=3):
    tree = _started(proc, last)
    if not wait_until(ready, 120, interval=0.2):
        out, err = stop(proc)
        raise AssertionError(f"not ready\n{out[-2000:]}\n{err[-2000:]}")
    assert len(tree) >= min_tree, [" ".join(p.cmdline()) for p in tree]
    proc.send_signal(signum)
    try:
        out, err = proc.communicate(timeout=180)
    except subprocess.TimeoutExpired:
        out, err = stop(proc)
        raise AssertionError(f"the launcher did not end after {signum!r}\n{err[-3000:]}") from None
    if code is not None:
        assert proc.returncode == code, err[-3000:]
    # a child of a SIGKILLed launcher is SIGTERMed by the kernel and then stops by itself: give it time
    assert wait_until(lambda: not _survivors(tree, marks), 30, interval=0.2), _survivors(tree, marks)
    assert not port_in_use(endpoint)
    return out, err


def test_sigint_ends_a_leader_follower_launch_and_every_child(tmp_path):
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    proc = zenswarm("launch", "scenarios/leader_follower.toml", "--headless", "--realtime", "--duration", "600",
                    "--swarm", "siglf", "--endpoint", endpoint, "--quiet")
    _signal_and_check(proc, "--density-log", endpoint, [f"127.0.0.1:{port}"], signum=signal.SIGINT)


def _pursuit(tmp_path) -> tuple[subprocess.Popen, str]:
    """A chase that would run for 10 min, launched as `zenswarm launch` (secure: its own hub)."""
    text = open("scenarios/pursuit_wind.toml").read().replace("port_offset = 0", f"port_offset = {free_port_offset(12)}")
    text = re.sub(r"(?m)^max_duration_s = .*$", "max_duration_s = 600.0", text)   # still chasing when stopped
    text = re.sub(r"(?m)^start_s = .*$", "start_s = 2.0", text)     # the referee still waits for every vehicle
    text = re.sub(r"(?ms)^positions = \[.*?^\]\n", "positions = [[-0.8, -0.1], [1.8, 0.9], [2.6, 7.3], [6.5, 4.9]]\n",
                  text)                                             # 4 pursuers, as tests/test_pursuit_scenario.py's small runs
    (tmp_path / "chase.toml").write_text(text)
    endpoint = f"tls/127.0.0.1:{free_port()}"
    proc = zenswarm("launch", str(tmp_path / "chase.toml"), "--swarm", "sigpur", "--endpoint", endpoint,
                    "--summary", str(tmp_path / "s.json"))
    return proc, endpoint


def test_sigterm_ends_a_pursuit_launch_and_every_child_with_an_interrupted_summary(tmp_path):
    import json

    from zenswarm.bridge.pursuit_launch import _sim_clock

    proc, endpoint = _pursuit(tmp_path)
    clock = None

    def chasing():    # stopped mid-chase: the referee's summary so far, marked interrupted
        nonlocal clock
        clock = clock or _sim_clock(SessionOptions("sigpur", endpoint).as_identity("viewer"))
        return clock.tau() is not None

    try:
        _signal_and_check(proc, "--role evader", endpoint, [str(tmp_path), endpoint], ready=chasing)
    finally:
        if clock is not None:
            clock.close()
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["interrupted"] and summary["end"] == "stopped" and not summary["captured"]


def test_a_sigkilled_pursuit_launcher_leaves_no_child(tmp_path):
    proc, endpoint = _pursuit(tmp_path)
    _signal_and_check(proc, "--role evader", endpoint, [str(tmp_path), endpoint], signum=signal.SIGKILL, code=None)


def test_sigterm_while_a_pursuit_starts_ends_every_child_in_one_line(tmp_path):
    proc, endpoint = _pursuit(tmp_path)
    _, err = _signal_and_check(proc, "zenswarm.runtime.hub", endpoint, [str(tmp_path), endpoint], min_tree=1)
    assert "launch: stopped by a signal" in err and "Traceback" not in err


DEPLOYMENT = """
[[machine]]
name = "base"
addresses = ["127.0.0.1"]
roles = ["hub", "sim", "operator"]
ids = "0-5"
port = {port}
"""


def test_sigterm_ends_one_machine_of_a_deployment_and_every_child(tmp_path):
    path, _ = scenario(tmp_path, duration=600.0, swarm="sigdep")
    port = free_port()
    (tmp_path / "lab.toml").write_text(DEPLOYMENT.format(port=port))
    init = zenswarm("credentials", "init", "--deployment", str(tmp_path / "lab.toml"), "--dir", str(tmp_path / "c"))
    assert init.wait(120) == 0, init.stderr.read()
    proc = zenswarm("launch", str(path), "--deployment", str(tmp_path / "lab.toml"), "--machine", "base",
                    "--credentials", str(tmp_path / "c" / "bundles" / "base"), "--headless", "--realtime", "--quiet")
    _signal_and_check(proc, "--density-log", f"tcp/127.0.0.1:{port}", [str(tmp_path), f"127.0.0.1:{port}"])
