import subprocess
import sys


def zenswarm(*args):
    return subprocess.run([sys.executable, "-m", "zenswarm.cli.main", *args], capture_output=True, text=True)


def test_help_lists_every_command():
    from zenswarm.cli.main import COMMANDS

    out = zenswarm("--help")
    assert out.returncode == 0
    for name in COMMANDS:
        assert f"  {name} " in out.stdout


def test_unknown_command_is_one_line_usage_error():
    out = zenswarm("frobnicate")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [out.stderr.strip()] and "No such command 'frobnicate'" in out.stderr


def test_exit_codes_set_by_a_command_reach_the_shell():
    import click

    from zenswarm.cli.common import run_cli

    @click.group()
    def group():
        pass

    @group.command()
    @click.pass_context
    def fail(ctx):
        ctx.exit(3)

    @group.command()
    def fine():
        return "a value, not an exit code"

    assert run_cli(group, ["fail"]) == 3
    assert run_cli(group, ["fine"]) == 0
