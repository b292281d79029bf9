"""``zenswarm launch SCENARIO``: the whole scenario on one machine (see runtime/launch_children.py and launch_supervisor.py)."""

from __future__ import annotations

import json
from pathlib import Path

import click

from zenswarm.cli.common import json_option
from zenswarm.core.errors import ZenswarmError
from zenswarm.core.session import SessionOptions, plain, session_given, session_options


def result_line(summary: dict) -> str:
    """The short result printed at the end of a run."""
    err, t = summary["centroid_error"], summary["t_end_s"]
    if not err:
        return f"result: no samples recorded (completed: {summary['completed']})"
    fall = err[0] / err[-1] if err[-1] > 0 else float("inf")
    run = summary.get("run_wall_s", 0.0)
    ticks_hz = (summary["ticks"] - 1) / run if run > 0 else 0.0
    dropped = sum(a.get("dropped_malformed", 0) for a in summary["agents"])
    # coverage figures mean nothing for a leader-follower team (its own line follows: "hsi: ...")
    coverage = "" if summary.get("hsi") or summary.get("law") == "leader-follower" else (
        f"centroid error {err[0]:.4f} -> {err[-1]:.4f} ({fall:.1f}x lower), "
        f"cost {summary['cost'][0]:.5f} -> {summary['cost'][-1]:.5f}; ")
    return (f"result: {len(summary['agents'])} agents, t = {t:.2f} s in {run:.1f} s wall after "
            f"{summary['wall_s'] - run:.1f} s of start-up ({ticks_hz:.1f} ticks/s); {coverage}message age p50 "
            f"{summary['age_ms']['p50']:.1f} ms, p99 {summary['age_ms']['p99']:.1f} ms; {dropped} malformed dropped; "
            f"{len(summary['events'])} process exits")


def _machine_part(scn, deployment_path: Path, machine, dry_run: bool, as_json: bool, session: SessionOptions,
                  pursuit: bool = False):
    """The deployment, checked against the scenario and this machine; a dry run prints the plan
    (a chase's with ``pursuit``) and returns None."""
    from zenswarm.runtime.deploy import describe, load_deployment, plan

    dep = load_deployment(deployment_path)
    if machine is None:
        raise ZenswarmError(f"--deployment needs --machine NAME (one of {', '.join(m.name for m in dep.machine)})")
    p = plan(dep, machine, len(scn.initial_positions()))    # a chase is refused for what a coverage run is
    if pursuit:
        from zenswarm.runtime.deploy_pursuit import describe_pursuit, pursuit_plan

        p, describe = pursuit_plan(dep, machine, len(scn.initial_positions())), describe_pursuit
    if dry_run:
        click.echo(json.dumps(p.to_json()) if as_json else "\n".join(describe(p)))
        return None
    if session.insecure:
        raise ZenswarmError("a deployment is secure: drop --insecure (zenswarm credentials init makes the bundles)")
    if session.credentials is None:
        raise ZenswarmError(f"--deployment needs --credentials BUNDLE (machine {machine!r}'s bundle, made by "
                            f"zenswarm credentials init: DIR/bundles/{machine})")
    return dep


