"""``zenswarm agent --id ID``: one robot's coverage agent (see agents/process.py)."""

from __future__ import annotations

import json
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
              help="Who hears this agent's exchange messages (default: the scenario's network.exchange).")
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Round timeouts for lockstep or real time.")
@session_options
def agent(agent_id, role, single_pursuer, scenario: Path, law, exchange, lockstep, session: SessionOptions) -> None:
    """Run one robot's agent until SIGTERM/SIGINT; prints its counters as JSON on exit."""
    if role != "coverage":
        from zenswarm.agents.uav_main import run_role

        click.echo(json.dumps(run_role(role, scenario, agent_id, session, single_pursuer)))
        return
    if agent_id is None:
        raise click.UsageError("--id is required")
    from zenswarm.agents.process import Agent, settings_from
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.signals import wait_for_signal

    scn = load_scenario(scenario)
    session = session.as_identity(f"agent-{agent_id}")
    if law == "leader-follower" or (law is None and scn.leader_follower is not None):
        from zenswarm.agents.leader_follower import LeaderFollowerAgent
        from zenswarm.hsi.settings import load_leader_follower

        lf_agent = LeaderFollowerAgent(scn, load_leader_follower(scenario), agent_id, session, wait_for_signal())
        if lockstep is not None:
            lf_agent.lockstep = lockstep
        click.echo(json.dumps(lf_agent.run()))
        return
    cfg = settings_from(scn, agent_id, law, exchange, lockstep, scenario_path=scenario)
    summary = Agent(scn, session, cfg, wait_for_signal()).run()
    click.echo(json.dumps(summary))
