"""Recording a large swarm to MCAP: does the recorder keep every tick, what does it cost?

Runs the real launcher (hub, simworld, hosts of agents: ``runtime_scale.py``'s scenario, N robots
along a Hilbert curve, ``agents_per_process = "auto"``) with ``--record RUN.mcap`` in real time,
then reads the file back. Reports, per case:

- ticks: the summary's (simworld's frames) and the frames in the recording, and whether the
  recorded ones are exactly 0 .. ticks-1 (no tick dropped), the missing ones beside those a
  second frame subscriber on the same hub missed; each host's batches recorded against the
  batches it says it sent;
- the world's achieved rate (ticks over the run's wall time; under load it falls short of the
  scenario's rate, and the recording is then of that rate);
- bytes per robot-second (file size over N x the recorded sim seconds) and messages per second;
- the recorder's CPU (% of one core over the run, from /proc, and its own process time including
  start and close), its worst lag (router's timestamp to the file);
- the machine's load average before and after (the machine is shared: figures are upper bounds).

    python benchmarks/record_scale.py                         # 1,000 robots at 20 Hz, 10 s
    python benchmarks/record_scale.py --n 200 --duration 20
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from runtime_scale import TEMPLATE, MonitoredLauncher, Sampler, load, positions  # noqa: E402

from zenswarm.core import keys  # noqa: E402
from zenswarm.core.scenario import load_scenario  # noqa: E402
from zenswarm.core.session import SessionOptions, free_port  # noqa: E402
from zenswarm.runtime import records  # noqa: E402
from zenswarm.runtime.launch_children import settings_from  # noqa: E402


class ObservedLauncher(MonitoredLauncher):
    """The launcher with a second frame subscriber on the hub, started before the world: the ticks it
    hears tell a loss upstream (simworld's link to the hub: every subscriber misses it) from the
    recorder's own."""

    def _ensure_kernels(self) -> None:
        from zenswarm.core import wire
        from zenswarm.core.session import open_session

        self.observed: set[int] = set()
        self._observer = open_session(self._opts("viewer"), role="client")

        def on_frame(sample) -> None:
            f = wire.decode(sample.payload, wire.Frame)
            if f is not None:
                self.observed.add(f.tick)
        self._observer_sub = self._observer.declare_subscriber(keys.sim_frame(self.opts.swarm), on_frame)
        super()._ensure_kernels()


def run_case(n: int, rate: float, duration: float, workdir: Path) -> dict:
    side = math.sqrt(n / 12)
    path = workdir / f"record_{n}.toml"
    path.write_text(TEMPLATE.format(
        L=round(side, 4), positions=json.dumps(np.round(positions(n, side), 5).tolist()), sigma=round(0.15 * side, 4),
        c=round(side / 2, 4), r=round(side / 4, 4), dt=1.0 / rate, duration=duration, watchdog=max(0.5, 3 / rate),
        k='"auto"', region='"auto"', sample=max(0.5, duration / 5)))
    scn = load_scenario(path)
    mcap = workdir / f"record_{n}.mcap"
    opts = SessionOptions(swarm=f"rec{n}", endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)
    cfg = replace(settings_from(scn, path, None, False, True, mcap, None, False), progress=False)
    launcher = ObservedLauncher(scn, opts, cfg, threading.Event())
    sampler = Sampler(launcher)
    sampler.start()
    load_before = load()
    s = launcher.run()
    sampler.done.set()
    launcher._observer.close()
    sw = opts.swarm
    frames, by_key, t_first, t_last = [], Counter(), None, None
    for x in records.read_samples(mcap):
        by_key[x.key] += 1
        if x.key == keys.sim_frame(sw):
            f = x.message()
            frames.append(f.tick)
            t_first = f.t_s if t_first is None else t_first
            t_last = f.t_s
    hosts_ok = all(sum(c for k, c in by_key.items() if k.startswith(f"zenswarm/{sw}/batch/")
                       and k.endswith(f"/{min(p['ids'])}-{max(p['ids'])}")) == p["sent"] for p in s["processes"])
    run_s = s["run_wall_s"]
    robot_s = n * max((t_last or 0.0) - (t_first or 0.0), 1e-9)
    rec = s.get("record", {})
    return {"n": n, "rate": rate, "hosts": len(s["processes"]), "ticks": s["ticks"], "frames_recorded": len(frames),
            "no_tick_dropped": frames == list(range(s["ticks"])),
            "ticks_missing": sorted(set(range(s["ticks"])) - set(frames))[:20],
            "ticks_missing_at_a_second_subscriber": sorted(set(range(s["ticks"])) - launcher.observed)[:20], "host_batches_all_recorded": hosts_ok,
            "world_hz": (s["ticks"] - 1) / run_s if run_s > 0 else math.nan,
            "messages": rec.get("messages"), "messages_per_s": (rec.get("messages") or 0) / max(run_s, 1e-9),
            "bytes": os.path.getsize(mcap), "bytes_per_robot_s": os.path.getsize(mcap) / robot_s,
            "recorder_cpu_pct": 100 * sampler.cpu_s("record") / max(run_s, 1e-9),
            "recorder_process_cpu_s": rec.get("cpu_s"), "recorder_max_lag_s": rec.get("max_lag_s"),
            "skipped": rec.get("skipped"), "sim_cpu_pct": 100 * sampler.cpu_s("sim") / max(run_s, 1e-9),
            "run_wall_s": run_s, "completed": s["completed"], "load_before": load_before, "load_after": load()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000])
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per case")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="zenswarm-record-") as tmp:
        for n in args.n:
            t0 = time.monotonic()
            row = run_case(n, args.rate, args.duration, Path(tmp))
            print(json.dumps(row | {"wall_s": round(time.monotonic() - t0, 1)}), flush=True)


if __name__ == "__main__":
    main()
