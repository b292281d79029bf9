"""CPU cost of receiving with zenoh-python: one router and M client processes on loopback.

Each client publishes a 120-byte payload at 20 Hz on ``bench/<i>/state`` and subscribes to
``bench/*/state`` (remote origin only), so every client receives (M - 1) x 20 messages a second; the
variants differ only in how a client receives (or, for ``one-thread`` and ``no-shm``, in its Zenoh
runtime or configuration). After a warm-up, the driver reads, over a steady window: each process's
on-CPU time (``/proc/<pid>/task/*/schedstat``), its threads, its context switches, and the messages
sent and received (which the clients write into a shared mmap once per tick). Reported per variant
and M: CPU microseconds per received message (total, and marginal over ``publish-only``, the idle
baseline), CPU % of one core per client, router CPU %, threads, context switches per message, and
the messages lost.

    python benchmarks/zenoh_receive.py                     # quick: M = 20 and 50, five variants
    python benchmarks/zenoh_receive.py --m 20 50 --variants callback direct fifo publish-only --rounds 2

Finding (zenoh 1.10.2, 2 cores): a Python callback per message costs thread wake-ups, not decoding:
2-4 context switches and 30-60 us a message. Traffic that arrives in bursts coalesces them: ticks on a
shared grid (``aligned``, ``aligned-ring``) cost 3-5x less per message for the same messages; draining
a channel once per tick pays off only then (unaligned, it saves context switches but little CPU).
Figures taken on a shared machine (see the ``uptime`` lines and the others' load column) are upper bounds.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import mmap
import os
import signal
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

from zenswarm.core.session import free_port

HZ = 20.0
PERIOD = 1.0 / HZ
PAYLOAD = b"x" * 120
CHANNEL_CAPACITY = 4096  # >> one tick of traffic (49 messages at M = 50): drained, ring never drops, fifo never blocks
# every runtime (rx, tx, acceptor, network) handed over to a single app worker thread
RT_ONE = ("(rx: (handover: app), tx: (handover: app), acc: (handover: app), net: (handover: app), "
          "app: (worker_threads: 1))")


@dataclass(frozen=True)
class Variant:
    receive: str  # "callback" | "direct" | "ring" | "fifo" | "none" (publish only)
    shm: bool = True
    runtime: str | None = None  # ZENOH_RUNTIME for the clients
    aligned: bool = False  # ticks on a wall-clock 50 ms grid shared by all clients


VARIANTS = {
    "callback": Variant("callback"),  # plain function: zenoh-python runs it on its own (indirect) thread
    "direct": Variant("direct"),  # Callback(indirect=False): runs on zenoh's rx thread
    "ring": Variant("ring"),  # RingChannel, drained with try_recv once per tick
    "fifo": Variant("fifo"),  # FifoChannel, drained with try_recv once per tick
    "one-thread": Variant("callback", runtime=RT_ONE),
    "no-shm": Variant("callback", shm=False),
    "publish-only": Variant("none"),
    "aligned": Variant("callback", aligned=True),
    "aligned-ring": Variant("ring", aligned=True),
}
BASELINE = "publish-only"
QUICK = ["publish-only", "callback", "ring", "aligned", "aligned-ring"]
SLOT = struct.Struct("qq")  # per client in the shared mmap: messages published, messages received


# ---------------------------------------------------------------- child processes (router, clients)

def die_with_parent() -> None:
    """Backstop for a driver killed with SIGKILL (its finally never runs): the kernel kills us too."""
    pr_set_pdeathsig = 1
    ctypes.CDLL(None).prctl(pr_set_pdeathsig, signal.SIGKILL)


def zenoh_config(mode: str, port: int, shm: bool = True):
    import zenoh

    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    endpoints = "listen/endpoints" if mode == "router" else "connect/endpoints"
    conf.insert_json5(endpoints, json.dumps([f"tcp/127.0.0.1:{port}"]))
    if not shm:
        conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def router_main(port: int) -> None:
    import zenoh

    die_with_parent()
    session = zenoh.open(zenoh_config("router", port))  # noqa: F841  (kept open until killed)
    print("ready", flush=True)
    while True:
        time.sleep(3600)


def open_client(port: int, shm: bool):
    import zenoh

    for _ in range(200):  # the router listens before clients start, but under load accept can lag
        try:
            return zenoh.open(zenoh_config("client", port, shm))
        except zenoh.ZError:
            time.sleep(0.1)
    raise RuntimeError(f"no router on port {port}")


def subscribe(session, receive: str, received: list[int]):
    """Declares the variant's subscriber; returns (subscriber, channel to drain per tick or None)."""
    import zenoh

    if receive == "none":
        return None, None

    def on_sample(sample, counter=received):
        counter[0] += 1

    handlers = {"callback": lambda: on_sample,
                "direct": lambda: zenoh.handlers.Callback(on_sample, indirect=False),
                "ring": lambda: zenoh.handlers.RingChannel(CHANNEL_CAPACITY),
                "fifo": lambda: zenoh.handlers.FifoChannel(CHANNEL_CAPACITY)}
    sub = session.declare_subscriber("bench/*/state", handlers[receive](),
                                     allowed_origin=zenoh.Locality.REMOTE)
    return sub, (sub.handler if receive in ("ring", "fifo") else None)


