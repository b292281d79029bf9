"""Helpers for runtime tests that start real processes on loopback (a free port per test)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from contextlib import contextmanager

from zenswarm.core.session import SessionOptions, free_port


def options(swarm: str = "test") -> SessionOptions:
    """Plain tcp, no access control: for tests of the session and the wire, not of security."""
    return SessionOptions(swarm=swarm, endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)


def cli_session(opts: SessionOptions) -> list[str]:
    """The flags a hand-typed command would give for ``opts`` (no --credentials: it finds its own)."""
    return ["--swarm", opts.swarm, "--endpoint", opts.endpoint, *(["--insecure"] if opts.insecure else [])]


def spawn(*args: str, env: dict | None = None, **kw) -> subprocess.Popen:
    env = dict(env or os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, start_new_session=True, **kw)


def zenswarm(*args: str, **kw) -> subprocess.Popen:
    return spawn("-m", "zenswarm.cli.main", *args, **kw)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> tuple[str, str]:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
    return out, err


@contextmanager
def hub(opts: SessionOptions):
    proc = spawn("-m", "zenswarm.runtime.hub", *opts.to_args())
    try:
        line = proc.stdout.readline()
        assert "hub listening" in line, (line, proc.stderr.read() if proc.poll() is not None else "")
        yield proc
    finally:
        stop(proc)


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return predicate()


STATIC_SCENARIO = """
[domain]
polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]
[agents]
positions = [[0.1, 0.1], [0.2, 0.15], [0.15, 0.3], [0.35, 0.2], [0.3, 0.35], [0.12, 0.5]]
[density]
floor = 0.2
[[density.gaussian]]
name = "blob"
weight = 1.0
sigma = 0.2
mean = [0.5, 0.5]
[control]
law = "{law}"
kappa = 2.0
dt = 0.05
duration = {duration}
[sim]
mode = "lockstep"
tick_timeout_s = 3.0
[network]
swarm = "{swarm}"
endpoint = "{endpoint}"
exchange = "{exchange}"
round_timeout_s = 2.0
max_age_s = 5.0
[launch]
sample_every_s = 0.1
"""


def scenario(tmp_path, name="run", law="tvd-d1", duration=3.0, swarm="t", endpoint=None, exchange="addressed", extra="",
             insecure=False):
    """A 6-robot scenario file and the session options of an observer of its run.

    Secure by default (tls endpoint; the observer is the swarm's viewer identity, from the default
    folder that tests/conftest.py points at a temporary state directory); ``insecure`` for plain tcp.
    """
    endpoint = endpoint or f"{'tcp' if insecure else 'tls'}/127.0.0.1:{free_port()}"
    path = tmp_path / f"{name}.toml"
    path.write_text(STATIC_SCENARIO.format(law=law, duration=duration, swarm=swarm, endpoint=endpoint,
                                           exchange=exchange) + extra)
    return path, SessionOptions(swarm=swarm, endpoint=endpoint, insecure=insecure).as_identity("viewer")


def launch(path, summary, *extra, timeout=150):
    """Run ``zenswarm launch`` to completion; returns (CompletedProcess-like proc, out, err, summary dict)."""
    import json

    proc = zenswarm("launch", str(path), "--headless", "--summary", str(summary), *extra)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=20)
        raise AssertionError(f"launch timed out\n{out}\n{err}") from exc
    data = json.loads(summary.read_text()) if summary.exists() else None
    return proc, out, err, data


def host_for(path, ids=(0,), role="coverage", opts: SessionOptions | None = None):
    """A ``Host`` of the scenario at ``path`` (not running: no session until ``run``), for tests
    that feed its callbacks or open its session by hand."""
    import threading

    from zenswarm.agents.host import Host, HostSettings, settings_from, stepper_for
    from zenswarm.agents.host_exchange import batch_region_side
    from zenswarm.core.scenario import load_scenario

    scn = load_scenario(path)
    cfg = settings_from(scn, "leader-follower" if role == "leader-follower" else None, scenario_path=path)
    side = batch_region_side(scn.runtime.batch_region_m, scn.domain_polygon(), len(scn.initial_positions()), len(ids))
    return Host(scn, opts or SessionOptions(), HostSettings(tuple(ids), cfg, side), stepper_for(role, scn, cfg, path),
                threading.Event())
