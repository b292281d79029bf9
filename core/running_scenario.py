"""The swarm says what it runs: its scenario file, answered on ``keys.scenario`` by its holder.

simworld holds it, as it holds the density: it answers a query with a ``ScenarioFile`` (the file's
name and TOML text), so the console, the operator's commands and the viewer need no
``--scenario``. A ``--scenario`` given anyway must be the running one: ``first_difference``
names where it is not, in one line.

    >>> first_difference({"agents": {"count": 8}}, {"agents": {"count": 12}})
    'agents.count: 8 != 12'
    >>> first_difference({"density": {"gaussian": [{"sigma": 0.1}]}}, {"density": {"gaussian": [{"sigma": 0.2}]}})
    'density.gaussian[0].sigma: 0.1 != 0.2'
    >>> first_difference({"a": 1}, {"a": 1, "leader_follower": {}})
    'leader_follower: (absent) != {}'
    >>> first_difference({"a": [1, 2]}, {"a": [1]})
    'a: 2 items != 1 items'
    >>> first_difference({"a": {"b": 1.0}}, {"a": {"b": 1}}) is None     # TOML 1.0 and 1 mean the same
    True
"""

from __future__ import annotations

import hashlib
import json
import tempfile
import tomllib
from pathlib import Path

from zenswarm.core import keys, wire
from zenswarm.core.errors import ZenswarmError

TIMEOUT_S = 2.0


def first_difference(given, running, where: str = "") -> str | None:
    """Where two parsed TOML documents first differ, as ``key.path: given != running``, or None."""
    if isinstance(given, dict) and isinstance(running, dict):
        for key in [*given, *(k for k in running if k not in given)]:
            at = f"{where}.{key}" if where else key
            if key not in given or key not in running:
                a, b = (_show(given[key]) if key in given else "(absent)"), (
                    _show(running[key]) if key in running else "(absent)")
                return f"{at}: {a} != {b}"
            found = first_difference(given[key], running[key], at)
            if found:
                return found
        return None
    if isinstance(given, list) and isinstance(running, list):
        for n, (a, b) in enumerate(zip(given, running)):
            found = first_difference(a, b, f"{where}[{n}]")
            if found:
                return found
        if len(given) != len(running):
            return f"{where}: {len(given)} items != {len(running)} items"
        return None
    if given == running and isinstance(given, bool) == isinstance(running, bool):
        return None
    return f"{where}: {_show(given)} != {_show(running)}"


def _show(value) -> str:
    return json.dumps(value, default=str)


def serve(session, swarm: str, path: Path):
    """Declare the queryable that answers with ``path``'s text (read once: what this process runs)."""
    text = Path(path).read_text()
    reply = wire.encode(wire.ScenarioFile(name=Path(path).name, toml=text))
    return session.declare_queryable(keys.scenario(swarm), lambda query: query.reply(keys.scenario(swarm), reply))


def fetch(session, swarm: str, timeout_s: float = TIMEOUT_S) -> wire.ScenarioFile | None:
    """The running scenario, from its holder; None if nobody answers (no holder, or not allowed)."""
    for reply in session.get(keys.scenario(swarm), timeout=timeout_s):
        if reply.ok is not None:
            msg = wire.decode(reply.ok.payload, wire.ScenarioFile)
            if msg is not None:
                return msg
    return None


def resolve(running: wire.ScenarioFile | None, given: Path | None, swarm: str) -> Path:
    """The scenario file to read: the running one (written to a file of its name under the temp
    folder), after checking that ``given``, if any, is the same. With no holder answering, the
    given file, or a ``ZenswarmError`` asking for one."""
    if running is None:
        if given is None:
            raise ZenswarmError(f"swarm '{swarm}' does not say which scenario it runs (its simworld answers no "
                                f"scenario query): pass --scenario FILE")
        return given
    try:
        theirs = tomllib.loads(running.toml)
    except tomllib.TOMLDecodeError as exc:
        raise ZenswarmError(f"swarm '{swarm}' publishes a scenario that is not TOML: {exc}") from None
    if given is not None:
        try:
            ours = tomllib.loads(Path(given).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise ZenswarmError(f"--scenario {given}: {exc}") from None
        found = first_difference(ours, theirs)
        if found:
            raise ZenswarmError(f"--scenario {given} differs from the running swarm's scenario at {found}")
        return given
    digest = hashlib.sha256(running.toml.encode()).hexdigest()[:12]
    folder = Path(tempfile.gettempdir()) / f"zenswarm-scenario-{digest}"
    folder.mkdir(exist_ok=True)
    path = folder / (Path(running.name).name or "scenario.toml")
    if not path.exists() or path.read_text() != running.toml:
        path.write_text(running.toml)
    return path
