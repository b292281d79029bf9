"""The interactive operator console: the one-shot commands at a prompt, with help, history and
tab completion (``cmd`` + ``readline``). History is kept in ``~/.zenswarm_history``."""

from __future__ import annotations

import cmd
import shlex
from pathlib import Path

import click

HISTORY = Path.home() / ".zenswarm_history"
WORDS = {"density": ["add", "move", "weight", "remove", "list"], "status": [], "play": []}


class Console(cmd.Cmd):
    intro = "zenswarm operator console: 'help' lists commands, Tab completes, Ctrl-D quits."
    prompt = "zenswarm> "

    def __init__(self, group: click.Group, obj: dict):
        super().__init__()
        self.group, self.obj = group, obj
        try:
            import readline

            readline.set_history_length(1000)
            if HISTORY.exists():
                readline.read_history_file(HISTORY)
        except (ImportError, OSError):
            pass

    def run_line(self, line: str) -> None:
        from zenswarm.core.errors import ZenswarmError

        try:
            self.group.main(args=shlex.split(line), prog_name="", obj=self.obj, standalone_mode=False)
        except click.exceptions.Exit:
            pass
        except click.exceptions.NoArgsIsHelpError as exc:  # 'density' alone: its help, not an error
            print(exc.format_message())
        except (click.ClickException, ZenswarmError, ValueError) as exc:
            msg = exc.format_message() if isinstance(exc, click.ClickException) else str(exc)
            print(f"error: {msg}")

    def default(self, line: str) -> None:
        self.run_line(line)

    def do_density(self, arg: str) -> None:
        """density add NAME --mean X,Y --sigma S [--weight W] [--velocity VX,VY] | move NAME --to X,Y --over S
        | weight NAME --weight W | remove NAME | list"""
        self.run_line("density " + arg)

    def do_status(self, arg: str) -> None:
        """status: live agents, their control rates and message ages."""
        self.run_line("status " + arg)

    def do_play(self, arg: str) -> None:
        """play TIMELINE.toml: run a scripted density timeline."""
        self.run_line("play " + arg)

    def do_quit(self, arg: str) -> bool:
        """quit the console."""
        return True

    do_EOF = do_quit

    def complete_density(self, text, line, begidx, endidx):
        words = line.split()
        if len(words) <= 2 and not (len(words) == 2 and line.endswith(" ")):
            return [w for w in WORDS["density"] if w.startswith(text)]
        if len(words) in (2, 3) and words[1] in ("move", "weight", "remove"):
            try:
                _, d, _ = self.obj["client"].density()
                return [c.name for c in d.components if c.name.startswith(text)]
            except Exception:  # noqa: BLE001 - completion must never raise
                return []
        return []

    def emptyline(self) -> bool:
        return False

    def postloop(self) -> None:
        try:
            import readline

            readline.write_history_file(HISTORY)
        except (ImportError, OSError):
            pass
