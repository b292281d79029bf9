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
    return SessionOptions(swarm=swarm, endpoint=f"tcp/127.0.0.1:{free_port()}")


def spawn(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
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
    proc = spawn("-m", "zenswarm.core.hub", *opts.to_args())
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