def drain(channel) -> int:
    n = 0
    while channel.try_recv() is not None:
        n += 1
    return n


def next_grid_time(now: float) -> float:
    return (math.floor(now / PERIOD) + 1) * PERIOD


def client_main(index: int, m: int, port: int, variant_name: str, counts_path: str) -> None:
    die_with_parent()
    variant = VARIANTS[variant_name]
    with open(counts_path, "r+b") as f:
        counts = mmap.mmap(f.fileno(), SLOT.size * m)
    session = open_client(port, variant.shm)
    pub = session.declare_publisher(f"bench/{index}/state")
    received = [0]
    _sub, channel = subscribe(session, variant.receive, received)
    print("ready", flush=True)
    published = 0
    deadline = next_grid_time(time.time()) if variant.aligned else time.time()
    while True:
        pub.put(PAYLOAD)
        published += 1
        if channel is not None:
            received[0] += drain(channel)
        SLOT.pack_into(counts, SLOT.size * index, published, received[0])
        deadline += PERIOD
        delay = deadline - time.time()
        if delay > 0:
            time.sleep(delay)
        else:  # overran the tick: restart from now (aligned: from the grid's next point, to stay aligned)
            deadline = next_grid_time(time.time()) if variant.aligned else time.time()


# ---------------------------------------------------------------- driver

def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def task_stats(pid: int) -> tuple[float, int, int]:
    """(on-CPU seconds, context switches, threads) summed over the live tasks of a process."""
    cpu_ns = ctx = 0
    tids = os.listdir(f"/proc/{pid}/task")
    for tid in tids:
        base = f"/proc/{pid}/task/{tid}"
        try:
            cpu_ns += int(Path(f"{base}/schedstat").read_text().split()[0])  # ns, finer than utime's ticks
            for line in Path(f"{base}/status").read_text().splitlines():
                if line.startswith(("voluntary_ctxt_switches", "nonvoluntary_ctxt_switches")):
                    ctx += int(line.split()[1])
        except (FileNotFoundError, ProcessLookupError):  # a thread that ended between listdir and read
            pass
    return cpu_ns / 1e9, ctx, len(tids)


