"""``zenswarm agent --id ID``: one robot's agent, a host of one (``zenswarm host --ids ID``, agents/host.py)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("agent")
@click.option("--id", "agent_id", type=int, default=None, help="Robot id (0-based index in the scenario).")
@click.option("--role", type=click.Choice(["coverage", "pursuer", "evader"]), default="coverage", show_default=True,
              help="coverage robot, UAV pursuer (Zermelo law + relay, agents/pursuer_step.py) or the evader/referee.")
@click.option("--single-pursuer", type=int, default=None, help="Pursuit baseline: only this pursuer chases.")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=Path("scenarios/coverage.toml"), show_default=True, help="Scenario file (domain, law, density).")
@click.option("--law", type=click.Choice(["lloyd", "tvd-d1", "khop", "leader-follower"]), default=None,
              help="Coverage law (default: the scenario's control.law), or leader-follower (the default when the "
                   "scenario has a [leader_follower] table: this robot leads or keeps distances, see hsi).")
@click.option("--exchange", type=click.Choice(["all", "addressed", "regions"]), default=None,
              help="Ignored: every agent runs the batched exchange (docs/runtime.md); kept so old commands still run.")
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Round timeouts for lockstep or real time.")
@click.option("--restart-agents", is_flag=True, help="Restart the agent in its process if its law raised (else it stops).")
@click.option("--ros2", is_flag=True, help="Publish the agent's cmd_vel in ROS 2 (as [ros2] enabled = true).")
@session_options
def agent(agent_id, role, single_pursuer, scenario: Path, law, exchange, lockstep, restart_agents, ros2,
          session: SessionOptions) -> None:
    """Run one robot's agent until SIGTERM/SIGINT; prints its counters as JSON on exit."""
    if role != "coverage":
        from zenswarm.agents.uav_main import run_role

        click.echo(json.dumps(run_role(role, scenario, agent_id, session, single_pursuer)))
        return
    if agent_id is None:
        raise click.UsageError("--id is required")
    if exchange is not None:
        logging.getLogger(__name__).warning("--exchange %s is ignored: every agent runs the batched exchange", exchange)
    from zenswarm.cli.host import serve
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.scenario import load_scenario

    scn = load_scenario(scenario)
    if not 0 <= agent_id < len(scn.initial_positions()):
        raise ZenswarmError(f"--id must be in 0..{len(scn.initial_positions()) - 1} for this scenario, got {agent_id}")
    lf = law == "leader-follower" or (law is None and scn.leader_follower is not None)
    summary = serve(scenario, (agent_id,), "leader-follower" if lf else "coverage", None if lf else law, lockstep,
                    restart_agents, None, single_pursuer, (), session, ros2)
    # one robot's row, as before, with its host's counters beside it (batches, law CPU, loop latency)
    click.echo(json.dumps({**{k: v for k, v in summary.items() if k != "agents"}, **summary["agents"][0]}))
