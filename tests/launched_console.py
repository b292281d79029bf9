"""A real run started the way an operator starts one: ``zenswarm launch S --console``, whose output
gives the console's URL and token (console_helpers.py starts the console as a second command)."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
from contextlib import contextmanager
from pathlib import Path

from console_helpers import URL, Console, coverage_scenario, leader_follower_scenario
from runtime_helpers import wait_until, zenswarm


@contextmanager
def launched_console(tmp_path: Path, kind: str = "coverage", count: int = 6, duration: float = 60.0,
                     swarm: str = "web", extra: tuple[str, ...] = (), launch_table: str = ""):
    """Yields (Console, the launch's process, its stdout lines so far, the scenario, its session
    options); stops the launch on the way out. ``launch_table``: lines added to a coverage run's [launch]."""
    if kind == "coverage":
        path, opts = coverage_scenario(tmp_path, count, duration, swarm)
        path.write_text(path.read_text() + launch_table)
    else:
        path, opts = leader_follower_scenario(tmp_path, swarm)
    launch = zenswarm("launch", str(path), "--headless", "--console", "--console-port", "0",
                      "--summary", str(tmp_path / "run.json"), *extra)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(launch.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        assert wait_until(lambda: any(URL.search(ln) for ln in lines) or launch.poll() is not None, 120), lines
        m = next((URL.search(ln) for ln in lines if URL.search(ln)), None)
        assert m, (lines, launch.stderr.read() if launch.poll() is not None else "")
        c = Console(m.group(1), m.group(2), opts)
        n = count if kind == "coverage" else None
        assert wait_until(lambda: (lambda s: s["t"] is not None and len(s["robots"]) == (n or len(s["robots"]))
                                   and s["robots"])(c.state()), 90), "the console never saw the robots"
        yield c, launch, lines, path, opts
    finally:
        if launch.poll() is None:
            launch.send_signal(signal.SIGTERM)
        try:
            launch.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(launch.pid, signal.SIGKILL)
            launch.wait()
        reader.join(timeout=5)
