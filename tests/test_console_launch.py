"""One command to a live console, and a swarm that says what it runs (issue 23, item 1), against
real runs: ``zenswarm launch S --console`` prints the console's URL; ``zenswarm console`` with no
``--scenario`` shows the view of what the swarm runs; a ``--scenario`` that differs is refused in
one line naming the first difference."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
import tomllib

import pytest
from console_helpers import URL, Console
from launched_console import launched_console
from runtime_helpers import stop, wait_until, zenswarm

from zenswarm.core import running_scenario
from zenswarm.core.session import SessionOptions, free_port, open_session

pytestmark = pytest.mark.processes


def _cli(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_launch_console_shows_the_leader_view_and_the_swarm_answers_for_its_scenario(tmp_path):
    with launched_console(tmp_path, kind="leader_follower", swarm="lfweb") as (c, launch, lines, path, opts):
        state = c.state()
        assert state["kind"] == "leader-follower"
        assert state["domain"] == tomllib.loads(path.read_text())["domain"]["polygon"]
        assert "leader" in c.scene()
        # the swarm's own word, read as the viewer reads it: the very file the launch was given
        with open_session(opts.as_identity("viewer")) as s:
            running = running_scenario.fetch(s, opts.swarm)
        assert running is not None and running.toml == path.read_text() and running.name == path.name

        # a second console with no --scenario: it asks the swarm, and shows the leader too
        second = zenswarm("console", "--port", "0", "--swarm", opts.swarm, "--endpoint", opts.endpoint)
        try:
            line = second.stdout.readline()
            assert URL.search(line) and "leader_follower view" in line, (line, second.poll())
        finally:
            stop(second)

        # the coverage scenario is not what runs: refused, naming where they first differ
        other = tmp_path / "other.toml"
        text = path.read_text()
        other.write_text(text.replace("[leader_follower]", "[leader_follower]\nmass = 9.0", 1))
        first = running_scenario.first_difference(tomllib.loads(other.read_text()), tomllib.loads(text))
        done = _cli("console", "--port", "0", "--scenario", str(other), "--swarm", opts.swarm,
                    "--endpoint", opts.endpoint)
        assert done.returncode == 2, done
        assert done.stderr.strip() == (f"error: --scenario {other} differs from the running swarm's scenario at "
                                       f"{first}"), done.stderr
        assert first.startswith("leader_follower.mass: 9.0 != (absent)")

        # the viewer too: refused for the other file, and with none it records the running one
        done = _cli("viz", "--headless", "--record", str(tmp_path / "no.rrd"), "--scenario", str(other),
                    "--swarm", opts.swarm, "--endpoint", opts.endpoint)
        assert done.returncode == 2 and done.stderr.strip().endswith(f"at {first}"), done.stderr
        viz = zenswarm("viz", "--headless", "--record", str(tmp_path / "lf.rrd"), "--swarm", opts.swarm,
                       "--endpoint", opts.endpoint)
        assert wait_until(lambda: (tmp_path / "lf.rrd").exists() and (tmp_path / "lf.rrd").stat().st_size > 0
                          or viz.poll() is not None, 60)
        time.sleep(2.0)
        out, err = stop(viz)
        assert viz.returncode == 0 and re.search(r"viz: logged [1-9]\d* frames", out), (out, err)


def test_console_with_no_swarm_keeps_the_start_hint(tmp_path):
    from zenswarm.core.session import free_port

    done = _cli("console", "--port", "0", "--swarm", "nobody", "--endpoint", f"tls/127.0.0.1:{free_port()}")
    assert done.returncode == 2
    assert "no swarm 'nobody' is running" in done.stderr and "zenswarm launch" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


@pytest.mark.timeout(600)
def test_launch_console_serves_a_secure_pursuit_run_and_every_uav_process_has_a_health_row(tmp_path):
    """``zenswarm launch pursuit.toml --console`` on the secure default: the console (as the operator,
    whose rows now cover the pursuit view) shows the twelve UAVs and the target, and the fleet's
    health lists the vehicles' world, the bridge, the evader and the pursuers, each alive."""
    from test_pursuit_scenario import copy_scenario

    path = copy_scenario(tmp_path)
    endpoint = f"tls/127.0.0.1:{free_port()}"
    launch = zenswarm("launch", str(path), "--console", "--console-port", "0", "--endpoint", endpoint)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(iter(launch.stdout.readline, "")), daemon=True)
    reader.start()
    try:
        assert wait_until(lambda: any(URL.search(ln) for ln in lines) or launch.poll() is not None, 180), lines
        m = next((URL.search(ln) for ln in lines if URL.search(ln)), None)
        assert m, (lines, launch.stderr.read() if launch.poll() is not None else "")
        c = Console(m.group(1), m.group(2), SessionOptions(endpoint=endpoint))
        assert c.state()["kind"] == "pursuit"

        def roles_alive() -> set[str]:
            return {r["role"] for r in c.state()["processes"] if r["alive"]}

        needed = {"hub", "fleet", "bridge", "evader", "console"}
        assert wait_until(lambda: needed <= roles_alive(), 120), c.state()["processes"]
        assert wait_until(lambda: len(c.state()["robots"]) == 12, 120), c.state()["robots"]
        assert wait_until(lambda: c.scene()["pursuit"]["target"] is not None, 60)
        # the pursuers beat too (they are hosts of the one runtime), one row per process, all twelve ids
        def pursuer_ids() -> set[int]:
            return {i for r in c.state()["processes"] if r["alive"] and r["role"] in ("agent", "host") for i in r["ids"]}

        assert wait_until(lambda: pursuer_ids() == set(range(12)), 120), c.state()["processes"]
        assert launch.wait(timeout=300) == 0, launch.stderr.read()[-2000:]
    finally:
        if launch.poll() is None:
            launch.send_signal(signal.SIGTERM)
            launch.wait(timeout=60)
        reader.join(timeout=5)
