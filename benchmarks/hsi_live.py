"""Leader input -> haptic force latency and force rate of the live loop, lockstep and real time.

Runs ``zenswarm launch scenarios/leader_follower.toml`` (hub, simworld, 5 agents, haptic feedback,
scripted device: 9 processes) once per clock mode and prints, with the conditions (zenoh and numpy
versions, load before and after), the device's latency percentiles, forces per input, force rate,
time to each mark and the followers' worst edge error.

    python benchmarks/hsi_live.py [--realtime-only | --lockstep-only]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from importlib.metadata import version
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(mode: str) -> dict:
    from zenswarm.core.session import free_port

    with tempfile.TemporaryDirectory() as tmp:
        summary = Path(tmp) / "summary.json"
        subprocess.run([sys.executable, "-m", "zenswarm.cli.main", "launch", str(ROOT / "scenarios" / "leader_follower.toml"),
                        f"--{mode}", "--headless", "--quiet", "--summary", str(summary),
                        "--endpoint", f"tls/127.0.0.1:{free_port()}"], check=True, capture_output=True, text=True)
        return json.loads(summary.read_text())


def main() -> None:
    modes = ["lockstep", "realtime"]
    if "--realtime-only" in sys.argv:
        modes = ["realtime"]
    if "--lockstep-only" in sys.argv:
        modes = ["lockstep"]
    print(f"python {sys.version.split()[0]}, zenoh {version('eclipse-zenoh')}, numpy {version('numpy')}, "
          f"{os.cpu_count()} cpus")
    for mode in modes:
        load0 = os.getloadavg()[0]
        s = run(mode)
        op, dev = s["hsi"]["feedback"], s["hsi"]["device"]
        print(f"{mode}: load {load0:.1f} -> {os.getloadavg()[0]:.1f}; {s['t_end_s']:.2f} sim s in {s['wall_s']:.1f} s wall")
        print(f"  latency input -> force: p50 {dev['latency_ms_p50']:.2f} ms, p99 {dev['latency_ms_p99']:.2f} ms, "
              f"max {dev['latency_ms_max']:.2f} ms; {dev['forces']} forces / {dev['inputs']} inputs, "
              f"{dev['force_rate_hz_wall']:.1f} forces/s wall")
        print(f"  marks at {op['time_to_mark']} s, M~ in [{op['M_min']:.3g}, {op['M_max']:.3g}], "
              f"worst edge error {op['max_edge_error_m'] * 100:.1f} cm, feedback compute p50 "
              f"{op['feedback_compute_us_p50']:.0f} us")


if __name__ == "__main__":
    main()
