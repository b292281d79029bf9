"""Run N simulated autopilots on loopback UDP as a process (Zenoh only for a chase).

    python -m zenswarm.simworld.uav_fleet --count 3 --port-offset 1000 --wind '{"velocity": [0.1, 0]}'

With ``--scenario`` and ``--endpoint`` it also owns the chase's target (simworld/target.py): the
evader agent commands it, this process integrates it and publishes its sensed state. On SIGTERM /
SIGINT (or after ``--duration``) it prints one JSON line of per-vehicle (and target) counters on
stdout. This is the UAV part of the simulated world: ``zenswarm sim SCENARIO`` runs it for a scenario
with a [uav] table (alone, or under ``zenswarm launch`` through the pursuit launcher,
bridge/pursuit_launch.py). Every vehicle also streams to the ground-station port (``uav.gcs_port``,
14550) and answers commands from there, so one ground station sees the whole fleet. By hand this
module serves tests, benchmarks and a ground station (``--count 1``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import threading
import time
from dataclasses import replace

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.signals import wait_for_signal
from zenswarm.core.wind import wind_from_dict
from zenswarm.simworld.autopilot import AutopilotConfig
from zenswarm.simworld.endpoint import DEFAULT_GCS_PORT, TICK_HZ, Fleet, Ports, ports_of
from zenswarm.simworld.target import GroundTarget
from zenswarm.simworld.vehicle import VehicleParams


def build_fleet(count: int, wind, ports: Ports, flavour: str = "px4", starts=None, params=None,
                tick_hz: float = TICK_HZ, routes=None, **config) -> Fleet:
    starts = starts or [(2.0 * i, 0.0) for i in range(count)]
    configs = [AutopilotConfig(index=i, flavour=flavour, start_m=tuple(starts[i]), params=params or VehicleParams(),
                               **config) for i in range(count)]
    return Fleet(configs, wind, ports, tick_hz=tick_hz, routes=routes)


class ChaseClockWind:
    """The scenario's wind on the chase clock: w(x, max(t - t0, 0)), t0 the chase start the
    referee announces (core/scenario_uav.py); before it, the wind stays at w(x, 0)."""

    def __init__(self, wind):
        self.wind = wind
        self.t0: float | None = None

    def velocity(self, x, t: float):
        """The wind at the points ``x`` (every vehicle's at once: AutopilotArrays.advance)."""
        return self.wind.velocity(x, 0.0 if self.t0 is None else max(t - self.t0, 0.0))


class ChaseLink:
    """The fleet's Zenoh side of a chase: the wind's chase clock from the referee's start, and the
    target's truth (simworld/target.py) commanded by the evader agent (wire.TargetCommand) and
    published as what the world's sensor sees (wire.TargetState at ``rate_hz``, like mocap).

    ``join`` opens the session in a background thread (the hub may come up later); ``on_tick``
    runs in the fleet's loop after every physics tick."""

    def __init__(self, wind: ChaseClockWind, target: GroundTarget | None, rate_hz: float, clock):
        self.wind, self.target, self.clock = wind, target, clock
        self.period = 1.0 / rate_hz
        self.next_pub = 0.0
        self.pub = None
        self.published = 0
        self._keep = ()
        self.ros2_scenario = None   # set for a run with [ros2] on: the vehicles' and target's poses in ROS 2
        self.ros2 = None

    def on_command(self, msg) -> None:
        if msg.chase_start_s is not None and self.wind.t0 is None:
            self.wind.t0 = msg.chase_start_s
        if self.target is not None:
            self.target.command(msg.vx_m_s, msg.vy_m_s, self.clock(), msg.moving, msg.captured, msg.chase_start_s)

    def on_tick(self, now: float, fleet=None) -> None:
        if self.ros2 is not None:
            self.ros2.on_tick(now, fleet, self.target)
        if self.target is None:
            return
        self.target.step(now)
        if self.pub is None or now < self.next_pub:
            return
        self.next_pub = max(self.next_pub + self.period, now)
        from zenswarm.core import wire

        xy, v, flags = self.target.sensed()
        self.pub.put(wire.encode(wire.TargetState(t_s=now, x_m=float(xy[0]), y_m=float(xy[1]), vx_m_s=float(v[0]),
                                                  vy_m_s=float(v[1]), stamp=time.time(), **flags)))
        self.published += 1

    def join(self, opts) -> None:
        """Join the hub of ``opts`` (``core.session.SessionOptions``: the fleet's identity, or insecure)."""
        from zenswarm.core import keys, wire
        from zenswarm.core.session import check_identity, config_dict, open_session

        config_dict(opts, "client")     # a plain endpoint or a missing identity: one line now, not retries
        check_identity(opts)
        swarm = opts.swarm

        def run():
            while True:  # the hub may come up much later (or never, for a fleet run alone)
                try:
                    session = open_session(opts, "client", wait_s=60.0)
                    break
                except ZenswarmError:
                    continue

            def on_event(sample):
                msg = wire.decode(sample.payload, wire.PursuitEvent)
                if msg is not None and msg.kind == "start":
                    self.wind.t0 = msg.t_s

            def on_command(sample):
                msg = wire.decode(sample.payload, wire.TargetCommand)
                if msg is not None:
                    self.on_command(msg)

            from zenswarm.core.health import HealthBeat

            self._keep = (session.declare_subscriber(keys.pursuit_event(swarm), on_event),
                          session.declare_subscriber(keys.target_command(swarm), on_command),
                          HealthBeat(session, opts, "fleet").start(), session)    # its row of the fleet's health
            self.pub = session.declare_publisher(keys.target_state(swarm))
            if self.ros2_scenario is not None:
                from zenswarm.simworld.ros2_uav import UavRos2

                self.ros2 = UavRos2(session, self.ros2_scenario, len(self.ros2_scenario.initial_positions()))

        threading.Thread(target=run, name="chase-link", daemon=True).start()


def world_from_scenario(scenario, tick_hz: float = TICK_HZ, endpoint: str | None = None,
                        swarm: str = "default", session=None, routes=None) -> tuple[Fleet, ChaseLink]:
    """All pursuers of a scenario as simulated vehicles (ids 0..n-1 at their initial positions),
    and the chase link owning the target at ``evader.start`` (joined to the hub of ``session``, a
    ``SessionOptions``, or insecurely to ``endpoint``); ``routes`` (``Fleet``) send some vehicles'
    MAVLink to bridges on other machines."""
    u, e = scenario.uav, scenario.evader
    params = VehicleParams(airspeed_max_m_s=u.airspeed_max_m_s, climb_max_m_s=u.climb_max_m_s,
                           accel_max_m_s2=u.accel_max_m_s2, tau_s=u.tau_s)
    wind = ChaseClockWind(wind_from_dict(scenario.wind))
    fleet = build_fleet(len(scenario.initial_positions()), wind, ports_of(scenario), u.flavour,
                        starts=scenario.initial_positions().tolist(), params=params, tick_hz=tick_hz,
                        home_lat_deg=u.origin_lat_deg, home_lon_deg=u.origin_lon_deg, home_alt_m=u.origin_alt_m,
                        takeoff_alt_m=u.takeoff_alt_m, failsafe=u.failsafe, routes=routes)
    top_speed = max(e.speed_m_s, math.hypot(*e.velocity))  # what the target can drive: faster commands are clamped
    link = ChaseLink(wind, GroundTarget(e.start, noise_m=e.sensor_noise_m, seed=e.sensor_seed, max_speed_m_s=top_speed),
                     e.rate_hz, fleet.now)
    link.ros2_scenario = scenario if scenario.ros2.enabled else None
    if session is None and endpoint is not None:
        from zenswarm.core.session import SessionOptions

        session = SessionOptions(swarm, endpoint, insecure=True)
    if session is not None:
        link.join(session)
    return fleet, link


def fleet_from_scenario(scenario, tick_hz: float = TICK_HZ, endpoint: str | None = None, swarm: str = "default") -> Fleet:
    return world_from_scenario(scenario, tick_hz, endpoint, swarm)[0]


def describe(fleet: Fleet) -> str:
    """One line naming the fleet's ports, for people starting it by hand."""
    n, first = len(fleet.links), fleet.links[0]
    onboard = (f"onboard udp {first.onboard.sock.getsockname()[1]}+i -> {first.onboard.remote[1]}+i")
    gcs = first.gcs
    ground = (f"; ground station -> udp {gcs.remote[1]} (from {gcs.sock.getsockname()[1]}+i)" if gcs
              else "; no ground-station link")
    return f"{n} simulated {fleet.autopilots[0].flavour} vehicles (system ids 1..{n}): {onboard}{ground}"


def serve(fleet: Fleet, link: ChaseLink | None, stop: threading.Event, duration: float | None = None) -> dict:
    """Run the fleet until ``stop`` (or ``duration`` s); return its counters (and the target's)."""
    if duration is not None:
        threading.Timer(duration, stop.set).start()
    try:
        fleet.run(stop, on_tick=link.on_tick if link is not None else None)
    finally:
        stats = fleet.stats()
        for s, a in zip(stats, fleet.autopilots):
            s["position_m"] = [round(float(x), 3) for x in a.vehicle.position_m]
            s["mode"], s["armed"] = a.mode, a.armed
        fleet.close()
    target = None if link is None or link.target is None else {
        "position_m": [round(float(x), 3) for x in link.target.position], "commands": link.target.commands,
        "clamped": link.target.clamped, "published": link.published}
    return {"vehicles": stats, "target": target}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m zenswarm.simworld.uav_fleet")
    ap.add_argument("--count", type=int, default=1)
    ap.add_argument("--port-offset", type=int, default=0, help="added to both 14540 and 14580")
    ap.add_argument("--send-base", type=int, default=None)
    ap.add_argument("--listen-base", type=int, default=None)
    ap.add_argument("--gcs-port", type=int, default=DEFAULT_GCS_PORT, help="ground-station port (0: none)")
    ap.add_argument("--flavour", choices=["px4", "ardupilot"], default="px4")
    ap.add_argument("--wind", default='{"kind": "uniform", "velocity": [0, 0]}', help="wind model as JSON")
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--scenario", default=None, help="take count, positions, wind, ports from a scenario file")
    ap.add_argument("--endpoint", default=None, help="Zenoh hub to hear the chase start from (wind clock)")
    ap.add_argument("--swarm", default="default")
    args = ap.parse_args(argv)
    if args.scenario:
        from zenswarm.core.scenario import load_scenario

        fleet, link = world_from_scenario(load_scenario(args.scenario), endpoint=args.endpoint, swarm=args.swarm)
    else:
        ports = Ports.with_offset(args.port_offset, args.gcs_port)
        if args.send_base is not None or args.listen_base is not None:
            ports = replace(ports, send_base=args.send_base or ports.send_base,
                            listen_base=args.listen_base or ports.listen_base)
        fleet = build_fleet(args.count, wind_from_dict(json.loads(args.wind)), ports, args.flavour)
        link = None
    stop = wait_for_signal()
    print(json.dumps({"ready": True, "count": len(fleet.links)}), flush=True)
    print(json.dumps(serve(fleet, link, stop, args.duration)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
