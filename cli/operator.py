"""``zenswarm operator``: the operator's console, and the same commands one-shot from the shell.

    zenswarm operator density add NAME --mean X,Y --sigma S --weight W [--velocity VX,VY]
    zenswarm operator density move NAME --to X,Y --over SECONDS
    zenswarm operator density weight NAME --weight W
    zenswarm operator density remove NAME
    zenswarm operator density list
    zenswarm operator status
    zenswarm operator play TIMELINE.toml
    zenswarm operator haptic               (leader-follower: M~, force and best push as felt)
    zenswarm operator                      (interactive console: help, history, tab completion)
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from zenswarm.cli.common import emit, json_option, to_jsonable
from zenswarm.core.session import SessionGroup, session_from, session_given, with_session_params


def operator_client(ctx: click.Context):
    """The command line's one ``OperatorClient``, made at first use: the session options may follow
    the subcommand, so they are all known only when the subcommand runs."""
    from zenswarm.operator.client import OperatorClient

    root = ctx.find_root()
    obj = root.ensure_object(dict)
    if "client" not in obj:
        obj["client"] = OperatorClient(session_from(ctx).as_identity("operator"))
        root.call_on_close(obj["client"].close)
    elif session_given(ctx):    # a line of the interactive console, or of a timeline: its session is open
        from zenswarm.core.errors import ZenswarmError

        raise ZenswarmError("session options go on the 'zenswarm operator' command line; this console's session "
                            "is open already")
    return obj["client"]


def _send(ctx, edit, as_json: bool) -> None:
    from zenswarm.core.errors import ZenswarmError

    reply = operator_client(ctx).edit(edit)
    if not reply.ok:
        raise ZenswarmError(f"refused: {reply.message}")
    emit({"ok": True, "version": reply.version, "t_effective_s": reply.t_effective_s, "message": reply.message},
         as_json, human=f"ok: {reply.message}")


@click.group("density")
def density() -> None:
    """Edit or list the shared density (applied by every agent at the same sim time)."""


@density.command("add")
@click.argument("name")
@click.option("--mean", required=True, help="X,Y in metres.")
@click.option("--sigma", type=float, required=True, help="Standard deviation (m), > 0.")
@click.option("--weight", type=float, default=1.0, show_default=True)
@click.option("--velocity", default=None, help="VX,VY in m/s (the mean moves from now on).")
@json_option
@click.pass_context
def density_add(ctx, name, mean, sigma, weight, velocity, as_json) -> None:
    """Add a Gaussian component."""
    from zenswarm.operator.edits import add_edit, parse_point

    vel = parse_point(velocity, "--velocity") if velocity is not None else None
    _send(ctx, add_edit(name, parse_point(mean, "--mean"), sigma, weight, vel), as_json)


@density.command("move")
@click.argument("name")
@click.option("--to", "to", required=True, help="X,Y target of the mean.")
@click.option("--over", "over", type=float, required=True, help="Seconds of sim time to get there.")
@json_option
@click.pass_context
def density_move(ctx, name, to, over, as_json) -> None:
    """Move a component's mean to X,Y over S seconds (keyframes from its mean now)."""
    from zenswarm.operator.edits import move_edit, parse_point

    _send(ctx, move_edit(name, parse_point(to, "--to"), over), as_json)


@density.command("weight")
@click.argument("name")
@click.option("--weight", type=float, required=True, help="The new constant weight, >= 0 (motion kept).")
@json_option
@click.pass_context
def density_weight(ctx, name, weight, as_json) -> None:
    """Give a component a new weight."""
    from zenswarm.operator.edits import weight_edit

    _send(ctx, weight_edit(name, weight), as_json)


@density.command("remove")
@click.argument("name")
@json_option
@click.pass_context
def density_remove(ctx, name, as_json) -> None:
    """Remove a component."""
    from zenswarm.operator.edits import remove_edit

    _send(ctx, remove_edit(name), as_json)


@density.command("list")
@json_option
@click.pass_context
def density_list(ctx, as_json) -> None:
    """Show the density in force now."""
    from zenswarm.operator.edits import describe

    state, d, t = operator_client(ctx).density()
    emit({"version": state.version, "t_s": t, "density": state.density}, as_json,
         human="\n".join([f"density v{state.version} at t = {t:.2f} s", *describe(d, t)]))


@click.command("status")
@click.option("--listen", "listen_s", type=float, default=1.5, show_default=True, help="Seconds to listen for stats.")
@json_option
@click.pass_context
def status(ctx, listen_s, as_json) -> None:
    """The fleet's health (one row per process: machine, role, ids, identity, rate, age p99, drops,
    restarts, link, clock offset, state), then each agent's control rate and message ages."""
    s = operator_client(ctx).status(listen_s)
    if as_json:
        click.echo(json.dumps(to_jsonable(s)))
        return
    t = s["t_s"]
    from zenswarm.operator.health import clock_notes, table_text

    lines = [f"t = {t:.2f} s" if t is not None else "no sim clock heard",
             "alive: " + ", ".join(f"{k} {len(v)}" for k, v in sorted(s["alive"].items())), "",
             table_text(s["processes"]), *clock_notes(s["processes"]), ""]
    lines.append(f"{'id':>4} {'rate Hz':>8} {'age p50 ms':>11} {'age p99 ms':>11} {'dropped':>8}  neighbours")
    for i, a in s["agents"].items():
        lines.append(f"{i:>4} {a['rate_hz']:8.1f} {a['age_p50_ms']:11.2f} {a['age_p99_ms']:11.2f} "
                     f"{a['dropped_malformed']:8d}  {a['neighbors']}")
    click.echo("\n".join(lines))


@click.command("play")
@click.argument("timeline", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.pass_context
def play(ctx, timeline: Path) -> None:
    """Run a scripted timeline of operator commands at given sim times."""
    import shlex

    from zenswarm.operator.timeline import load_timeline

    client = operator_client(ctx)
    for step in load_timeline(timeline):
        client.wait_until(step.at)
        click.echo(f"t = {client.t:.2f} s: {step.do}")
        repl_group.main(args=shlex.split(step.do), prog_name="", obj=ctx.find_root().obj, standalone_mode=False)


@click.group("repl", context_settings={"help_option_names": ["-h", "--help"]})
def repl_group() -> None:
    """Commands of the operator console."""


for _cmd in (density, status, play):
    repl_group.add_command(_cmd)


@click.group("operator", cls=SessionGroup, invoke_without_command=True,
             context_settings={"help_option_names": ["-h", "--help"]})
@with_session_params
@click.pass_context
def operator(ctx: click.Context) -> None:
    """Operator console (no subcommand) and one-shot commands; the session options go before or
    after the subcommand."""
    if ctx.invoked_subcommand is None:
        from zenswarm.operator.console import Console

        operator_client(ctx)
        Console(repl_group, ctx.find_root().obj).cmdloop()


for _cmd in (density, status, play):
    operator.add_command(_cmd)

from zenswarm.cli.hsi import haptic_status  # noqa: E402  (hsi: the haptic feedback, live)

operator.add_command(haptic_status)
repl_group.add_command(haptic_status)