def machine_jiffies() -> tuple[int, int]:
    """(total, idle + iowait) over all cores, from /proc/stat."""
    values = [int(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
    return sum(values[:8]), values[3] + values[4]


def snapshot(router_pid: int, client_pids: list[int], counts: mmap.mmap) -> dict:
    clients = [task_stats(pid) for pid in client_pids]
    slots = [SLOT.unpack_from(counts, SLOT.size * i) for i in range(len(client_pids))]
    return {"t": time.monotonic(), "cpu": sum(c[0] for c in clients), "ctx": sum(c[1] for c in clients),
            "threads": [c[2] for c in clients], "router_cpu": task_stats(router_pid)[0],
            "published": sum(s[0] for s in slots), "received": sum(s[1] for s in slots),
            "machine": machine_jiffies()}


def figures(name: str, m: int, a: dict, b: dict) -> dict:
    dt = b["t"] - a["t"]
    cpu, ctx, recv = b["cpu"] - a["cpu"], b["ctx"] - a["ctx"], b["received"] - a["received"]
    # each message published reaches the M - 1 other clients; counts are written once per tick, so
    # a window's count is off by up to one tick at each end (about 1 % at a 5 s window)
    expected = (m - 1) * (b["published"] - a["published"]) if VARIANTS[name].receive != "none" else 0
    total, idle = (y - x for x, y in zip(a["machine"], b["machine"]))
    return {"variant": name, "m": m, "window_s": dt,
            "cpu_pct_per_client": 100 * cpu / dt / m,
            "router_cpu_pct": 100 * (b["router_cpu"] - a["router_cpu"]) / dt,
            "recv_per_s_per_client": recv / dt / m,
            "us_per_msg": 1e6 * cpu / recv if recv else None,
            "ctx_per_msg": ctx / recv if recv else None,
            "ctx_per_s_per_client": ctx / dt / m,
            "threads": sorted(set(b["threads"])),
            "lost_pct": 100 * (1 - recv / expected) if expected else None,
            # the machine's busy share minus the benchmark's own: other users of the cores during the window
            # (clamped: /proc/stat's jiffies and schedstat's ns disagree by a couple of %)
            "others_load_pct": max(0.0, 100 * (1 - idle / max(total, 1))
                                   - 100 * (cpu + b["router_cpu"] - a["router_cpu"]) / dt / os.cpu_count())}


def spawn(args: list, env: dict, stderr) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, os.path.abspath(__file__), *map(str, args)],
                            stdout=subprocess.PIPE, stderr=stderr, env=env, text=True)


def wait_ready(proc: subprocess.Popen, what: str, stderr_path: Path) -> None:
    if proc.stdout.readline().strip() != "ready":
        tail = stderr_path.read_text().strip().splitlines()[-5:]
        raise RuntimeError(f"{what} failed to start: " + " | ".join(tail))


def kill_all(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.kill()  # no-op for a process already reaped
    for p in procs:
        p.wait()
        p.stdout.close()


def run_one(name: str, m: int, warm: float, window: float, workdir: Path) -> dict:
    """One router + M clients of one variant on a fresh port; all killed before returning."""
    port = free_port()
    counts_path = workdir / f"counts_{port}"
    counts_path.write_bytes(bytes(SLOT.size * m))
    stderr_path = workdir / f"stderr_{name}_{m}_{port}.log"
    router_env = {k: v for k, v in os.environ.items() if k != "ZENOH_RUNTIME"}
    client_env = dict(router_env, **({"ZENOH_RUNTIME": VARIANTS[name].runtime} if VARIANTS[name].runtime else {}))
    procs: list[subprocess.Popen] = []
    with open(stderr_path, "w") as stderr, open(counts_path, "rb") as f, \
            mmap.mmap(f.fileno(), SLOT.size * m, prot=mmap.PROT_READ) as counts:
        try:
            procs.append(spawn(["_router", port], router_env, stderr))
            wait_ready(procs[0], "router", stderr_path)
            for i in range(m):
                procs.append(spawn(["_client", i, m, port, name, counts_path], client_env, stderr))
            for p in procs[1:]:
                wait_ready(p, f"{name} client", stderr_path)
            time.sleep(warm)
            pids = [p.pid for p in procs[1:]]
            before = snapshot(procs[0].pid, pids, counts)
            time.sleep(window)
            return figures(name, m, before, snapshot(procs[0].pid, pids, counts))
        finally:
            kill_all(procs)


def summarize(rows: list[dict], variants: list[str]) -> list[dict]:
    """Means over rounds per (M, variant); the marginal cost subtracts publish-only's CPU at the same M
    (default runtime and configuration, so for one-thread and no-shm it includes their idle difference)."""
    def mean(rs, key):
        values = [r[key] for r in rs if r.get(key) is not None]
        return statistics.mean(values) if values else None

    groups: dict[tuple[int, str], list[dict]] = {}
    for r in rows:
        groups.setdefault((r["m"], r["variant"]), []).append(r)
    out = []
    for (m, name), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], variants.index(kv[0][1]))):
        s = {k: mean(rs, k) for k in ("us_per_msg", "cpu_pct_per_client", "router_cpu_pct", "ctx_per_msg",
                                      "recv_per_s_per_client", "lost_pct", "others_load_pct")}
        base = groups.get((m, BASELINE))
        s["marginal_us_per_msg"] = (  # 1 % of a core = 1e4 us/s
            (s["cpu_pct_per_client"] - mean(base, "cpu_pct_per_client")) * 1e4 / s["recv_per_s_per_client"]
            if base and name != BASELINE and s["recv_per_s_per_client"] else None)
        threads = sorted({t for r in rs for t in r["threads"]})
        s.update(variant=name, m=m, runs=len(rs),
                 threads=str(threads[0]) if len(threads) == 1 else f"{threads[0]}-{threads[-1]}")
        out.append(s)
    return out


