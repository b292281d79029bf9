"""``zenswarm bridge SCENARIO``: the MAVLink <-> Zenoh bridge, one link per UAV (bridge/zenoh_bridge.py)."""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("bridge")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--hub", is_flag=True, help="Host the Zenoh hub (router on --endpoint) instead of joining one.")
@session_options
def bridge(scenario: Path, hub: bool, session: SessionOptions) -> None:
    """Bring up every UAV of SCENARIO over MAVLink and bridge it onto Zenoh.

    Arms, takes off, enters offboard (PX4) or guided (ArduPilot), forwards agents' velocity
    setpoints at >= 10 Hz and publishes telemetry; prints a JSON summary on exit (Ctrl-C).
    """
    from zenswarm.bridge.zenoh_bridge import main
    from zenswarm.core.scenario import load_scenario

    main(load_scenario(scenario), session.as_identity("hub" if hub else "bridge"), "hub" if hub else "client",
         scenario_file=scenario)
