"""Benchmark: the bridge alone at N vehicles: the simulated fleet, `zenswarm bridge` and one
process standing in for the pursuers (this one), no referee.

    python benchmarks/bridge_scale.py --n 200 --json
    python benchmarks/bridge_scale.py --n 50 --n 200 --duration 30

This process publishes every vehicle's ``VehicleSetpoint`` at 10 Hz as a pursuer host does (one
session, one publisher per vehicle; each round's setpoint differs a little from the last, as a
chasing pursuer's does, and every ``--switch-s`` seconds each vehicle's flips direction, 1.2 m/s,
at its own phase: a timed setpoint-to-motion probe in the bridge), and counts the telemetry it hears.
After every vehicle is ready it runs ``--duration`` seconds more and reports the bridge's and the
fleet's CPU over those seconds (share of a core) and, over the whole run, the setpoint rate each
vehicle saw (its own count over its own span, as mavlink_pursuit.py), link losses, failsafes (until
the setpoints stop; ``failsafes_total`` adds those at teardown) and
the bridge's setpoint-to-motion latency over every probe. The pursuers' law,
the claims and the referee are left out on purpose: what is left is the bridge's cost for N
vehicles, to compare two versions of it on the same machine (run this file with each version's
interpreter). The load average is printed beside each figure.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from mavlink_pursuit import free_ports, ring  # noqa: E402

PY = [sys.executable, "-m"]


def scenario_text(n: int) -> str:
    offset, listen = free_ports(n)
    radius = max(6.0, 0.6 * n / (2 * math.pi))
    half = radius + 8.0
    return f"""
