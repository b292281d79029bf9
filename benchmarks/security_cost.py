"""What secure by default costs: ping-pong through the hub with plain tcp, mutual TLS, and mutual TLS
plus the generated access control for a small swarm and for 1,000 robots.

Three processes per case on loopback, opened with ``core/session.py`` exactly as zenswarm opens
them: the hub (router), robot 0's agent and robot 1's agent (their own identities). Robot 0 puts a
100-byte payload on ``batch/0_0/0-0`` (its exchange batch key), robot 1 answers on
``batch/0_0/1-1``; after a warm-up, ``--round-trips`` round trips are timed one at a time
(perf_counter in robot 0). Cases, interleaved ``--rounds`` times so that a change of machine load
hits them all:

- ``tcp``: ``--insecure``, no access control;
- ``tls``: mutual TLS, the access control switched off (``access_control/enabled: false``);
- ``tls+acl-12``: mutual TLS and the access control of a 12-robot swarm (what ``zenswarm launch
  scenarios/coverage.toml`` runs);
- ``tls+acl-1000``: the same for 1,000 robots (1,006 identities, each robot's rules).

    python benchmarks/security_cost.py                   # 2 rounds x 4 cases x 2,000 round trips
    python benchmarks/security_cost.py --round-trips 5000 --rounds 3

Prints one line per case and round: round-trip p50 / p90 / p99 in microseconds, the ACL's size
(rules, subjects), the hub's start time, and the load average.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from zenswarm.core import keys
from zenswarm.core.session import SessionOptions, free_port, open_session

SWARM = "bench"
PAYLOAD = b"p" * 100
CASES = ("tcp", "tls", "tls+acl-12", "tls+acl-1000")


def _opts(case: str, endpoint: str, folder: Path | None, identity: str) -> SessionOptions:
    if case == "tcp":
        return SessionOptions(SWARM, endpoint, insecure=True)
    off = ("access_control/enabled:false",) if case == "tls" else ()
    return SessionOptions(SWARM, endpoint, credentials=folder / identity, zenoh_cfg=off)


def _child(role: str, case: str, endpoint: str, folder: str, trips: int) -> None:
    """One process of a case: 'hub', 'pong' (robot 1) or 'ping' (robot 0)."""
    import threading

    folder_p = Path(folder) if folder != "-" else None
    if role == "hub":
        import signal

        t0 = time.perf_counter()
        s = open_session(_opts(case, endpoint, folder_p, "hub"), role="hub")
        print(json.dumps({"hub_start_s": time.perf_counter() - t0}), flush=True)
        signal.sigwait({signal.SIGTERM, signal.SIGINT})
        s.close()
        return
    me, other = (0, 1) if role == "ping" else (1, 0)
    s = open_session(_opts(case, endpoint, folder_p, f"agent-{me}"))
    pub = s.declare_publisher(keys.batch(SWARM, (0, 0), me, me))
    got = threading.Event()
    if role == "pong":
        s.declare_subscriber(keys.batch(SWARM, (0, 0), other, other), lambda sample: pub.put(PAYLOAD))
        print("ready", flush=True)
        sys.stdin.read()   # until the driver closes stdin
        s.close()
        return
    s.declare_subscriber(keys.batch(SWARM, (0, 0), other, other), lambda sample: got.set())
    deadline = time.monotonic() + 30
    while not got.is_set():  # routes take a moment to settle after the subscribers are declared
        pub.put(PAYLOAD)
        got.wait(0.05)
        if time.monotonic() > deadline:
            raise SystemExit("ping: no pong within 30 s (is the access control refusing the keys?)")
    rtts = []
    for i in range(200 + trips):
        got.clear()
        t0 = time.perf_counter()
        pub.put(PAYLOAD)
        if not got.wait(2.0):
            continue
        if i >= 200:
            rtts.append((time.perf_counter() - t0) * 1e6)
    s.close()
    print(json.dumps({"rtt_us": rtts}), flush=True)


def _spawn(*args: str, stdin=None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, __file__, "--child", *args], stdout=subprocess.PIPE,
                            stdin=stdin, text=True)


def run_case(case: str, folders: dict[str, Path], trips: int) -> dict:
    endpoint = f"{'tcp' if case == 'tcp' else 'tls'}/127.0.0.1:{free_port()}"
    folder = str(folders.get(case, "-"))
    hub = _spawn("hub", case, endpoint, folder, str(trips))
    pong = ping = None
    try:
        hub_start = json.loads(hub.stdout.readline())["hub_start_s"]
        pong = _spawn("pong", case, endpoint, folder, str(trips), stdin=subprocess.PIPE)
        assert pong.stdout.readline().strip() == "ready"
        ping = _spawn("ping", case, endpoint, folder, str(trips))
        rtts = sorted(json.loads(ping.stdout.readline())["rtt_us"])
    finally:
        for p in (ping, pong, hub):
            if p is not None and p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()
    q = statistics.quantiles(rtts, n=100)
    return {"case": case, "n": len(rtts), "p50_us": statistics.median(rtts), "p90_us": q[89], "p99_us": q[98],
            "hub_start_s": hub_start, "load": os.getloadavg()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--round-trips", type=int, default=2000)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--child", nargs=5, metavar=("ROLE", "CASE", "ENDPOINT", "FOLDER", "TRIPS"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        role, case, endpoint, folder, trips = args.child
        _child(role, case, endpoint, folder, int(trips))
        return
    from zenswarm.core.acl import acl_config
    from zenswarm.core.identity import swarm_identities
    from zenswarm.runtime.credentials import ensure_swarm_credentials

    with tempfile.TemporaryDirectory() as tmp:
        folders = {}
        for case, n in (("tls", 2), ("tls+acl-12", 12), ("tls+acl-1000", 1000)):
            t0 = time.perf_counter()
            folders[case], _ = ensure_swarm_credentials(SWARM, [[i] for i in range(n)], Path(tmp) / case)
            acl = acl_config(SWARM, swarm_identities([[i] for i in range(n)]))
            print(f"{case}: {n + 6} identities issued in {time.perf_counter() - t0:.1f} s; ACL "
                  f"{len(acl['rules'])} rules, {len(acl['subjects'])} subjects, "
                  f"{len(json.dumps(acl)) / 1e3:.0f} kB", flush=True)
        for r in range(args.rounds):
            for case in CASES:
                res = run_case(case, folders, args.round_trips)
                print(f"round {r + 1} {case:13s} n {res['n']:5d}  round trip p50 {res['p50_us']:6.0f} us  "
                      f"p90 {res['p90_us']:6.0f}  p99 {res['p99_us']:6.0f}  hub start {res['hub_start_s']:.2f} s  "
                      f"load {' '.join(f'{x:.1f}' for x in res['load'])}", flush=True)


if __name__ == "__main__":
    main()
