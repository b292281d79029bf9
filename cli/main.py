"""The ``zenswarm`` command: a click group whose subcommands load on first use.

Each subcommand group lives in its own module under ``zenswarm.cli`` and is imported only when it
is invoked, so that ``zenswarm agent`` (started 50 times at once by the launcher) does not pay for
matplotlib or the game solvers.
"""

from __future__ import annotations

import importlib

import click

from zenswarm.cli.common import run_cli
from zenswarm.core.session import with_session_params

#: subcommand -> (module, attribute, one-line help). Keep in alphabetical order within each part.
COMMANDS: dict[str, tuple[str, str, str]] = {
    # pure libraries
    "coverage": ("zenswarm.cli.coverage", "coverage", "Time-varying-density coverage: cells, runs, benchmark."),
    "games": ("zenswarm.cli.games", "games", "Pursuit-evasion games: SPDG, relay, ZVD, flow-field barriers."),
    "reach": ("zenswarm.cli.reach", "reach", "Level-set reachability pursuit in dynamic flows."),
    "control": ("zenswarm.cli.control", "control", "Game-theoretic trajectory optimisation: GT-DDP, FBSDE."),
    "hsi": ("zenswarm.cli.hsi", "hsi", "Human-swarm interaction: manipulability, haptic force, achievability."),
    # processes
    "launch": ("zenswarm.cli.launch", "launch", "Start, supervise and stop a whole scenario."),
    "sim": ("zenswarm.cli.sim", "sim", "Run the simulated world (pymunk, mocap, clock, MAVLink vehicles)."),
    "agent": ("zenswarm.cli.agent", "agent", "Run one robot or UAV agent process."),
    "host": ("zenswarm.cli.host", "host", "Run K robots' agents in one process over one Zenoh session."),
    "bridge": ("zenswarm.cli.bridge", "bridge", "MAVLink <-> Zenoh bridge, one link per UAV."),
    "operator": ("zenswarm.cli.operator", "operator", "Operator console and one-shot commands."),
    "console": ("zenswarm.cli.console", "console", "Web console: live map, density edits, leader stick."),
    "record": ("zenswarm.cli.record", "record", "Record every bus message of a swarm to MCAP (ROS 2 schemas)."),
    "replay": ("zenswarm.cli.replay", "replay", "Publish an MCAP recording back onto a swarm's bus."),
    "viz": ("zenswarm.cli.viz", "viz", "Live Rerun view of a running swarm."),
    "report": ("zenswarm.cli.report", "report", "Static figure from a run summary."),
    "credentials": ("zenswarm.cli.credentials", "credentials", "A deployment's CA, identities and per-machine bundles."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx):
        return list(COMMANDS)

    def get_command(self, ctx, name):
        if name not in COMMANDS:
            return None
        module_name, attribute, _ = COMMANDS[name]
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:
                raise
            return _unavailable(name)
        return getattr(module, attribute)

    def format_commands(self, ctx, formatter):
        rows = [(name, help_) for name, (_, _, help_) in COMMANDS.items()]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


def _unavailable(name: str) -> click.Command:
    @click.command(name, help=f"({name} is not built yet)", context_settings={"ignore_unknown_options": True})
    @click.argument("args", nargs=-1, type=click.UNPROCESSED)
    def command(args):
        raise click.ClickException(f"'zenswarm {name}' is not available in this build")

    return command


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.option("-v", "--verbose", count=True, help="More logging; -v also shows tracebacks on errors.")
@with_session_params   # `zenswarm --swarm lab console`: read by the command that opens the session
@click.version_option(package_name="zenswarm")
@click.pass_context
def cli(ctx: click.Context, verbose: int) -> None:
    """zenswarm: robot-swarm middleware over Zenoh."""
    ctx.ensure_object(dict)
    ctx.obj["verbose"] = verbose


def main(argv: list[str] | None = None) -> int:
    return run_cli(cli, argv)


if __name__ == "__main__":
    raise SystemExit(main())
