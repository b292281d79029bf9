"""Run N simulated autopilots on loopback UDP as a process (no Zenoh needed).

    python -m zenswarm.simworld.uav_fleet --count 3 --port-offset 1000 --wind '{"velocity": [0.1, 0]}'

On SIGTERM / SIGINT (or after ``--duration``) it prints one JSON line of per-vehicle counters on
stdout. simworld's own process (``zenswarm sim``) embeds the same ``Fleet`` when a scenario has
UAVs; this entry point is for tests, benchmarks and connecting a ground station by hand.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading

from zenswarm.core.signals import wait_for_signal
from zenswarm.core.wind import wind_from_dict
from zenswarm.simworld.autopilot import AutopilotConfig
from zenswarm.simworld.endpoint import Fleet, Ports, ports_of
from zenswarm.simworld.vehicle import VehicleParams


def build_fleet(count: int, wind, ports: Ports, flavour: str = "px4", starts=None, params=None,
                tick_hz: float = 50.0, **config) -> Fleet:
    starts = starts or [(2.0 * i, 0.0) for i in range(count)]
    configs = [AutopilotConfig(index=i, flavour=flavour, start_m=tuple(starts[i]), params=params or VehicleParams(),
                               **config) for i in range(count)]
    return Fleet(configs, wind, ports, tick_hz=tick_hz)


class ChaseClockWind:
    """The scenario's wind on the chase clock: w(x, max(t - t0, 0)), t0 the chase start the
    referee announces (core/scenario_uav.py); before it, the wind stays at w(x, 0)."""

    def __init__(self, wind):
        self.wind = wind
        self.t0: float | None = None

    def velocity(self, x, t: float):
        return self.wind.velocity(x, 0.0 if self.t0 is None else max(t - self.t0, 0.0))


def follow_chase_start(wind: ChaseClockWind, endpoint: str, swarm: str) -> None:
    """In a background thread: join the Zenoh hub and set ``wind.t0`` from the chase-start event."""
    from zenswarm.core import keys, wire
    from zenswarm.core.session import SessionOptions, open_session

    def run():
        session = open_session(SessionOptions(swarm, endpoint), "client", wait_s=120.0)

        def on_event(sample):
            msg = wire.decode(sample.payload, wire.PursuitEvent)
            if msg is not None and msg.kind == "start":
                wind.t0 = msg.t_s

        def on_target(sample):
            msg = wire.decode(sample.payload, wire.TargetState)
            if msg is not None and msg.chase_start_s is not None and wind.t0 is None:
                wind.t0 = msg.chase_start_s  # a late joiner learns it from the target's state

        wind._subs = (session.declare_subscriber(keys.pursuit_event(swarm), on_event),
                      session.declare_subscriber(keys.target_state(swarm), on_target), session)

    threading.Thread(target=run, name="chase-start", daemon=True).start()


def fleet_from_scenario(scenario, tick_hz: float = 50.0, endpoint: str | None = None, swarm: str = "default") -> Fleet:
    """All pursuers of a scenario as simulated vehicles (ids 0..n-1 at their initial positions)."""
    u = scenario.uav
    params = VehicleParams(airspeed_max_m_s=u.airspeed_max_m_s, climb_max_m_s=u.climb_max_m_s,
                           accel_max_m_s2=u.accel_max_m_s2, tau_s=u.tau_s)
    wind = ChaseClockWind(wind_from_dict(scenario.wind))
    if endpoint is not None:
        follow_chase_start(wind, endpoint, swarm)
    return build_fleet(len(scenario.initial_positions()), wind, ports_of(scenario), u.flavour,
                       starts=scenario.initial_positions().tolist(), params=params, tick_hz=tick_hz,
                       home_lat_deg=u.origin_lat_deg, home_lon_deg=u.origin_lon_deg, home_alt_m=u.origin_alt_m,
                       takeoff_alt_m=u.takeoff_alt_m, failsafe=u.failsafe)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zenswarm.simworld.uav_fleet")
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--port-offset", type=int, default=0, help="added to both 14540 and 14580")
    ap.add_argument("--send-base", type=int, default=None)
    ap.add_argument("--listen-base", type=int, default=None)
    ap.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    ap.add_argument("--wind", default='{"kind": "uniform", "velocity": [0, 0]}', help="wind model as JSON")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--scenario", default=None, help="take count, positions, wind, ports from a scenario file")
    ap.add_argument("--endpoint", default=None, help="Zenoh hub to hear the chase start from (wind clock)")
    ap.add_argument("--swarm", default="default")
    args = ap.parse_args(argv)
    if args.scenario:
        from zenswarm.core.scenario import load_scenario

        fleet = fleet_from_scenario(load_scenario(args.scenario), endpoint=args.endpoint, swarm=args.swarm)
        args.count = len(fleet.links)
        ports = None
    else:
        ports = Ports.with_offset(args.port_offset)
        if args.send_base is not None or args.listen_base is not None:
            ports = Ports(args.send_base or ports.send_base, args.listen_base or ports.listen_base)
        fleet = build_fleet(args.count, wind_from_dict(json.loads(args.wind)), ports, args.flavour)
    stop = wait_for_signal()
    if args.duration is not None:
        threading.Timer(args.duration, stop.set).start()
    print(json.dumps({"ready": True, "count": args.count}), flush=True)
    try:
        fleet.run(stop)
    finally:
        stats = fleet.stats()
        for s, a in zip(stats, fleet.autopilots):
            s["position_m"] = [round(float(x), 3) for x in a.vehicle.position_m]
            s["mode"], s["armed"] = a.mode, a.armed
        fleet.close()
        print(json.dumps({"vehicles": stats}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
