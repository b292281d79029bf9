"""``zenswarm host --ids 0-49``: K agents in one process over one Zenoh session (agents/host.py).

Coverage (the scenario's law or a user-written one), the leader-follower team, the pursuers
(``agents/pursuer.py``) and the evader/referee (``agents/evader.py``, ``zenswarm agent --role
evader``) run as steppers in the one host loop (``agents/host.py``).
``zenswarm agent --id 3`` is a host of one (``serve``). Prints the host's summary (its agents' counters) as JSON on exit.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, session_options


def parse_ids(text: str, n: int) -> tuple[int, ...]:
    """``"0-3,7"`` -> (0, 1, 2, 3, 7); every id must be a robot of the scenario (0..n-1).

    >>> parse_ids("0-3,7", 10), parse_ids("5", 10)
    ((0, 1, 2, 3, 7), (5,))
    >>> parse_ids("3-12", 10)
    Traceback (most recent call last):
    ...
    zenswarm.core.errors.ZenswarmError: --ids 3-12: ids must be in 0..9 for this scenario
    """
    out: set[int] = set()
    try:
        for part in str(text).split(","):
            lo, _, hi = part.strip().partition("-")
            a, b = int(lo), int(hi or lo)
            if a > b:
                raise ValueError
            out.update(range(a, b + 1))
    except ValueError:
        raise ZenswarmError(f"--ids takes ranges and lists like 0-9,12, got {text!r}") from None
    if not out or min(out) < 0 or max(out) >= n:
        raise ZenswarmError(f"--ids {text}: ids must be in 0..{n - 1} for this scenario")
    return tuple(sorted(out))


def _fault(text: str) -> tuple[int, int]:
    agent, _, tick = text.partition("@")
    try:
        return int(agent), int(tick)
    except ValueError:
        raise click.BadParameter(f"expected ID@TICK, got {text!r}") from None


def serve(scenario: Path, ids, role, law, lockstep, restart_agents, region_size, single_pursuer, faults,
          session: SessionOptions, ros2: bool = False) -> dict:
    """Run the agents of robots ``ids`` (a text like 0-9,12, or a tuple) until SIGTERM/SIGINT; their host's summary."""
    from zenswarm.core.identity import agent_identity
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.scenario_ros2 import with_ros2
    from zenswarm.core.signals import wait_for_signal

    scn = with_ros2(load_scenario(scenario), ros2)   # --ros2: each agent's cmd_vel in ROS 2 (docs/ros2.md)
    if single_pursuer is not None:
        import msgspec

        scn = msgspec.structs.replace(scn, pursuit=msgspec.structs.replace(scn.pursuit, single_pursuer=single_pursuer))
    n = len(scn.initial_positions())
    ids = parse_ids(ids, n) if isinstance(ids, str) else parse_ids(",".join(map(str, ids)), n)
    # secure: the identity covering exactly these ids (agent-<id>, agents-<lo>-<hi>, issued by `zenswarm launch`);
    # the evader's is its own (a host of no robot: its one agent's id 0 only runs the loop)
    session = session.as_identity("evader" if role == "evader" else agent_identity(ids).name)
    if role is None:
        from zenswarm.bridge.pursuit_launch import is_pursuit_scenario

        role = ("pursuer" if is_pursuit_scenario(scenario) else
                "leader-follower" if scn.leader_follower is not None else "coverage")
    from zenswarm.agents.host import NOT_COVERAGE, Host, HostSettings, settings_from, stepper_for
    from zenswarm.agents.host_exchange import batch_region_side

    cfg = settings_from(scn, role if role in NOT_COVERAGE else law, lockstep, scenario_path=scenario)
    side = batch_region_side(float(region_size) if region_size else scn.runtime.batch_region_m, scn.domain_polygon(),
                             n, len(ids))
    host_cfg = HostSettings(ids, cfg, side, restart_agents, tuple(faults))
    return Host(scn, session, host_cfg, stepper_for(role, scn, cfg, scenario, ids), wait_for_signal()).run()


@click.command("host")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=Path("scenarios/coverage.toml"), show_default=True, help="Scenario file.")
@click.option("--ids", "ids_text", required=True, help="Robot ids to host: ranges and lists like 0-9,12.")
@click.option("--role", type=click.Choice(["coverage", "pursuer", "leader-follower"]), default=None,
              help="Agent role (default: pursuer for a pursuit scenario, leader-follower for a [leader_follower] "
                   "scenario, else coverage).")
@click.option("--law", type=click.Choice(["lloyd", "tvd-d1", "khop"]), default=None,
              help="Coverage law (default: the scenario's control.law).")
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Round timeouts for lockstep or real time.")
@click.option("--restart-agents", is_flag=True, help="Restart an agent whose law raised (else it stops).")
@click.option("--region-size", default=None,
              help="Side (m) of the batch keys' regions (default: the scenario's runtime.batch_region_m; auto: sqrt(area K / N)).")
@click.option("--single-pursuer", type=int, default=None, help="Pursuit baseline: only this pursuer chases.")
@click.option("--ros2", is_flag=True, help="Publish each agent's cmd_vel in ROS 2 (as the scenario's [ros2] enabled = true).")
@click.option("--fault", "faults", multiple=True, hidden=True,
              help="Fault injection for tests: ID@TICK makes that agent's law raise once at that tick.")
@session_options
def host(scenario: Path, ids_text, role, law, lockstep, restart_agents, region_size, single_pursuer, ros2, faults,
         session: SessionOptions) -> None:
    """Run the agents of several robots in one process until SIGTERM/SIGINT."""
    summary = serve(scenario, ids_text, role, law, lockstep, restart_agents, region_size, single_pursuer,
                    [_fault(f) for f in faults], session, ros2)
    click.echo(json.dumps(summary))