def _pursuit_machine(ctx, scenario: Path, deployment_path: Path, machine, dry_run, as_json, session, summary_path,
                     wait_sim_s: float) -> None:
    """``launch PURSUIT --deployment F --machine M``: this machine's part of the chase (bridge/pursuit_machine.py)."""
    import tempfile

    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.signals import wait_for_signal

    scn = load_scenario(scenario)
    dep = _machine_part(scn, deployment_path, machine, dry_run, as_json, session, pursuit=True)
    if dep is None:
        return
    from zenswarm.runtime.deploy_pursuit import pursuit_plan

    p = pursuit_plan(dep, machine, len(scn.initial_positions()))    # pure: what this machine runs
    from zenswarm.bridge.pursuit_launch import Interrupted
    from zenswarm.bridge.pursuit_launch import result_line as chase_line
    from zenswarm.bridge.pursuit_machine import companion_result_line, launch_pursuit_machine

    swarm = session.swarm if "swarm" in session_given(ctx) else scn.network.swarm
    logs = Path(tempfile.mkdtemp(prefix="zenswarm-launch-"))
    try:
        summary = launch_pursuit_machine(scenario, dep, machine, session.credentials, swarm,
                                         wait_for_signal(exit_within_s=None), logs, wait_sim_s)
    except Interrupted as exc:
        click.echo(f"launch: {exc}", err=True)
        raise SystemExit(130) from None
    if summary_path:
        write_summary(summary_path, summary)
    click.echo(chase_line(summary) if p.runs_sim else companion_result_line(summary))
    if summary_path:
        click.echo(f"summary: {summary_path}")
    if summary["interrupted"]:
        raise SystemExit(130)
    if not p.runs_sim and not summary["completed"]:
        raise SystemExit(1)


def write_summary(path: Path, summary: dict) -> None:
    """The summary JSON, replaced atomically: a crash leaves the previous checkpoint, never half a file."""
    from zenswarm.cli.common import to_jsonable
    from zenswarm.core.durable import write_atomic

    write_atomic(path, json.dumps(to_jsonable(summary), indent=1))


@click.command("launch")
@click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--headless", is_flag=True, help="Never open a viewer window.")
@click.option("--viewer", "viewer_flag", is_flag=True, help="Open the Rerun viewer (default only if a display exists and [launch] viewer = 'auto').")
@click.option("--duration", type=float, default=None, help="Sim seconds to run (default: launch.duration_s or control.duration).")
@click.option("--lockstep/--realtime", "lockstep", default=None, help="Clock mode (default: the scenario's sim.mode).")
@click.option("--record", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Save a recording: RUN.mcap every bus message (ROS 2 schemas; zenswarm replay, report), "
                   "else a Rerun view (.rrd).")
@click.option("--summary", "summary_path", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="Write the run summary JSON here.")
@click.option("--quiet", is_flag=True, help="No progress lines.")
@click.option("--single-pursuer", type=int, default=None,
              help="Pursuit scenarios: run the one-pursuer baseline with this pursuer.")
@click.option("--agents-per-process", "agents_per_process", metavar="K|auto", default=None,
              help="Agents per process: 1 (one process per robot), K (hosts of K agents, one Zenoh session "
                   "each), or auto (one host per core). Default: the scenario's runtime.agents_per_process.")
@click.option("--ros2", is_flag=True, help="The swarm in ROS 2 over rmw_zenoh (as [ros2] enabled = true; docs/ros2.md).")
@click.option("--console", "console", is_flag=True,
              help="Serve the web console too, and print its URL with its token (implies --realtime unless told).")
