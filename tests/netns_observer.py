"""A watcher that runs inside a test's network namespace and prints what it hears as JSON lines.

The test process lives outside the namespaces and cannot reach their addresses, so this process
watches for it (``ip netns exec NS python tests/netns_observer.py ...``) and the test reads its
stdout. Every line carries ``w``, the wall clock (one clock: the namespaces share the machine):

    {"w": ..., "alive": "agent/3", "put": false}          a liveliness token came or went
    {"w": ..., "stats": {"id": 3, "ticks": ..., ...}}      an agent's AgentStats
    {"w": ..., "sample": {"t": ..., "err": ..., ...}}      a monitor sample (with --scenario; ``alive``: the
                                                           robots in the swarm, tokens and beats, core/presence.py)
    {"w": ..., "uav": {"id": 0, "ready": true, ...}}       a VehicleState (at most 10 a second each)

``--setpoint ID,VX,VY`` also publishes that UAV velocity setpoint at 10 Hz, as an agent would.
``--credentials DIR/<identity>`` opens a secure session (a deployment's lab), else plain tcp.
``--cmd ID`` (repeatable) also prints every command robot ID is sent: ``{"w": ..., "cmd": {"id": 5, "vx_m_s": ...}}``.
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from pathlib import Path

from zenswarm.core import keys, wire
from zenswarm.core.scenario import load_scenario
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.core.signals import wait_for_signal
from zenswarm.runtime.monitor import Monitor

_out = threading.Lock()


def emit(**row) -> None:
    with _out:
        print(json.dumps({"w": time.time(), **row}), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--endpoint", required=True)
    ap.add_argument("--swarm", default="default")
    ap.add_argument("--scenario", default=None)
    ap.add_argument("--setpoint", default=None)
    ap.add_argument("--credentials", default=None)
    ap.add_argument("--cmd", type=int, action="append", default=[])
    ap.add_argument("--lease-ms", type=int, default=10000)   # the deployment's: its monitor's silence (core/presence.py)
    args = ap.parse_args()
    stop = wait_for_signal()
    opts = (SessionOptions(swarm=args.swarm, endpoint=args.endpoint, credentials=Path(args.credentials))
            if args.credentials else SessionOptions(swarm=args.swarm, endpoint=args.endpoint, insecure=True))
    session = open_session(opts, wait_s=120)
    sw, put = args.swarm, None
    last_uav: dict[int, float] = {}

    def on_alive(sample):
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn is not None:
            emit(alive=f"{kn[0]}/{kn[1]}", put=sample.kind == zenoh.SampleKind.PUT)

    def on_stats(sample):
        m = wire.decode(sample.payload, wire.AgentStats)
        if m is not None:
            emit(stats={f: getattr(m, f) for f in ("id", "pid", "ticks", "density_version", "density_updates",
                                                   "rate_hz", "stamp", "dropped_stale")})

    def on_uav(sample):
        m = wire.decode(sample.payload, wire.VehicleState)
        if m is not None and time.monotonic() - last_uav.get(m.id, 0.0) >= 0.1:
            last_uav[m.id] = time.monotonic()
            emit(uav={f: getattr(m, f) for f in ("id", "t_s", "x_m", "y_m", "vx_m_s", "mode", "armed", "ready")})

    subs = [session.liveliness().declare_subscriber(keys.alive(sw), on_alive, history=True),
            session.declare_subscriber(keys.agent_stats(sw), on_stats),
            session.declare_subscriber(keys.uav_state(sw), on_uav)]
    for robot in args.cmd:
        def on_cmd(sample):
            m = wire.decode(sample.payload, wire.Command)
            if m is not None:
                emit(cmd={"id": m.id, "tick": m.tick, "vx_m_s": m.vx_m_s, "vy_m_s": m.vy_m_s})

        subs.append(session.declare_subscriber(keys.agent_cmd(sw, robot), on_cmd))
    monitor = None
    if args.scenario:
        scn = load_scenario(args.scenario)
        monitor = Monitor(session, sw, scn.domain_polygon(), scn.density_field(), scn.launch.sample_every_s,
                          silence_s=args.lease_ms / 1000)
        monitor.start()
    if args.setpoint:
        uav, vx, vy = args.setpoint.split(",")
        put = (int(uav), session.declare_publisher(keys.uav_setpoint(sw, int(uav))), float(vx), float(vy))
    emit(ready=True)
    seen = 0
    while not stop.wait(0.1):
        if put is not None:
            put[1].put(wire.encode(wire.VehicleSetpoint(id=put[0], vx_m_s=put[2], vy_m_s=put[3], stamp=time.time())))
        if monitor is not None:
            monitor.process()
            s = monitor.series
            for k in range(seen, len(s["t"])):
                emit(sample={"t": s["t"][k], "err": s["centroid_error"][k], "alive": s["alive"][k],
                             "v": s["density_version"][k]})
            seen = len(s["t"])
    if monitor is not None:
        monitor.stop()
    for sub in subs:
        sub.undeclare()
    session.close()


if __name__ == "__main__":
    main()
