"""Benchmark: N simulated UAVs with the bridge and N pursuer agents in real time.

    python benchmarks/mavlink_pursuit.py --n 200 --json   # the hand-over circuit, hosted pursuers (auto)
    python benchmarks/mavlink_pursuit.py --n 12 --n 50
    python benchmarks/mavlink_pursuit.py --n 50 --scenario ring --agents-per-process 1   # the earlier runs

Scenarios (generated per N, pursuers at 2.5 m, capture radius 0.05 m):

- ``circuit`` (default): the pursuers on a jittered ring (radius max(6, 0.6 N / 2 pi) m: 0.6-0.75 m
  apart), a crossing wind w = (0.3, 0.4 sin 0.7 t), and a target faster than the pursuers
  (3 m/s against 1 m/s airspeed) lapping a circle 1 m outside the ring (evader.strategy =
  "circuit"): every few pursuers it passes take the role over, so each run has hundreds of
  activations (a pursuer starting or stopping its chase), each a timed setpoint-to-motion probe.
  (The relay-suboptimal evader in the same wind was tried first: offline it kept one holder for
  the whole chase, by design it stays inside the active pursuer's cell.)
- ``ring``: the earlier case: ring of radius 6 m, the report's wind, a target 17 m out running
  away at 0.42 m/s (one holder; two to seven probes a run).

Reported per N (``--json``: one object per N with at least ``n``, ``setpoint_hz_min``,
``link_losses``, ``failsafes``, ``latency_p50_ms``, ``latency_p99_ms``, ``activations``,
``startup_s``): setpoint rate at every vehicle (its own count over its own span; min / median /
max), setpoint and telemetry loss (MAVLink over loopback UDP), link losses (in all and in the
chase) and failsafes in the chase (``failsafes``; ``failsafes_total`` adds those at teardown,
where every vehicle fails safe to Hold once its agent has stopped), setpoint-to-motion latency (agent stamp to the first telemetry showing 10 % of
the commanded change, measured from the vehicle's velocity then: bridge/motion_probe.py; includes
the vehicle's own response and up to 50 ms of 20 Hz telemetry; ``--telemetry-hz``) over
``activations`` probes (``activations_dropped``: never reached in 5 s), beside it each probe's
floor (``floor_*``: the time the vehicle model itself needs for that 10 %, 32-67 ms with tau
0.3 s and 3 m/s^2) and the latency in excess of it (``excess_*``: network, scheduling, the
simulator's 50 Hz step and the telemetry's period), of which ``latency_agent_to_bridge``
is the first leg (agent stamp to the bridge), start-up (launch to the chase start: every
vehicle ready and every pursuer heard), CPU seconds per process, the pursuer hosts' round cost,
and the load average before and after (the machine may be shared). The vehicles' ground-station
link is off (uav.gcs_port = 0): nobody listens there, and at 200 vehicles it doubled the fleet's sends.
With ``BENCH_LOG_DIR`` set, every process's log and the launch summary (summary_N.json) are kept there.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

SEND_BASE = 14540


def free_ports(n: int) -> tuple[int, int]:
    """(port_offset, listen_base) whose 2 N MAVLink ports are free on loopback now."""
    rng = random.Random()
    for _ in range(200):
        offset, listen = rng.randrange(1000, 20000), rng.randrange(36000, 60000 - n)
        socks = []
        try:
            for port in [*(SEND_BASE + offset + i for i in range(n)), *(listen + i for i in range(n))]:
                s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(s)
                s.bind(("127.0.0.1", port))
            return offset, listen
        except OSError:
            continue
        finally:
            for s in socks:
                s.close()
    raise RuntimeError(f"no free block of {n} MAVLink port pairs on loopback")


def ring(n: int, radius: float, seed: int = 0) -> str:
    rng = np.random.default_rng(seed)
    angles = 2 * np.pi * np.arange(n) / n
    r = radius + rng.uniform(-0.3, 0.3, n) * min(1.0, 2 * np.pi * radius / n)
    return ", ".join(f"[{x:.2f}, {y:.2f}]" for x, y in zip(r * np.cos(angles), r * np.sin(angles)))


def scenario_text(n: int, chase_s: float, kind: str = "circuit", slow_claim_hz: float = 1.0,
                  telemetry_hz: float = 20.0) -> str:
    offset, listen = free_ports(n)
    if kind == "circuit":
        radius = max(6.0, 0.6 * n / (2 * np.pi))
        half = radius + 8.0
        wind = '["0.3", "0.4*sin(0.7*t)"]'
        evader = f'strategy = "circuit"\nstart = [{radius + 1.0:.2f}, 0.0]\nspeed_m_s = 3.0'
        start_s = 1.0
    else:
        radius, half = 6.0, 30.0
        wind = '["-0.2 - 0.2*cos(t)", "0.3"]'
        evader = "start = [12.0, 12.0]\nvelocity = [0.3, 0.3]"
        start_s = 12.0
    return f"""
