"""Session options where people type them (issue 23, item 2): after the subcommand as well as
before it, on every command that opens a session, and listed once by its ``--help``.

Each command line below carries a swarm name that no session may use; the one-line refusal of
that name proves the option reached the command from where it was typed (an option dropped or
not accepted there gives another error, or none).
"""

from __future__ import annotations

import pytest

from zenswarm.cli.main import COMMANDS, cli, main

S = "scenarios/coverage.toml"
BAD = "no/such"
REFUSAL = f"error: swarm name must be 1-64 of [A-Za-z0-9_-], got '{BAD}'"

#: every command that takes the session options, with arguments it needs to reach its session
COMMAND_LINES: dict[tuple[str, ...], list[str]] = {
    ("launch",): [S],
    ("sim",): [S],
    ("agent",): ["--id", "0", "--scenario", S],
    ("host",): ["--ids", "0-1", "--scenario", S],
    ("bridge",): ["scenarios/pursuit_wind.toml"],
    ("console",): [],
    ("viz",): [],
    ("record",): ["run.mcap"],
    ("replay",): ["README.md"],          # any existing file: the session options are refused before it is read
    ("hsi",): [],
    ("hsi", "feedback"): ["scenarios/leader_follower.toml"],
    ("hsi", "device"): ["scenarios/leader_follower.toml"],
    ("operator",): [],
    ("operator", "density"): [],
    ("operator", "density", "add"): ["hot", "--mean", "1,1", "--sigma", "0.1"],
    ("operator", "density", "move"): ["hot", "--to", "0.5,0.5", "--over", "1"],
    ("operator", "density", "weight"): ["hot", "--weight", "2"],
    ("operator", "density", "remove"): ["hot"],
    ("operator", "density", "list"): [],
    ("operator", "status"): [],
    ("operator", "play"): ["examples/spread.toml"],
    ("operator", "haptic"): [],
}
GROUPS = {("operator",), ("operator", "density"), ("hsi",)}


def _walk(command, path=()):
    import click

    ctx = click.Context(command)
    if any(p.name == "swarm" for p in command.params):
        yield path
    if isinstance(command, click.Group):
        for name in command.list_commands(ctx):
            yield from _walk(command.get_command(ctx, name), (*path, name))


def test_every_command_with_a_session_is_listed_here():
    found = {p for p in _walk(cli) if p and p[0] in COMMANDS}
    assert found == set(COMMAND_LINES)


@pytest.mark.parametrize("path", [p for p in COMMAND_LINES if p not in GROUPS], ids=" ".join)
def test_after_the_subcommand(path, capsys):
    assert main([*path, *COMMAND_LINES[path], "--swarm", BAD]) == 2
    assert capsys.readouterr().err.strip() == REFUSAL


@pytest.mark.parametrize("path", sorted(p for p in COMMAND_LINES if len(p) == 3 and p[0] == "operator"), ids=" ".join)
def test_before_the_subcommand_at_each_level(path, capsys):
    for cut in (1, 2):
        assert main([*path[:cut], "--swarm", BAD, *path[cut:], *COMMAND_LINES[path]]) == 2
        assert capsys.readouterr().err.strip() == REFUSAL


@pytest.mark.parametrize("path", [p for p in COMMAND_LINES if p not in GROUPS], ids=" ".join)
def test_before_every_command_and_between_hsi_and_its_subcommand(path, capsys):
    assert main(["--swarm", BAD, *path, *COMMAND_LINES[path]]) == 2
    assert capsys.readouterr().err.strip() == REFUSAL
    if path[0] == "hsi":
        assert main(["hsi", "--swarm", BAD, *path[1:], *COMMAND_LINES[path]]) == 2
        assert capsys.readouterr().err.strip() == REFUSAL


def test_a_later_option_wins_and_contradictions_span_levels(capsys):
    assert main(["operator", "--swarm", BAD, "density", "list", "--swarm", "ok-name", "--insecure",
                 "--credentials", "/nowhere/operator"]) == 2
    assert capsys.readouterr().err.strip() == "error: --insecure and --credentials contradict each other: pick one"
    assert main(["operator", "--swarm", "ok", "status", "--swarm", BAD]) == 2
    assert capsys.readouterr().err.strip() == REFUSAL


@pytest.mark.parametrize("path", sorted(COMMAND_LINES), ids=" ".join)
def test_help_lists_each_session_option_once(path, capsys):
    assert main([*path, "--help"]) == 0
    out = capsys.readouterr().out.partition("\nOptions:\n")[2]
    for flag in ("--swarm", "--endpoint", "--mode", "--connect", "--zenoh-config", "--zenoh-cfg", "--credentials",
                 "--insecure"):
        assert sum(line.split()[0] == flag for line in out.splitlines() if line.strip()) == 1, (flag, out)
    # status and haptic keep their own --listen SECONDS; the endpoint option goes before them
    assert sum(line.split()[0] == "--listen" for line in out.splitlines() if line.strip()) == 1, out


def test_inside_the_interactive_console_they_are_refused_not_ignored():
    from zenswarm.cli.operator import repl_group
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.session import SessionOptions
    from zenswarm.operator.client import OperatorClient

    obj = {"client": OperatorClient(SessionOptions(insecure=True))}     # lazy: opens nothing until used
    with pytest.raises(ZenswarmError, match="session options go on the 'zenswarm operator' command line"):
        repl_group.main(args=["density", "list", "--swarm", "other"], prog_name="", obj=obj, standalone_mode=False)