@click.option("--console-port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="The console's HTTP port (0: any free port).")
@click.option("--deployment", "deployment_path", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=None, help="A deployment file (docs/deploy.md): start only --machine's part of the swarm; "
                                 "--credentials is then that machine's bundle.")
@click.option("--machine", default=None, help="With --deployment: this machine's name in the file.")
@click.option("--dry-run", is_flag=True, help="With --deployment: print what this machine would start, start nothing.")
@click.option("--wait-robots", "wait_robots_s", type=float, default=120.0, show_default=True,
              help="With --deployment, on the sim's machine: seconds to wait for every robot before giving up.")
@click.option("--wait-sim", "wait_sim_s", type=float, default=None,
              help="With --deployment, on a machine without the sim: seconds to wait for the sim's clock before "
                   "giving up (default: --wait-robots + 60).")
@json_option
@session_options
@click.pass_context
def launch(ctx, scenario: Path, headless, viewer_flag, duration, lockstep, record, summary_path, quiet,
           single_pursuer, agents_per_process, ros2, console, console_port, deployment_path, machine, dry_run,
           wait_robots_s, wait_sim_s, as_json, session: SessionOptions) -> None:
    """Start simworld, one agent per robot and the hub; supervise; stop everything at the end."""
    from zenswarm.bridge.pursuit_launch import is_pursuit_scenario

    if deployment_path is None and (machine or dry_run):
        raise ZenswarmError("--machine and --dry-run go with --deployment FILE")

    if is_pursuit_scenario(scenario) and deployment_path is not None:   # one machine's part of a chase
        from zenswarm.runtime.deploy_run import SIM_GONE_S

        return _pursuit_machine(ctx, scenario, deployment_path, machine, dry_run, as_json, session, summary_path,
                                wait_robots_s + SIM_GONE_S if wait_sim_s is None else wait_sim_s)
    if is_pursuit_scenario(scenario):  # UAV pursuit: vehicles, bridge, pursuers, evader (bridge/pursuit_launch.py)
        from zenswarm.bridge.pursuit_launch import launch_and_report

        launch_and_report(scenario, single_pursuer, session, summary_path, ctx.find_root().obj or {}, record,
                          viewer_flag and not headless, agents_per_process, console_port if console else None, ros2)
        return
    from zenswarm.agents.user_law import check_scenario_law, is_user_law
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.scenario_ros2 import with_ros2
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.runtime.launch_children import settings_from
    from zenswarm.runtime.launch_supervisor import Launcher

    scn = with_ros2(load_scenario(scenario), ros2)
    if is_user_law(scn.control.law):   # import it and call it once as robot 0: a bad law fails here, in one line
        check_scenario_law(scn, scenario)
    hsi_device = None
    if scn.leader_follower is not None:   # hsi's table: refuse a bad one before anything starts
        from zenswarm.hsi.settings import load_leader_follower

        hsi_device = load_leader_follower(scenario).device
    given = session_given(ctx)
    # the scenario's [network] table is the default; explicit flags win
    if "swarm" not in given:
        session = session.with_(swarm=scn.network.swarm)
    if "endpoint" not in given:
        session = session.with_(endpoint=plain(scn.network.endpoint) if session.insecure else scn.network.endpoint)
    verbose = (ctx.find_root().obj or {}).get("verbose", 0)
    cfg = settings_from(scn, scenario, duration, lockstep, headless, record, summary_path, viewer_flag, verbose,
                        agents_per_process)
    from dataclasses import replace

    cfg = replace(cfg, progress=not quiet, hsi_device=hsi_device, console_port=console_port if console else None,
                  lockstep=cfg.lockstep if not console or lockstep is not None else False)
    if deployment_path is not None:
        deployment = _machine_part(scn, deployment_path, machine, dry_run, as_json, session)
        if deployment is None:
            return

    def checkpoint(summary: dict) -> None:   # a failed checkpoint must not end the run: the next may work
        try:
            write_summary(summary_path, summary)
        except OSError as exc:
            click.echo(f"launch: could not checkpoint the summary to {summary_path}: {exc}", err=True)

    if deployment_path is not None:
        from zenswarm.runtime.deploy_run import MachineLauncher

        summary = MachineLauncher(scn, session, cfg, wait_for_signal(exit_within_s=None), deployment, machine,
                                  session.credentials, wait_robots_s,
                                  checkpoint=checkpoint if summary_path else None, wait_sim_s=wait_sim_s).run()
    else:
        summary = Launcher(scn, session, cfg, wait_for_signal(exit_within_s=None),
                           checkpoint=checkpoint if summary_path else None).run()
    if summary_path:
        write_summary(summary_path, summary)
    click.echo(result_line(summary))
    if summary.get("hsi"):
        from zenswarm.cli.hsi import hsi_result_line

        click.echo(hsi_result_line(summary["hsi"]))
    if summary_path:
        click.echo(f"summary: {summary_path}")
    # SystemExit, not click's Exit: run_cli (standalone_mode=False) drops Exit's code
    if summary["interrupted"]:
        raise SystemExit(130)
    if not summary["completed"]:
        raise SystemExit(1)
