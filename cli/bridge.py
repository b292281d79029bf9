"""``zenswarm bridge SCENARIO``: the MAVLink <-> Zenoh bridge, one link per UAV (bridge/zenoh_bridge.py)."""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.uav_session import DEFAULT_ENDPOINT


@click.command("bridge")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--swarm", default="default", show_default=True, help="Swarm name in every key expression.")
@click.option("--mode", type=click.Choice(["client", "peer", "router"]), default="client", show_default=True)
@click.option("--connect", multiple=True, help=f"Zenoh endpoint to connect to (default {DEFAULT_ENDPOINT} for a client).")
@click.option("--listen", multiple=True, help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447.")
def bridge(scenario: Path, swarm: str, mode: str, connect: tuple[str, ...], listen: tuple[str, ...]) -> None:
    """Bring up every UAV of SCENARIO over MAVLink and bridge it onto Zenoh.

    Arms, takes off, enters offboard (PX4) or guided (ArduPilot), forwards agents' velocity
    setpoints at >= 10 Hz and publishes telemetry; prints a JSON summary on exit (Ctrl-C).
    """
    from zenswarm.bridge.zenoh_bridge import main
    from zenswarm.core.scenario import load_scenario

    if mode == "client" and not connect:
        connect = (DEFAULT_ENDPOINT,)
    main(load_scenario(scenario), swarm, mode, connect, listen)
