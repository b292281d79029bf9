"""Benchmark: N simulated UAVs with the bridge and N pursuer agents in real time.

    python benchmarks/mavlink_pursuit.py            # N = 12 and 50
    python benchmarks/mavlink_pursuit.py --n 12
    python benchmarks/mavlink_pursuit.py --n 50 --slow-claim-hz 0   # every pursuer claims every round

Each case generates a pursuit scenario (pursuers on a jittered ring of radius 6 m, wind as in the
report's section 3.4, a target starting 17 m out and running away at 0.42 m/s so that the chase
lasts the whole ``--chase`` seconds) and runs it with bridge/pursuit_launch.py. Reported:
achieved setpoint rate at the vehicles (Hz, bridge streams at 10), setpoint and telemetry loss
(1 - received / sent, MAVLink over loopback UDP), setpoint-to-motion latency (agent stamp to the
first telemetry showing the vehicle responding; includes the 0.3 s first-order lag reaching 10 %
of a step, about 30 ms), and CPU seconds per process over the run, and the relay's claim load (claims/s, deliveries/s). Conditions printed with the
figures: N, chase length, CPU count, load average before/after (the machine may be shared).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np


def scenario_text(n: int, chase_s: float, seed: int = 0, slow_claim_hz: float = 1.0) -> str:
    rng = np.random.default_rng(seed)
    angles = 2 * np.pi * np.arange(n) / n
    radius = 6.0 + rng.uniform(-0.3, 0.3, n)
    pts = np.c_[radius * np.cos(angles), radius * np.sin(angles)]
    positions = ", ".join(f"[{x:.2f}, {y:.2f}]" for x, y in pts)
    return f"""
[domain]
polygon = [[-30.0, -30.0], [30.0, -30.0], [30.0, 30.0], [-30.0, 30.0]]
[agents]
positions = [{positions}]
[wind]
kind = "uniform"
velocity = ["-0.2 - 0.2*cos(t)", "0.3"]
[uav]
port_offset = 3000
listen_base = 19000
[pursuit]
start_s = 12.0
max_duration_s = {chase_s}
capture_radius_m = 0.05
slow_claim_hz = {slow_claim_hz}
[evader]
start = [12.0, 12.0]
velocity = [0.3, 0.3]
"""


def run(n: int, chase_s: float, port: int, slow_claim_hz: float = 1.0, agent_nice: int = 0,
        agents_per_process=None) -> dict:
    from zenswarm.bridge.pursuit_launch import launch_pursuit

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bench_{n}.toml"
        path.write_text(scenario_text(n, chase_s, slow_claim_hz=slow_claim_hz))
        s = launch_pursuit(path, zenoh_port=port, log_dir=tmp, agent_nice=agent_nice,
                           agents_per_process=agents_per_process)
    v = s["mavlink"]
    rates = [x["setpoint_rate_hz"] for x in v]
    sp_loss = [x["setpoint_loss"] for x in v if x["setpoint_loss"] is not None]
    tl_loss = [x["telemetry_loss"] for x in v if x["telemetry_loss"] is not None]
    return {
        "n": n, "chase_s": chase_s, "slow_claim_hz": slow_claim_hz, "claims": s["claims"], "end": s["end"], "vehicles_ready_at_start": s["vehicles_ready_at_start"],
        "chase_start_delay_s": s["start_delay_s"],
        "setpoint_rate_hz": {"min": min(rates), "median": float(np.median(rates)), "max": max(rates)},
        "setpoint_loss": {"mean": float(np.mean(sp_loss)), "max": max(sp_loss)},
        "telemetry_loss": {"mean": float(np.mean(tl_loss)), "max": max(tl_loss)},
        "failsafes_in_chase": s["failsafes_in_chase"], "link_losses": sum(x["link_losses"] for x in v),
        "link_losses_in_chase": sum(1 for x in v for t in x["link_loss_chase_times_s"] if 0.0 <= t <= chase_s),
        "latency_setpoint_to_motion": s["latency_setpoint_to_motion"],
        "cpu_s": s["cpu_s"], "conditions": s["conditions"],
    }


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, action="append", default=None)
    ap.add_argument("--chase", type=float, default=15.0)
    ap.add_argument("--port", type=int, default=17600)
    ap.add_argument("--agent-nice", type=int, default=0, help="run the agents at this nice level (world and bridge at 0)")
    ap.add_argument("--slow-claim-hz", type=float, default=1.0, help="relay rule 6 (0: every pursuer claims every round)")
    ap.add_argument("--agents-per-process", default=None, metavar="K|auto",
                    help="pursuers per process (default: one process per pursuer)")
    args = ap.parse_args()
    uptime = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    print(f"# python {platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} CPUs; uptime: {uptime}")
    for n in args.n or [12, 50]:
        result = run(n, args.chase, args.port, args.slow_claim_hz, args.agent_nice, args.agents_per_process)
        result["agents_per_process"] = args.agents_per_process or 1
        print(json.dumps(result))
        sys.stdout.flush()
    print(f"# after: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
