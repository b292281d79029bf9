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

- the recorder's CPU per message and per tick, and the share of a core it would take at the
  scenario's rate (its process's own counters over the run, start and close included, divided by
  the messages it wrote and the ticks the world made): on a loaded machine the world falls short of
  the rate, the recorder's cost per tick does not.

``--no-record`` runs the same launches without the recorder (the world's rate it would have).
``--writer`` measures the file writer alone, without the swarm: a 1,000-robot run's messages (each
tick N poses, the frame and the clock), made once, written R times through ``RecordWriter`` in the
batches the recorder hands it (what arrives in ``PUMP_EVERY_S`` at 20 Hz), the
CPU per message of each pass (process time, so the machine's load changes it little) and its
median. ``--repeat R`` runs the launch cases R times and gives their medians too.

    python benchmarks/record_scale.py                         # 1,000 robots at 20 Hz, 10 s
    python benchmarks/record_scale.py --n 200 --duration 20 --repeat 3
    python benchmarks/record_scale.py --writer --n 1000 --repeat 5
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
    recorder's own. It subscribes just before the recorder starts, which is before the world does."""

    def _start_recorder(self, monitor) -> None:
        from zenswarm.core import wire
        from zenswarm.core.session import open_session

        self.observed: set[int] = set()
        self._observer = open_session(self._opts("viewer"), role="client")

        def on_frame(sample) -> None:
            f = wire.decode(sample.payload, wire.Frame)
            if f is not None:
                self.observed.add(f.tick)
        self._observer_sub = self._observer.declare_subscriber(keys.sim_frame(self.opts.swarm), on_frame)
        super()._start_recorder(monitor)


def run_case(n: int, rate: float, duration: float, workdir: Path, record: bool = True) -> dict:
    side = math.sqrt(n / 12)
    path = workdir / f"record_{n}.toml"
    path.write_text(TEMPLATE.format(
        L=round(side, 4), positions=json.dumps(np.round(positions(n, side), 5).tolist()), sigma=round(0.15 * side, 4),
        c=round(side / 2, 4), r=round(side / 4, 4), dt=1.0 / rate, duration=duration, watchdog=max(0.5, 3 / rate),
        k='"auto"', region='"auto"', sample=max(0.5, duration / 5)))
    scn = load_scenario(path)
    mcap = workdir / f"record_{n}.mcap"
    opts = SessionOptions(swarm=f"rec{n}", endpoint=f"tcp/127.0.0.1:{free_port()}", insecure=True)
    cfg = replace(settings_from(scn, path, None, False, True, mcap if record else None, None, False), progress=False)
    launcher = ObservedLauncher(scn, opts, cfg, threading.Event())
    sampler = Sampler(launcher)
    sampler.start()
    load_before = load()
    s = launcher.run()
    sampler.done.set()
    run_s = s["run_wall_s"]
    # the sampler's CPU spans its readings inside the run (runtime_scale.Sampler), not all of it
    window_s = max(run_s * sampler.window_share(max(s["ticks"] - 1, 0)), 1e-9)
    if not record:      # the same launch without the recorder: the world's rate it would have
        return {"n": n, "rate": rate, "record": False, "ticks": s["ticks"], "world_hz": (s["ticks"] - 1) / run_s,
                "sim_cpu_pct": 100 * sampler.cpu_s("sim") / window_s, "run_wall_s": run_s,
                "load_before": load_before, "load_after": load()}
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
                       and k.endswith(f"/{min(p['ids'])}-{max(p['ids'])}")) == p.get("sent") for p in s["processes"])
    robot_s = n * max((t_last or 0.0) - (t_first or 0.0), 1e-9)
    rec = s.get("record", {})
    return {"n": n, "rate": rate, "hosts": len(s["processes"]), "ticks": s["ticks"], "frames_recorded": len(frames),
            "no_tick_dropped": frames == list(range(s["ticks"])),
            "ticks_missing": sorted(set(range(s["ticks"])) - set(frames))[:20],
            "ticks_missing_at_a_second_subscriber": sorted(set(range(s["ticks"])) - launcher.observed)[:20], "host_batches_all_recorded": hosts_ok,
            "world_hz": (s["ticks"] - 1) / run_s if run_s > 0 else math.nan,
            "messages": rec.get("messages"), "messages_per_s": (rec.get("messages") or 0) / max(run_s, 1e-9),
            "bytes": os.path.getsize(mcap), "bytes_per_robot_s": os.path.getsize(mcap) / robot_s,
            "recorder_cpu_pct": 100 * sampler.cpu_s("record") / window_s,
            "recorder_process_cpu_s": rec.get("cpu_s"), "recorder_max_lag_s": rec.get("max_lag_s"),
            **recorder_cost(rec.get("cpu_s"), rec.get("messages"), s["ticks"], rate),
            "skipped": rec.get("skipped"), "sim_cpu_pct": 100 * sampler.cpu_s("sim") / window_s,
            "run_wall_s": run_s, "completed": s["completed"], "load_before": load_before, "load_after": load()}


def recorder_cost(cpu_s: float | None, messages: int | None, ticks: int, rate: float) -> dict:
    """The recorder's CPU per message and per tick, and the cores that makes at ``rate`` ticks a second.

    >>> recorder_cost(2.0, 100_000, 200, 20.0)
    {'recorder_cpu_us_per_message': 20.0, 'recorder_cpu_ms_per_tick': 10.0, 'recorder_cores_at_rate': 0.2}
    """
    if not cpu_s or not messages or not ticks:
        return {"recorder_cpu_us_per_message": None, "recorder_cpu_ms_per_tick": None, "recorder_cores_at_rate": None}
    return {"recorder_cpu_us_per_message": round(1e6 * cpu_s / messages, 2),
            "recorder_cpu_ms_per_tick": round(1e3 * cpu_s / ticks, 3),
            "recorder_cores_at_rate": round(cpu_s / ticks * rate, 3)}