[domain]
polygon = [[-{half}, -{half}], [{half}, -{half}], [{half}, {half}], [-{half}, {half}]]
[agents]
positions = [{ring(n, radius)}]
[wind]
kind = "uniform"
velocity = {wind}
[uav]
port_offset = {offset}
listen_base = {listen}
gcs_port = 0
telemetry_hz = {telemetry_hz}
[pursuit]
start_s = {start_s}
max_duration_s = {chase_s}
capture_radius_m = 0.05
slow_claim_hz = {slow_claim_hz}
[evader]
{evader}
"""


def run(n: int, chase_s: float, port: int, kind: str = "circuit", slow_claim_hz: float = 1.0, agent_nice: int = 0,
        agents_per_process="auto", telemetry_hz: float = 20.0) -> dict:
    from zenswarm.bridge.pursuit_launch import launch_pursuit

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bench_{n}.toml"
        path.write_text(scenario_text(n, chase_s, kind, slow_claim_hz, telemetry_hz))
        s = launch_pursuit(path, zenoh_port=port, log_dir=os.environ.get("BENCH_LOG_DIR") or tmp,
                           agent_nice=agent_nice, agents_per_process=agents_per_process)
    if os.environ.get("BENCH_LOG_DIR"):
        Path(os.environ["BENCH_LOG_DIR"], f"summary_{n}.json").write_text(json.dumps(s))
    v = s["mavlink"]
    if not v:
        raise SystemExit(f"n = {n}: no MAVLink counters (the bridge printed no summary; see its log)")
    rates = [x["setpoint_rate_hz"] for x in v if x["setpoint_rate_hz"] is not None]   # none: the fleet printed none
    sp_loss = [x["setpoint_loss"] for x in v if x["setpoint_loss"] is not None]
    tl_loss = [x["telemetry_loss"] for x in v if x["telemetry_loss"] is not None]
    lat = s["latency_setpoint_to_motion"] or {}
    floor, excess = s.get("latency_floor") or {}, s.get("latency_excess") or {}
    end = s["capture_time_s"] or chase_s
    return {
        "n": n, "scenario": kind, "setpoint_hz_min": min(rates) if rates else None,
        "link_losses": sum(x["link_losses"] for x in v),
        # vehicles fail safe to Hold at teardown (the agents stop first): the chase's are the figure
        "failsafes": s["failsafes_in_chase"] if rates else None,
        "failsafes_total": sum(x["failsafes"] for x in v) if rates else None,
        "latency_p50_ms": lat.get("p50_ms"), "latency_p99_ms": lat.get("p99_ms"), "activations": lat.get("n", 0),
        "latency_p90_ms": lat.get("p90_ms"),
        # per probe: the vehicle model's own time for the 10 % (lag and acceleration cap), and the latency beyond it
        "floor_p50_ms": floor.get("p50_ms"), "floor_p99_ms": floor.get("p99_ms"),
        "excess_p50_ms": excess.get("p50_ms"), "excess_p90_ms": excess.get("p90_ms"), "excess_p99_ms": excess.get("p99_ms"),
        "activations_dropped": s.get("probes_dropped"),
        # None unless every vehicle was ready when the chase started (else the referee gave up waiting)
        "startup_s": (round(s["conditions"]["fleet_up_s"] + s["chase_start_s"], 1)
                      if s["chase_start_s"] is not None and s["vehicles_ready_at_start"] == n else None),
        "chase_s": chase_s, "end": s["end"], "capture_time_s": s["capture_time_s"],
        "handovers": len(s["switch_times_s"]), "max_overlap_s": s["max_overlap_s"],
        "vehicles_ready_at_start": s["vehicles_ready_at_start"], "chase_start_delay_s": s["start_delay_s"],
        "setpoint_rate_hz": {"min": min(rates), "median": float(np.median(rates)), "max": max(rates)} if rates else None,
        "setpoint_loss": {"mean": float(np.mean(sp_loss)), "max": max(sp_loss)} if sp_loss else None,
        "telemetry_loss": {"mean": float(np.mean(tl_loss)), "max": max(tl_loss)} if tl_loss else None,
        "link_losses_in_chase": sum(1 for x in v for t in x["link_loss_chase_times_s"] if 0.0 <= t <= end),
        "latency_setpoint_to_motion": lat, "latency_agent_to_bridge": s.get("latency_agent_to_bridge"),
        "telemetry_hz": telemetry_hz, "slow_claim_hz": slow_claim_hz, "claims": s["claims"],
        "pursuer_hosts": s["pursuer_hosts"], "cpu_s": s["cpu_s"], "conditions": s["conditions"],
    }


def main() -> int:
    from zenswarm.core.session import free_port

    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, action="append", default=None)
    ap.add_argument("--scenario", choices=("circuit", "ring"), default="circuit")
    ap.add_argument("--chase", type=float, default=None, help="chase length, s (default: 40 circuit, 15 ring)")
    ap.add_argument("--port", type=int, default=None, help="the hub's port (default: a free one)")
    ap.add_argument("--agent-nice", type=int, default=0, help="run the agents at this nice level (world and bridge at 0)")
    ap.add_argument("--slow-claim-hz", type=float, default=1.0, help="relay rule 6 (0: every pursuer claims every round)")
    ap.add_argument("--agents-per-process", default="auto", metavar="K|auto",
                    help="pursuers per host process (default: auto, by the measured round cost)")
    ap.add_argument("--telemetry-hz", type=float, default=20.0,
                    help="LOCAL_POSITION_NED rate the bridge asks for (uav.telemetry_hz; its period is part of the latency)")
    ap.add_argument("--json", action="store_true", help="one JSON object per N, nothing else")
    args = ap.parse_args()
    chase = args.chase or (40.0 if args.scenario == "circuit" else 15.0)
    say = (lambda *a: None) if args.json else print
    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    say(f"# python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs; uptime: {uptime}")
    for n in args.n or [12, 50]:
        result = run(n, chase, args.port or free_port(), args.scenario, args.slow_claim_hz, args.agent_nice,
                     args.agents_per_process, args.telemetry_hz)
        result["agents_per_process"] = args.agents_per_process
        print(json.dumps(result))
        sys.stdout.flush()
    say(f"# after: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