def fmt(x, spec: str) -> str:
    if x is None:
        return "-"
    text = format(x, spec)
    return text.lstrip("-") if float(text) == 0 else text  # no "-0.0" for a count off by one tick


def print_table(summary: list[dict]) -> None:
    print("| variant | M | us/msg total | us/msg marginal | CPU %/client | router CPU % | threads "
          "| ctx sw/msg | lost % | others' load % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for s in summary:
        print(f"| {s['variant']} | {s['m']} | {fmt(s['us_per_msg'], '.1f')} | {fmt(s['marginal_us_per_msg'], '.1f')} "
              f"| {s['cpu_pct_per_client']:.2f} | {s['router_cpu_pct']:.1f} | {s['threads']} "
              f"| {fmt(s['ctx_per_msg'], '.2f')} | {fmt(s['lost_pct'], '.1f')} | {s['others_load_pct']:.0f} |")


def zenoh_version() -> str:
    try:
        return metadata.version("eclipse-zenoh")  # zenoh has no __version__
    except metadata.PackageNotFoundError:
        return "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--m", type=int, nargs="+", default=[20, 50], help="client processes")
    ap.add_argument("--variants", nargs="+", default=QUICK, choices=list(VARIANTS))
    ap.add_argument("--rounds", type=int, default=1, help="the second round runs the variants in reverse")
    ap.add_argument("--warm", type=float, default=2.0, help="seconds after every client is ready")
    ap.add_argument("--window", type=float, default=5.0, help="seconds measured")
    ap.add_argument("--json", type=Path, default=None, help="also write the per-run rows here")
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # run the finally blocks that kill children
    print(f"zenswarm zenoh_receive: python {sys.version.split()[0]}, eclipse-zenoh {zenoh_version()}, "
          f"{os.cpu_count()} cores, 120-byte payload at {HZ:g} Hz, warm-up {args.warm:g} s, "
          f"window {args.window:g} s, {args.rounds} round(s)")
    print(f"load at start: {uptime()}", flush=True)
    rows, interrupted = [], False
    with tempfile.TemporaryDirectory(prefix="zenoh_receive_") as tmp:
        try:
            for rnd in range(args.rounds):
                order = args.variants if rnd % 2 == 0 else args.variants[::-1]  # interleaved, drift averages out
                for m in args.m:
                    for name in order:
                        row = dict(run_one(name, m, args.warm, args.window, Path(tmp)), round=rnd)
                        rows.append(row)
                        print(f"  round {rnd} M={m:3d} {name:12s} us/msg {fmt(row['us_per_msg'], '6.1f')}  "
                              f"CPU {row['cpu_pct_per_client']:5.2f} %/client  router {row['router_cpu_pct']:5.1f} %"
                              f"  others' load {row['others_load_pct']:3.0f} %", flush=True)
        except KeyboardInterrupt:
            interrupted = True
            print("interrupted: the table below covers the runs completed so far")
    print(f"load at end: {uptime()}")
    print_table(summarize(rows, args.variants))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    if interrupted:
        sys.exit(130)


if __name__ == "__main__":
    if sys.argv[1:2] == ["_router"]:
        router_main(int(sys.argv[2]))
    elif sys.argv[1:2] == ["_client"]:
        index, m, port, variant, counts_path = sys.argv[2:7]
        client_main(int(index), int(m), int(port), variant, counts_path)
    else:
        main()
