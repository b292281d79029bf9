"""A real run for the web console's tests: the launcher in real-time mode with the coverage
scenario (N robots), and ``zenswarm console`` joined to it on a free port."""

from __future__ import annotations

import json
import re
import urllib.error
import urllib.request
from contextlib import contextmanager
from pathlib import Path

from runtime_helpers import stop, wait_until, zenswarm

from zenswarm.core.session import SessionOptions, free_port, port_in_use

ROOT = Path(__file__).resolve().parents[1]
URL = re.compile(r"at (http://127\.0\.0\.1:\d+/\?token=(\S+))")


def coverage_scenario(tmp_path: Path, count: int, duration: float, swarm: str,
                      sample_every_s: float = 0.1) -> tuple[Path, SessionOptions]:
    """scenarios/coverage.toml with ``count`` robots, in real time, on a free hub port."""
    opts = SessionOptions(swarm=swarm, endpoint=f"tls/127.0.0.1:{free_port()}")  # secure, as by default
    text = (ROOT / "scenarios" / "coverage.toml").read_text()
    text = text.replace("count = 12", f"count = {count}").replace("duration = 10.0", f"duration = {duration}")
    # one process per robot (the main job runs hosts of 6): the tests name, stop and kill robots' processes
    text = text.replace("agents_per_process = 6", "agents_per_process = 1")
    text += (f'\n[sim]\nmode = "realtime"\n[network]\nswarm = "{opts.swarm}"\nendpoint = "{opts.endpoint}"\n'
             f"[launch]\nsample_every_s = {sample_every_s}\n")
    path = tmp_path / "coverage_rt.toml"
    path.write_text(text)
    return path, opts


def leader_follower_scenario(tmp_path: Path, swarm: str) -> tuple[Path, SessionOptions]:
    """scenarios/leader_follower.toml in real time with no device of its own: the console drives."""
    opts = SessionOptions(swarm=swarm, endpoint=f"tls/127.0.0.1:{free_port()}")  # secure, as by default
    text = (ROOT / "scenarios" / "leader_follower.toml").read_text()
    text = text.replace('device = "scripted"', 'device = "keyboard"').replace("duration_s = 25.0", "duration_s = 60.0")
    text = text.replace('script = "leader_follower_path.toml"', f'script = "{ROOT / "scenarios" / "leader_follower_path.toml"}"')
    text = text.replace("[sim]\n", '[sim]\nmode = "realtime"\n')
    text += f'\n[network]\nswarm = "{opts.swarm}"\nendpoint = "{opts.endpoint}"\n'
    path = tmp_path / "leader_follower_rt.toml"
    path.write_text(text)
    return path, opts


class Console:
    def __init__(self, url: str, token: str, opts: SessionOptions, scenario: Path | None = None):
        self.url, self.token = url, token
        self.swarm, self.endpoint = opts.swarm, opts.endpoint
        self.opts, self.scenario = opts, scenario
        self.base = url.split("/?")[0]

    def call(self, method: str, path: str, body: bytes | None = None, token: bool = True) -> tuple[int, dict]:
        req = urllib.request.Request(self.base + path, data=body, method=method,
                                     headers={"X-Zenswarm-Token": self.token} if token else {})
        try:
            with urllib.request.urlopen(req, timeout=20) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    def state(self) -> dict:
        code, data = self.call("GET", "/api/state")
        assert code == 200, data
        return data

    def scene(self) -> dict:
        """The next scene of the live stream (the first server-sent event)."""
        req = urllib.request.Request(self.base + "/api/events", headers={"X-Zenswarm-Token": self.token})
        with urllib.request.urlopen(req, timeout=20) as r:
            for line in r:
                if line.startswith(b"data: "):
                    return json.loads(line[6:])
        raise AssertionError("the event stream ended without a scene")

    def density(self, **body) -> tuple[int, dict]:
        return self.call("POST", "/api/density", json.dumps(body).encode())


@contextmanager
def console_process(*args: str, opts: SessionOptions | None = None, scenario: Path | None = None):
    """``zenswarm console --port 0 ARGS``; yields its Console once it printed its URL, stops it on the way out."""
    console = zenswarm("console", "--port", "0", *args)
    try:
        line = console.stdout.readline()
        m = URL.search(line)
        assert m, (line, console.stderr.read() if console.poll() is not None else "")
        yield Console(m.group(1), m.group(2), opts or SessionOptions(), scenario)
    finally:
        _, err = stop(console)
        if "Traceback" in err:      # a scene that failed: say why beside the test's own failure
            print(f"console stderr:\n{err[-4000:]}")


def another_console(c: Console, name: str):
    """A second console on the same run as ``c``, named ``name``."""
    return console_process("--scenario", str(c.scenario), "--swarm", c.swarm, "--endpoint", c.endpoint,
                           "--name", name, opts=c.opts, scenario=c.scenario)


@contextmanager
def running_console(tmp_path: Path, count: int = 6, duration: float = 60.0, swarm: str = "web", kind: str = "coverage",
                    name: str | None = None, sample_every_s: float = 0.1, record: Path | None = None):
    """Yields (Console, summary path); stops the console and the launch on the way out (``record``:
    the launch records the run there too, MCAP)."""
    if kind == "coverage":
        path, opts = coverage_scenario(tmp_path, count, duration, swarm, sample_every_s)
    else:
        path, opts = leader_follower_scenario(tmp_path, swarm)
    summary = tmp_path / "run.json"
    launch = zenswarm("launch", str(path), "--headless", "--summary", str(summary),
                      *(("--record", str(record)) if record else ()))
    try:
        assert wait_until(lambda: port_in_use(opts.endpoint), 60), "the launcher's hub never listened"
        with console_process("--scenario", str(path), "--swarm", opts.swarm, "--endpoint", opts.endpoint,
                             *(("--name", name) if name else ()), opts=opts, scenario=path) as c:
            assert wait_until(lambda: (lambda s: s["t"] is not None and len(s["robots"]) == count)(c.state()), 90), \
                "the console never saw the robots"
            yield c, summary
    finally:
        out, err = stop(launch, timeout=60)
        if summary.exists() and not json.loads(summary.read_text()).get("final"):   # killed before its last word
            print(f"launch did not finish its summary:\n{out[-2000:]}\n{err[-3000:]}")