[domain]
polygon = [[-{half}, -{half}], [{half}, -{half}], [{half}, {half}], [-{half}, {half}]]
[agents]
positions = [{ring(n, radius)}]
[uav]
port_offset = {offset}
listen_base = {listen}
gcs_port = 0
"""


def cpu_seconds(pid: int) -> float:
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def setpoint(i: int, n: int, t: float, switch_s: float) -> tuple[float, float]:
    """Vehicle i's command at time t: 0.6 m/s east or west, flipping every ``switch_s`` at phase
    i / n, with a small turn each round (so that every round's setpoint is new)."""
    sign = 1.0 if math.sin(math.pi * (t / switch_s + i / n)) >= 0 else -1.0
    return 0.6 * sign, 0.05 * math.sin(2.0 * t + i)


def _line(proc, what: str, timeout: float = 60.0) -> dict:
    out: list[str] = []
    reader = threading.Thread(target=lambda: out.append(proc.stdout.readline()), daemon=True)
    reader.start()
    reader.join(timeout)
    if not out or not out[0].startswith("{"):
        raise SystemExit(f"{what} did not start within {timeout:g} s (exit code {proc.poll()})")
    return json.loads(out[0])


def _summary(proc, timeout: float = 30.0) -> dict:
    proc.terminate()
    try:
        text, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        text, _ = proc.communicate()
    lines = [line for line in text.splitlines() if line.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


def run(n: int, duration_s: float, switch_s: float, warmup_timeout_s: float, log_dir: Path) -> dict:
    from zenswarm.core import keys, wire
    from zenswarm.core.session import SessionOptions, free_port, open_session

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bridge_{n}.toml"
        path.write_text(scenario_text(n))
        port = free_port()
        endpoint = ["--endpoint", f"tcp/127.0.0.1:{port}", "--insecure"]
        started = time.monotonic()
        load_before = os.getloadavg()
        fleet = subprocess.Popen(PY + ["zenswarm.simworld.uav_fleet", "--scenario", str(path)], stdout=subprocess.PIPE,
                                 stderr=open(log_dir / f"fleet_{n}.log", "w"), text=True)
        bridge = None
        try:
            _line(fleet, "the fleet")
            fleet_t0 = time.monotonic()   # about the fleet's clock zero (its failsafe times)
            bridge = subprocess.Popen(PY + ["zenswarm.cli.main", "bridge", str(path), "--hub", *endpoint],
                                      stdout=subprocess.PIPE, stderr=open(log_dir / f"bridge_{n}.log", "w"), text=True)
            _line(bridge, "the bridge")
            ready, heard = [False] * n, [0]
            lock = threading.Lock()

            def on_state(sample):
                heard[0] += 1
                if not all(ready):
                    msg = wire.decode(sample.payload, wire.VehicleState)
                    if msg is not None and 0 <= msg.id < n:
                        with lock:
                            ready[msg.id] = msg.ready

            with open_session(SessionOptions(endpoint=f"tcp/127.0.0.1:{port}", insecure=True), "client") as session:
                sub = session.declare_subscriber(keys.uav_state("default"), on_state)
                pubs = [session.declare_publisher(keys.uav_setpoint("default", i)) for i in range(n)]
                t0 = time.monotonic()
                deadline = t0 + warmup_timeout_s
                up_s = cpu0 = fleet0 = heard0 = t_start = None
                next_round = t0
                while True:
                    now = time.monotonic()
                    if up_s is None and all(ready):
                        up_s = now - started
                        t_start, cpu0, fleet0, heard0 = now, cpu_seconds(bridge.pid), cpu_seconds(fleet.pid), heard[0]
                        window = (now - t0, now - t0 + duration_s)
                    if up_s is None and now > deadline:
                        break
                    if t_start is not None and now - t_start >= duration_s:
                        break
                    t = now - t0
                    stamp = time.time()
                    for i in range(n):
                        vx, vy = setpoint(i, n, t, switch_s)
                        pubs[i].put(wire.encode(wire.VehicleSetpoint(id=i, vx_m_s=vx, vy_m_s=vy, stamp=stamp)))
                    next_round += 0.1
                    time.sleep(max(0.0, next_round - time.monotonic()))
                t_end = time.monotonic() - fleet_t0
                measured = (time.monotonic() - t_start) if t_start is not None else None
                cpu = (cpu_seconds(bridge.pid) - cpu0) if cpu0 is not None else None
                fleet_cpu = (cpu_seconds(fleet.pid) - fleet0) if fleet0 is not None else None
                heard_n = heard[0] - (heard0 or 0)
                sub.undeclare()
            b = _summary(bridge)
            bridge = None
            f = _summary(fleet)
        finally:
            for proc in (bridge, fleet):
                if proc is not None and proc.poll() is None:
                    proc.kill()
                    proc.wait()
    vehicles = f.get("vehicles") or []
    rates = [v["setpoint_rate_hz"] for v in vehicles]
    links = b.get("vehicles") or []
    lat = b.get("latency_setpoint_to_motion") or {}
    return {
        "n": n, "measured_s": round(measured, 1) if measured else None, "startup_s": round(up_s, 1) if up_s else None,
        "ready": sum(ready), "bridge_cpu_cores": round(cpu / measured, 3) if cpu is not None else None,
        "fleet_cpu_cores": round(fleet_cpu / measured, 3) if fleet_cpu is not None else None,
        "states_heard_hz_per_vehicle": round(heard_n / measured / n, 2) if measured else None,
        "setpoint_hz_min": min(rates) if rates else None,
        "setpoint_hz_median": sorted(rates)[len(rates) // 2] if rates else None,
        "link_losses": sum(x["link_losses"] for x in links),
        # the vehicles fail safe at teardown (the setpoints stop first): those in the run are the figure
        "failsafes": sum(1 for v in vehicles for t in v["failsafe_times_s"] if t < t_end),
        "failsafes_total": sum(v["failsafes"] for v in vehicles),
        "latency_p50_ms": lat.get("p50_ms"), "latency_p99_ms": lat.get("p99_ms"), "activations": lat.get("n", 0),
        "latency_agent_to_bridge": b.get("latency_agent_to_bridge"),
        "load_before": [round(x, 2) for x in load_before], "load_after": [round(x, 2) for x in os.getloadavg()],
        "window_s": [round(x, 1) for x in window] if t_start is not None else None,
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, action="append", default=None)
    ap.add_argument("--duration", type=float, default=30.0, help="measured seconds once every vehicle is ready")
    ap.add_argument("--switch-s", type=float, default=2.0, help="each vehicle's command flips every this many s")
    ap.add_argument("--warmup-timeout", type=float, default=90.0)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    log_dir = Path(os.environ.get("BENCH_LOG_DIR") or tempfile.mkdtemp(prefix="bridge_scale_"))
    log_dir.mkdir(parents=True, exist_ok=True)
    for n in args.n or [50, 200]:
        print(json.dumps(run(n, args.duration, args.switch_s, args.warmup_timeout, log_dir)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
