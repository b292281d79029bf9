"""``zenswarm bridge SCENARIO [--ids 0-9]``: the MAVLink <-> Zenoh bridge, one link per UAV (bridge/zenoh_bridge.py)."""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("bridge")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--hub", is_flag=True, help="Host the Zenoh hub (router on --endpoint) instead of joining one.")
@click.option("--ids", "ids_text", default=None,
              help="Link only these UAVs (ranges and lists like 0-9,12): a companion computer's share of the "
                   "fleet; several bridges over disjoint ids serve one fleet. Default: every UAV.")
@click.option("--mavlink-address", default="127.0.0.1", show_default=True,
              help="The local address the vehicles' MAVLink arrives at (UAV i: this address, port "
                   "14540 + uav.port_offset + i).")
@session_options
def bridge(scenario: Path, hub: bool, ids_text, mavlink_address: str, session: SessionOptions) -> None:
    """Bring up the UAVs of SCENARIO over MAVLink and bridge them onto Zenoh.

    Arms, takes off, enters offboard (PX4) or guided (ArduPilot), forwards agents' velocity
    setpoints at >= 10 Hz and publishes telemetry; prints a JSON summary on exit (Ctrl-C).
    With --ids the identity is bridge-<lo>-<hi> (its rows name only those UAVs).
    """
    from zenswarm.bridge.zenoh_bridge import main
    from zenswarm.cli.host import parse_ids
    from zenswarm.core.identity import bridge_identity
    from zenswarm.core.scenario import load_scenario

    scn = load_scenario(scenario)
    ids = None if ids_text is None else parse_ids(ids_text, len(scn.initial_positions()))
    own = session.insecure or session.credentials is not None    # no identity to pick from the swarm's folder
    name = "hub" if hub else ("bridge" if ids is None or own else bridge_identity(ids).name)
    main(scn, session.as_identity(name), "hub" if hub else "client", scenario_file=scenario, ids=ids,
         mavlink_host=mavlink_address)
