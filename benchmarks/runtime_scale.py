"""N = 10, 25, 50 agent processes in real time at 20 Hz, for each exchange (addressed, regions, all).

Runs the real launcher (hub, simworld, one process per robot) on loopback and reports, per case:
achieved control rate per agent (Hz: mean and minimum over agents), message age p50 / p99 (ms:
median of the agents' p50, worst agent's p99), messages received per agent per tick, CPU (% of one
core) and RSS (MB) per agent process (Linux /proc), and the final centroid error. The domain grows
with N (side sqrt(N / 12) m, the main scenario's robot density), so the region grid (0.25 m) has more
cells at larger N. Target (issue 3): 50 processes hold 20 Hz with p99 age under 100 ms on 2 cores.
The hub's and simworld's CPU are reported too (they scale with the messages routed and the robots).

    python benchmarks/runtime_scale.py                 # all nine cases, 10 s of sim time each
    python benchmarks/runtime_scale.py --n 50 --exchange addressed all --duration 8

The machine's load (``uptime``) is printed before and after each case: figures taken on a shared
machine are upper bounds of what an idle one gives.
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

import numpy as np

from zenswarm.core.scenario import load_scenario
from zenswarm.core.session import SessionOptions, free_port
from zenswarm.runtime.launcher import Launcher, settings_from

TEMPLATE = """
[domain]
polygon = [[0, 0], [{L}, 0], [{L}, {L}], [0, {L}]]
[agents]
count = {n}
seed = 1
[density]
floor = 0.05
[[density.gaussian]]
name = "blob"
sigma = {sigma}
orbit = {{ center = [{c}, {c}], radius = {r}, omega = 0.3 }}
[control]
law = "tvd-d1"
kappa = 1.0
dt = 0.05
duration = {duration}
vmax = 0.3
[sim]
mode = "realtime"
start_timeout_s = 120.0
[network]
exchange = "{exchange}"
region_size_m = 0.25
[launch]
sample_every_s = 0.5
"""

TICKS = os.sysconf("SC_CLK_TCK")


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def proc_sample(pid: int) -> tuple[float, float] | None:
    """(cpu seconds, rss MB) of a live process, None if gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        cpu = (int(fields[11]) + int(fields[12])) / TICKS
        rss = next(int(line.split()[1]) for line in Path(f"/proc/{pid}/status").read_text().splitlines()
                   if line.startswith("VmRSS")) / 1024
        return cpu, rss
    except (OSError, StopIteration, IndexError, ValueError):
        return None


class Sampler(threading.Thread):
    """Samples CPU and RSS of the launcher's agent children once a second while the world runs."""

    def __init__(self, launcher: Launcher):
        super().__init__(daemon=True)
        self.launcher = launcher
        self.done = threading.Event()
        self.first: dict[int, tuple[float, float]] = {}
        self.last: dict[int, tuple[float, float, float]] = {}
        self.role: dict[int, str] = {}

    def run(self) -> None:
        while not self.done.wait(1.0):
            now = time.monotonic()
            hub = getattr(self.launcher, "hub", None)
            for name, c in [*self.launcher.children.items(), *([("hub", hub)] if hub is not None else [])]:
                if not name.startswith(("agent-", "hub", "sim")) or c.proc is None:
                    continue
                s = proc_sample(c.proc.pid)
                if s is None:
                    continue
                self.role[c.proc.pid] = "agent" if name.startswith("agent-") else name.split("-")[0]
                self.first.setdefault(c.proc.pid, (now, s[0]))
                self.last[c.proc.pid] = (now, s[0], s[1])

    def figures(self, role: str = "agent") -> tuple[float, float]:
        """(mean CPU % of one core, mean RSS MB) over the processes of one role."""
        cpus, rss = [], []
        for pid, (t1, c1, r) in self.last.items():
            t0, c0 = self.first[pid]
            if t1 > t0 and self.role.get(pid) == role:
                cpus.append(100 * (c1 - c0) / (t1 - t0))
                rss.append(r)
        return (float(np.mean(cpus)) if cpus else math.nan, float(np.mean(rss)) if rss else math.nan)


