"""What every subcommand shares: JSON output, one-line errors, logging setup, terminal progress.

Usage errors and ``ZenswarmError`` print as ``error: <message>`` on stderr and exit 2; any other
exception is a bug and exits 1 with its traceback. ``-v`` adds the traceback to the first kind too.
"""

from __future__ import annotations

import json
import logging
import math
import sys
import time
import traceback
from pathlib import Path
from typing import Any

import click

from zenswarm.core.errors import ZenswarmError

json_option = click.option("--json", "as_json", is_flag=True, help="Print machine-readable JSON on stdout.")
plot_option = click.option(
    "--plot", type=click.Path(dir_okay=False, writable=True, path_type=Path), default=None,
    help="Write a PNG figure to this path.",
)


def to_jsonable(value: Any) -> Any:
    """numpy arrays and scalars, tuples, dataclasses and msgspec structs to plain JSON values."""
    import numpy as np

    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if hasattr(value, "__struct_fields__"):
        return {f: to_jsonable(getattr(value, f)) for f in value.__struct_fields__}
    if hasattr(value, "__dataclass_fields__"):
        return {f: to_jsonable(getattr(value, f)) for f in value.__dataclass_fields__}
    if isinstance(value, Path):
        return str(value)
    return value


def emit(result: dict, as_json: bool, human: str | None = None) -> None:
    """Print ``result`` as JSON (``--json``) or as the human text (default: indented key: value)."""
    if as_json:
        click.echo(json.dumps(to_jsonable(result)))
        return
    if human is None:
        lines = []
        for key, value in to_jsonable(result).items():
            text = json.dumps(value)
            lines.append(f"{key}: {text if len(text) < 100 else text[:97] + '...'}")
        human = "\n".join(lines)
    click.echo(human)


class Progress:
    """Progress of a long computation, for a person at a terminal.

    The solver calls the instance as its ``progress`` callback, ``progress(done)`` with ``done``
    between 0 and ``total`` (sim seconds, iterations, ...). It draws one line on stderr, redrawn at
    most every ``interval_s`` and erased when the ``with`` block ends, and writes nothing at all
    when stderr is not a terminal: piped output, logs and ``--json`` stdout stay clean.
    """

    WIDTH = 24

    def __init__(self, label: str, total: float, unit: str = "", stream=None, interval_s: float = 0.1):
        self.label, self.total, self.unit, self.interval_s = label, float(total), unit, interval_s
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)()) and self.total > 0
        self._last = -math.inf
        self._drawn = 0

    def __call__(self, done: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self._last < self.interval_s and done < self.total:
            return
        self._last = now
        frac = min(max(done / self.total, 0.0), 1.0)
        filled = int(round(frac * self.WIDTH))
        line = (f"{self.label} [{'#' * filled}{'.' * (self.WIDTH - filled)}] {frac:4.0%}  "
                f"{done:.4g} / {self.total:.4g}{self.unit}")
        self.stream.write("\r" + line.ljust(self._drawn))
        self.stream.flush()
        self._drawn = len(line)

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        if self._drawn:
            self.stream.write("\r" + " " * self._drawn + "\r")
            self.stream.flush()
            self._drawn = 0


def setup_logging(verbose: int) -> None:
    level = logging.WARNING if verbose <= 0 else logging.INFO if verbose == 1 else logging.DEBUG
    logging.basicConfig(level=level, format="%(asctime)s %(name)s %(levelname)s: %(message)s", stream=sys.stderr)


def run_cli(group: click.Group, argv: list[str] | None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    verbose = sum(a.count("v") for a in argv if a.startswith("-") and not a.startswith("--") and set(a[1:]) <= {"v"})
    verbose += argv.count("--verbose")
    setup_logging(verbose)
    try:
        result = group.main(args=argv, prog_name="zenswarm", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.Abort:
        click.echo("aborted", err=True)
        return 130
    except click.exceptions.NoArgsIsHelpError as exc:  # a group without its subcommand: its help, as click shows it
        click.echo(exc.format_message(), err=True)
        return 2
    except click.UsageError as exc:
        hint = f" (try 'zenswarm {exc.ctx.command_path.partition(' ')[2]} --help')".replace("  ", " ") if exc.ctx else ""
        click.echo(f"error: {exc.format_message()}{hint}", err=True)
        return 2
    except click.ClickException as exc:
        click.echo(f"error: {exc.format_message()}", err=True)
        return exc.exit_code if exc.exit_code != 1 else 2
    except ZenswarmError as exc:
        if verbose:
            traceback.print_exc()
        click.echo(f"error: {exc}", err=True)
        return 2
    except KeyboardInterrupt:
        return 130
    # without standalone mode click returns ctx.exit(code)'s code (or the command's return value)
    return result if isinstance(result, int) and not isinstance(result, bool) else 0
