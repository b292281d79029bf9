"""Start, supervise and stop the live leader-follower loop on one machine (``zenswarm hsi live``).

Order matters in lockstep: the hub first, then the feedback and device processes (so the first
tick already has a device to wait for), one agent per robot, and simworld last as a client (it
waits for every agent's liveliness before its first tick). The run ends when the device has driven
``duration`` sim seconds; every process prints one JSON line on exit, collected into the result.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, free_port, port_in_use


def _json_tail(text: str) -> dict | None:
    for line in reversed(text.strip().splitlines()):
        if line.startswith("{"):
            try:
                return json.loads(line)
            except json.JSONDecodeError:
                return None
    return None


def run_live(scenario: Path, opts: SessionOptions, duration: float | None = None, rrd=None,
             timeout_s: float = 300.0, lockstep: bool | None = None) -> dict:
    from zenswarm.hsi.settings import load_leader_follower

    lf = load_leader_follower(scenario)
    duration = duration or lf.duration_s
    if port_in_use(opts.endpoint):
        opts = opts.with_(endpoint=f"tcp/127.0.0.1:{free_port()}")
    net = opts.to_args()
    mode = [] if lockstep is None else ["--lockstep" if lockstep else "--realtime"]
    py = [sys.executable, "-m", "zenswarm.cli.main"]
    hsi = [*py, "hsi"]
    procs: dict[str, subprocess.Popen] = {}

    def start(name, args):
        procs[name] = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    started = time.monotonic()
    try:
        start("hub", [sys.executable, "-m", "zenswarm.core.hub", *net])
        time.sleep(0.3)
        start("feedback", [*hsi, "feedback", str(scenario), *net, *(["--rrd", str(rrd)] if rrd else [])])
        start("device", [*hsi, "device", str(scenario), "--duration", str(duration), *net])
        for name in ("feedback", "device"):     # their first line: session open, token declared
            line = procs[name].stdout.readline()
            if "ready" not in line:
                raise ZenswarmError(f"hsi {name} did not start: {procs[name].stderr.read().strip()[-300:]}")
        for i in range(len(lf.positions)):
            start(f"agent{i}", [*hsi, "agent", str(scenario), "--id", str(i), *mode, *net])
        start("sim", [*py, "sim", str(scenario), "--client", "--duration", str(duration + 1.0), *mode, *net])
        try:
            procs["device"].wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise ZenswarmError(f"live loop did not finish within {timeout_s} s") from None
    finally:
        for name in ["sim", "feedback", *[n for n in procs if n.startswith("agent")], "hub"]:
            if name in procs and procs[name].poll() is None:
                procs[name].send_signal(signal.SIGTERM)
        outputs = {}
        for name, p in procs.items():
            try:
                out, err = p.communicate(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                out, err = p.communicate()
            outputs[name] = (p.returncode, out, err)
    wall = time.monotonic() - started
    failed = {n: (rc, err.strip().splitlines()[-1:] if err else []) for n, (rc, _, err) in outputs.items()
              if rc not in (0, -signal.SIGTERM)}
    result = {
        "operator": _json_tail(outputs["feedback"][1]),
        "device": _json_tail(outputs["device"][1]),
        "agents": [_json_tail(outputs[n][1]) for n in sorted(outputs) if n.startswith("agent")],
        "sim": outputs["sim"][1].strip().splitlines() if "sim" in outputs else None,
        "wall_s": wall,
    }
    if failed:
        result["failed"] = failed
    return result