def run_case(n: int, exchange: str, duration: float, workdir: Path, secure: bool = False) -> dict:
    L = math.sqrt(n / 12)
    path = workdir / f"scale_{n}_{exchange}.toml"
    path.write_text(TEMPLATE.format(L=round(L, 4), n=n, sigma=round(0.15 * L, 4), c=round(L / 2, 4), r=round(L / 4, 4),
                                    duration=duration, exchange=exchange))
    scn = load_scenario(path)
    # plain tcp by default, as in the figures of docs/runtime.md; --security secure: mutual TLS + access control
    if secure:
        opts = SessionOptions(swarm=f"bench{n}", endpoint=f"tls/127.0.0.1:{free_port()}", credentials=workdir / "creds")
    else:
        opts = SessionOptions(swarm=f"bench{n}", endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)
    cfg = settings_from(scn, path, None, False, True, None, None, False)
    from dataclasses import replace

    cfg = replace(cfg, progress=False)
    launcher = Launcher(scn, opts, cfg, threading.Event())
    sampler = Sampler(launcher)
    sampler.start()
    load_before = uptime()
    s = launcher.run()
    sampler.done.set()
    cpu, rss = sampler.figures()
    hub_cpu, sim_cpu = sampler.figures("hub")[0], sampler.figures("sim")[0]
    agents = s["agents"]
    rates = [a.get("rate_hz", 0.0) for a in agents]
    recv = [a.get("received", 0) / max(a.get("ticks", 1), 1) for a in agents]
    return {"n": n, "exchange": exchange, "secure": secure, "hub_cpu_pct": hub_cpu, "sim_cpu_pct": sim_cpu, "rate_hz_mean": float(np.mean(rates)), "rate_hz_min": float(np.min(rates)),
            "age_p50_ms": s["age_ms"]["p50"], "age_p99_ms": s["age_ms"]["p99"],
            "received_per_tick": float(np.mean(recv)), "cpu_pct_per_agent": cpu, "rss_mb_per_agent": rss,
            "centroid_error_last": s["centroid_error"][-1] if s["centroid_error"] else math.nan,
            "completed": s["completed"], "exits": len(s["events"]), "wall_s": s["wall_s"],
            "load_before": load_before, "load_after": uptime()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=[10, 25, 50])
    ap.add_argument("--exchange", nargs="*", default=["addressed", "regions", "all"],
                    choices=["addressed", "regions", "all"])
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per case (real time)")
    ap.add_argument("--json", type=Path, default=None, help="also write the rows here")
    ap.add_argument("--security", nargs="*", default=["insecure"], choices=["insecure", "secure"],
                    help="plain tcp, and/or mutual TLS + access control (each case runs once per entry)")
    ap.add_argument("--repeat", type=int, default=1, help="run the whole list this many times (interleaved)")
    args = ap.parse_args()
    print(f"zenswarm runtime_scale: python {sys.version.split()[0]}, numpy {np.__version__}, "
          f"{os.cpu_count()} cores, 20 Hz real time, {args.duration:g} s per case")
    print(f"load at start: {uptime()}")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n, exchange, security in ((n, e, s) for _ in range(args.repeat) for n in args.n
                                      for e in args.exchange for s in args.security):
            row = run_case(n, exchange, args.duration, Path(tmp), security == "secure")
            rows.append(row)
            print(f"N={n:3d} {exchange:9s} {security:8s} rate {row['rate_hz_mean']:5.1f} Hz "
                  f"(min {row['rate_hz_min']:5.1f})  age p50 {row['age_p50_ms']:6.1f} ms  p99 {row['age_p99_ms']:7.1f} ms  "
                  f"recv/tick {row['received_per_tick']:6.1f}  CPU {row['cpu_pct_per_agent']:5.1f} %  "
                  f"RSS {row['rss_mb_per_agent']:5.1f} MB  hub {row['hub_cpu_pct']:4.1f} %  sim {row['sim_cpu_pct']:4.1f} %  err {row['centroid_error_last']:.3f}  "
                  f"[{row['load_after']}]", flush=True)
    print("| N | exchange | security | rate Hz mean (min) | age p50 ms | age p99 ms | recv/tick | CPU %/agent | RSS MB/agent "
          "| hub CPU % | sim CPU % |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['exchange']} | {'secure' if r['secure'] else 'insecure'} | {r['rate_hz_mean']:.1f} ({r['rate_hz_min']:.1f}) | "
              f"{r['age_p50_ms']:.1f} | {r['age_p99_ms']:.1f} | {r['received_per_tick']:.1f} | "
              f"{r['cpu_pct_per_agent']:.1f} | {r['rss_mb_per_agent']:.0f} | {r['hub_cpu_pct']:.1f} | {r['sim_cpu_pct']:.1f} |")
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
