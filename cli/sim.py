"""``zenswarm sim SCENARIO``: the simulated world (see simworld/process.py)."""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, session_options


@click.command("sim")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Clock mode (default: the scenario's sim.mode).")
@click.option("--duration", type=float, default=None, help="Stop after this many sim seconds (default: run until stopped).")
@click.option("--client", is_flag=True, help="Connect to an existing hub instead of hosting one (the launcher sets it).")
@click.option("--no-wait", is_flag=True, help="Start ticking without waiting for the agents.")
@click.option("--density-log", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Keep the density edit log here; a restart on the same log restores the latest version.")
@click.option("--ros2", is_flag=True, help="Publish poses, /tf and the density in ROS 2 (as [ros2] enabled = true).")
@click.option("--bridge-at", "bridge_at", multiple=True, metavar="IDS=ADDRESS",
              help="UAV scenarios: these vehicles' MAVLink goes to a bridge at ADDRESS (a companion computer; "
                   "repeatable), e.g. 3-5=10.231.0.2.")
@click.option("--mavlink-address", default="127.0.0.1", show_default=True,
              help="With --bridge-at: this machine's address those vehicles' links bind (the bridges answer it).")
@session_options
def sim(scenario: Path, lockstep, duration, client, no_wait, density_log, ros2, bridge_at, mavlink_address,
        session: SessionOptions) -> None:
    """Run the simulated world of SCENARIO.

    Ground robots: the pymunk world, motion capture, clock and density holder; alone it hosts the
    Zenoh hub (router on --endpoint) and agents connect to it.

    A scenario with a [uav] table: the simulated PX4/ArduPilot-like vehicles on MAVLink/UDP (vehicle
    i listens on 14580 + uav.port_offset + i), every one also streaming to the ground-station port
    uav.gcs_port (14550) so one ground station sees the whole fleet, and the chase's target; it joins
    the hub on --endpoint as a client when one comes up (the bridge hosts it under `zenswarm launch`).
    Prints one JSON line when the vehicles are up and one with their counters when it stops.
    """
    from dataclasses import replace

    from zenswarm.core.scenario import load_scenario, tables_of
    from zenswarm.core.scenario_ros2 import with_ros2
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.simworld.process import Sim, settings_from

    scn = with_ros2(load_scenario(scenario), ros2)
    if "uav" in tables_of(scenario):
        routes = parse_routes(bridge_at, mavlink_address, len(scn.initial_positions()))
        return _uav_world(scn, duration, session, wait_for_signal(), routes)
    if bridge_at:
        raise ZenswarmError("--bridge-at routes UAVs' MAVLink: this scenario has no [uav] table")
    explicit = client or session.connect or session.mode == "client"
    mode = None if lockstep is None else ("lockstep" if lockstep else "realtime")
    cfg = replace(settings_from(scn, mode, duration, "client" if explicit else "hub"), wait_for_agents=not no_wait,
                  density_log=density_log, scenario_file=scenario)
    if cfg.role == "hub" and not session.insecure and session.credentials is None:
        from zenswarm.core.session import endpoint_host
        from zenswarm.runtime.credentials import ensure_swarm_credentials

        folder, _ = ensure_swarm_credentials(session.swarm, [[i] for i in range(len(scn.initial_positions()))],
                                             hub_addresses=[endpoint_host(session.endpoint)])
        click.echo(f"sim: credentials in {folder}")
        session = session.with_(credentials=folder / "hub")
    session = session.as_identity("hub" if cfg.role == "hub" else "sim")
    result = Sim(scn, session, cfg, wait_for_signal()).run()
    click.echo(f"sim: stopped at t = {result['t_s']:.2f} s after {result['ticks']} ticks "
               f"({result['wall_s']:.1f} s wall, {result['tick_timeouts']} tick timeouts)")


def parse_routes(texts, local: str, n: int) -> dict[int, tuple[str, str]]:
    """``["3-5=10.0.0.2"]`` -> {3: (local, "10.0.0.2"), 4: ..., 5: ...} (simworld/endpoint.py's routes).

    >>> parse_routes(["1-2=10.0.0.2"], "10.0.0.1", 4)
    {1: ('10.0.0.1', '10.0.0.2'), 2: ('10.0.0.1', '10.0.0.2')}
    >>> parse_routes(["1=10.0.0.2", "0-1=10.0.0.3"], "10.0.0.1", 4)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --bridge-at: vehicle 1 is routed twice
    """
    from zenswarm.cli.host import parse_ids

    out: dict[int, tuple[str, str]] = {}
    for text in texts:
        ids, sep, address = text.partition("=")
        if not sep or not address.strip():
            raise ZenswarmError(f"--bridge-at takes IDS=ADDRESS (like 3-5=10.231.0.2), got {text!r}")
        for i in parse_ids(ids, n):
            if i in out:
                raise ZenswarmError(f"--bridge-at: vehicle {i} is routed twice")
            out[i] = (local, address.strip())
    return out


def _uav_world(scn, duration, session: SessionOptions, stop, routes=None) -> None:
    import json

    from zenswarm.simworld.uav_fleet import describe, serve, world_from_scenario

    fleet, link = world_from_scenario(scn, session=session.as_identity("fleet"), routes=routes)
    click.echo(f"sim: {describe(fleet)}", err=True)
    click.echo(json.dumps({"ready": True, "count": len(fleet.links)}))
    click.echo(json.dumps(serve(fleet, link, stop, duration)))
