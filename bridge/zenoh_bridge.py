"""The bridge process: MAVLink links (bridge/runner.py) on one side, the wire language on the other.

    zenswarm bridge scenarios/pursuit_wind.toml            # a client of the hub on tcp/127.0.0.1:7447
    zenswarm bridge scenarios/pursuit_wind.toml --hub      # or be the hub itself

Publishes each vehicle's telemetry as ``wire.VehicleState`` on ``keys.uav_state``, takes agents'
``wire.VehicleSetpoint`` from ``keys.uav_setpoint``, and holds a liveliness token
``keys.alive(swarm, "uav", id)`` while the vehicle's heartbeat is heard (dropped after 3 s of silence,
declared again on recovery). On SIGINT/SIGTERM it prints one JSON summary line: per-vehicle
MAVLink counters and setpoint-to-motion latency percentiles.
"""

from __future__ import annotations

import json
import logging
import math
import threading
import time

import numpy as np

from zenswarm.bridge.link import LinkSettings
from zenswarm.bridge.runner import BridgeRunner
from zenswarm.core import keys, running_scenario, wire
from zenswarm.core.health import HealthBeat
from zenswarm.core.mavlink_udp import HOST
from zenswarm.core.session import SessionOptions, open_session
from zenswarm.core.signals import wait_for_signal
from zenswarm.simworld.endpoint import ports_of

log = logging.getLogger(__name__)


def percentiles(values, qs=(50, 90, 99)) -> dict:
    if not len(values):
        return {f"p{q}": None for q in qs} | {"n": 0}
    arr = np.asarray(values) * 1000.0
    return {f"p{q}_ms": round(float(np.percentile(arr, q)), 1) for q in qs} | {"n": int(len(arr))}


def main(scenario, session_opts: SessionOptions = SessionOptions(), role: str = "client",
         stop: threading.Event | None = None, scenario_file=None, ids=None, mavlink_host: str = HOST) -> dict:
    """Bridge the vehicles ``ids`` (default: every UAV of the scenario; a companion computer's
    share of them, whose MAVLink links arrive at ``mavlink_host``)."""
    n = len(scenario.initial_positions())
    ids = list(range(n)) if ids is None else list(ids)
    u = scenario.uav
    ports = ports_of(scenario)
    settings = LinkSettings(takeoff_alt_m=u.takeoff_alt_m, stream_hz=u.stream_hz, telemetry_hz=u.telemetry_hz,
                            origin_lat_deg=u.origin_lat_deg, origin_lon_deg=u.origin_lon_deg)
    stop = wait_for_signal(stop)
    swarm = session_opts.swarm
    wire_stats = wire.WireStats()
    with open_session(session_opts, role) as session:
        pubs = {i: session.declare_publisher(keys.uav_state(swarm, i)) for i in ids}
        # the swarm says what it runs (core/running_scenario.py), and the bridge is in its fleet's health
        held = [running_scenario.serve(session, swarm, scenario_file)] if scenario_file is not None else []
        held.append(HealthBeat(session, session_opts, "bridge", ids).start())
        tokens: dict[int, object] = {}
        published = dict.fromkeys(ids, 0)

        def on_state(i, link, now):
            t = link.telemetry
            p, v = t.position_m.tolist(), t.velocity_m_s.tolist()
            if link.home_world is None or any(map(math.isnan, p)):
                return
            msg = wire.VehicleState(id=i, t_s=t.vehicle_time_s, x_m=p[0], y_m=p[1], z_m=p[2],
                                    vx_m_s=v[0], vy_m_s=v[1], vz_m_s=v[2], armed=t.armed,
                                    mode=t.custom_mode, ready=link.ready, stamp=time.time())
            pubs[i].put(wire.encode(msg))
            published[i] += 1

        def on_alive(i, alive):
            if alive and i not in tokens:
                tokens[i] = session.liveliness().declare_token(keys.alive(swarm, "uav", i))
            elif not alive and i in tokens:
                tokens.pop(i).undeclare()

        runner = BridgeRunner(ids, u.flavour, ports.send_base, ports.listen_base, settings, on_state, on_alive,
                              host=mavlink_host, tau_s=u.tau_s, accel_max_m_s2=u.accel_max_m_s2)
        rejected = [0]

        def on_setpoint(sample):
            msg = wire.decode(sample.payload, wire.VehicleSetpoint, wire_stats)
            if msg is None or not runner.links_vehicle(msg.id):   # another bridge's vehicle, or no vehicle
                rejected[0] += 1
                return
            runner.set_velocity(msg.id, (msg.vx_m_s, msg.vy_m_s, msg.vz_m_s), msg.stamp)

        # a share of the fleet hears only its own vehicles' setpoints (and its identity may hear no more)
        subs = [session.declare_subscriber(keys.uav_setpoint(swarm, i if len(ids) < n else None), on_setpoint)
                for i in (ids if len(ids) < n else [None])]
        print(json.dumps({"ready": True, "vehicles": len(ids), "ids": ids, "send_base": ports.send_base}), flush=True)
        try:
            runner.run(stop)
        finally:
            stats = runner.stats()
            all_lat = [x for lat in runner.latencies_s for x in lat]
            summary = {
                "ids": ids,
                "vehicles": [s | {"states_published": published[i],
                                  "latency": percentiles(runner.latencies_s[k])} for k, (i, s) in enumerate(zip(ids, stats))],
                "latency_setpoint_to_motion": percentiles(all_lat),
                "latency_agent_to_bridge": percentiles(runner.to_bridge_s),
                # the vehicle model's own time for each probe's 10 %, and the latency beyond it (bridge/motion_probe.py)
                "latency_floor": percentiles([x for f in runner.probes.floors_s for x in f]),
                "latency_excess": percentiles(runner.probes.excess_s()),
                "probes_dropped": runner.probes.dropped,
                "rejected_setpoints": rejected[0],
                "dropped_messages": dict(wire_stats.by_reason),
            }
            # the summary first: undeclaring the setpoint subscriber waits for its callbacks in
            # flight, and closing the session drops every token (both, before printing, outlasted
            # the 10 s exit deadline at 200 vehicles on a loaded machine)
            print(json.dumps(summary), flush=True)
            for sub in subs:
                sub.undeclare()
            runner.close()
    return summary