def run_messages(n: int, ticks: int) -> list[tuple[str, bytes]]:
    """What a coverage run of n robots puts on the bus that dominates a recording: each tick every
    robot's pose, the frame and the clock (hosts' batches and commands are a few per host)."""
    from zenswarm.core import wire

    rng = np.random.default_rng(1)
    out = []
    for tick in range(ticks):
        xy = rng.uniform(0, 10, (n, 3))
        t = tick * 0.05
        out += [(keys.sim_pose("bench", i), wire.encode(wire.Pose(tick=tick, t_s=t, id=i, x_m=float(x), y_m=float(y),
                                                                  theta_rad=float(a), stamp=1.8e9 + t)))
                for i, (x, y, a) in enumerate(xy)]
        out.append((keys.sim_frame("bench"), wire.encode(wire.Frame(
            tick=tick, t_s=t, ids=list(range(n)), x_m=xy[:, 0].tolist(), y_m=xy[:, 1].tolist(),
            theta_rad=xy[:, 2].tolist(), stamp=1.8e9 + t))))
        out.append((keys.sim_clock("bench"), wire.encode(wire.Clock(tick=tick, t_s=t, dt_s=0.05, mode="realtime",
                                                                    stamp=1.8e9 + t))))
    return out


def writer_case(n: int, ticks: int, workdir: Path) -> dict:
    """One pass of the writer over ``ticks`` ticks of n robots: CPU per message, bytes per robot-second."""
    from zenswarm.runtime import recorder
    from zenswarm.runtime.recorder import RecordWriter

    msgs = run_messages(n, ticks)
    path = workdir / f"writer_{n}.mcap"
    warm = RecordWriter(workdir / "warm.mcap")       # rosbags builds its type store and serialisers once
    for key, payload in msgs[:n + 2]:
        warm.write(key, payload, 1)
    warm.close()
    rows = [(key, payload, 1_800_000_000_000_000_000 + k * 50_000_000 // (n + 2), None)
            for k, (key, payload) in enumerate(msgs)]
    step = max(1, round((n + 2) * 20 * recorder.PUMP_EVERY_S))      # what the recorder takes per look at 20 Hz
    c0 = time.process_time()
    w = RecordWriter(path, {"swarm": "bench"})
    for k in range(0, len(rows), step):
        w.write_many(rows[k:k + step])
    w.close()
    cpu = time.process_time() - c0
    return {"n": n, "ticks": ticks, "messages": len(msgs), "cpu_us_per_message": round(1e6 * cpu / len(msgs), 2),
            "cores_at_20hz": round(cpu / ticks * 20, 3), "bytes_per_robot_s": round(path.stat().st_size / (n * ticks * 0.05)),
            "load": os.getloadavg()}


def conditions() -> str:
    from importlib.metadata import version

    from zenswarm.runtime import recorder

    return (f"zenswarm record_scale: python {sys.version.split()[0]}, mcap {version('mcap')}, rosbags "
            f"{version('rosbags')}, zenoh {version('eclipse-zenoh')}, {os.cpu_count()} cores, nice "
            f"{os.nice(0)}, lz4 chunks of {recorder.CHUNK_BYTES >> 20} MiB, flush every {recorder.FLUSH_EVERY_S:g} s; "
            f"load %.1f %.1f %.1f" % os.getloadavg())


def _spread(rows: list[dict], key: str) -> str:
    vals = [r[key] for r in rows if r.get(key) is not None]
    if not vals:
        return f"{key}: -"
    return f"{key}: median {np.median(vals):.3g} (min {min(vals):.3g}, max {max(vals):.3g}, {len(vals)} runs)"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[1000])
    ap.add_argument("--rate", type=float, default=20.0)
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per case")
    ap.add_argument("--repeat", type=int, default=1, help="run every case this many times; medians at the end")
    ap.add_argument("--no-record", action="store_true", help="the same launches without the recorder (the world's rate)")
    ap.add_argument("--writer", action="store_true", help="the file writer alone, on a synthetic run (no swarm)")
    ap.add_argument("--writer-ticks", type=int, default=40, help="--writer: ticks per pass")
    args = ap.parse_args()
    print(conditions(), flush=True)
    with tempfile.TemporaryDirectory(prefix="zenswarm-record-") as tmp:
        for n in args.n:
            rows = []
            for _ in range(args.repeat):
                t0 = time.monotonic()
                row = (writer_case(n, args.writer_ticks, Path(tmp)) if args.writer
                       else run_case(n, args.rate, args.duration, Path(tmp), not args.no_record))
                rows.append(row | {"wall_s": round(time.monotonic() - t0, 1)})
                print(json.dumps(rows[-1]), flush=True)
            keys_ = (("cpu_us_per_message", "cores_at_20hz", "bytes_per_robot_s") if args.writer else
                     ("world_hz", "sim_cpu_pct") if args.no_record else
                     ("world_hz", "recorder_cpu_us_per_message", "recorder_cores_at_rate", "recorder_cpu_pct",
                      "bytes_per_robot_s", "recorder_max_lag_s"))
            print(f"N={n}{' writer only' if args.writer else ''}: " + "; ".join(_spread(rows, k) for k in keys_)
                  + ("" if args.writer or args.no_record else f"; every tick recorded in {sum(r['no_tick_dropped'] for r in rows)} of {len(rows)} runs")
                  + "  [load %.1f %.1f %.1f]" % os.getloadavg(), flush=True)


if __name__ == "__main__":
    main()
