"""``zenswarm sim SCENARIO``: the simulated world (see simworld/process.py)."""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("sim")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Clock mode (default: the scenario's sim.mode).")
@click.option("--duration", type=float, default=None, help="Stop after this many sim seconds (default: run until stopped).")
@click.option("--client", is_flag=True, help="Connect to an existing hub instead of hosting one (the launcher sets it).")
@click.option("--no-wait", is_flag=True, help="Start ticking without waiting for the agents.")
@session_options
def sim(scenario: Path, lockstep, duration, client, no_wait, session: SessionOptions) -> None:
    """Run the pymunk world, motion capture, clock and density holder.

    Alone it hosts the Zenoh hub (router on --endpoint); agents connect to it.
    """
    from dataclasses import replace

    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.simworld.process import Sim, settings_from

    scn = load_scenario(scenario)
    explicit = client or session.connect or session.mode == "client"
    mode = None if lockstep is None else ("lockstep" if lockstep else "realtime")
    cfg = replace(settings_from(scn, mode, duration, "client" if explicit else "hub"), wait_for_agents=not no_wait)
    if cfg.role == "hub" and not session.insecure and session.credentials is None:
        from zenswarm.runtime.credentials import ensure_swarm_credentials

        folder, _ = ensure_swarm_credentials(session.swarm, [[i] for i in range(len(scn.initial_positions()))])
        click.echo(f"sim: credentials in {folder}")
        session = session.with_(credentials=folder / "hub")
    session = session.as_identity("hub" if cfg.role == "hub" else "sim")
    result = Sim(scn, session, cfg, wait_for_signal()).run()
    click.echo(f"sim: stopped at t = {result['t_s']:.2f} s after {result['ticks']} ticks "
               f"({result['wall_s']:.1f} s wall, {result['tick_timeouts']} tick timeouts)")
