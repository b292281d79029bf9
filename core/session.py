"""One way for every zenswarm process to open Zenoh: an embedded router hub and clients.

Default (one machine, nothing to install): one process, the *hub* (the launcher's hub child, or
``zenswarm sim`` run alone), opens a Zenoh session in router mode listening on
``tcp/127.0.0.1:7447``; every other process is a client connecting to it. Multicast scouting is off
(nothing leaves loopback unless you ask). Measured with zenoh 1.10 on 2 cores: 60 processes at
20 Hz through such a hub, p50 7.9 ms / p99 42 ms message age; a gossip peer mesh saturates from
about 30 processes.

Multi-host deployments use ordinary Zenoh configuration: ``--zenoh-config FILE`` is read first,
then ``--mode``, ``--connect``, ``--listen`` and ``--zenoh-cfg KEY:JSON5`` override it.

    >>> conf = config_dict(SessionOptions(), role="hub")
    >>> conf["mode"], conf["listen/endpoints"], conf["scouting/multicast/enabled"]
    ('router', ['tcp/127.0.0.1:7447'], False)
    >>> config_dict(SessionOptions(), role="client")["connect/endpoints"]
    ['tcp/127.0.0.1:7447']
    >>> opts = SessionOptions(connect=("tcp/10.0.0.2:7447",), mode="peer")
    >>> d = config_dict(opts, role="client"); d["mode"], d["connect/endpoints"]
    ('peer', ['tcp/10.0.0.2:7447'])
    >>> config_dict(SessionOptions(endpoint="tcp/127.0.0.1:7500"), role="hub")["listen/endpoints"]
    ['tcp/127.0.0.1:7500']
"""

from __future__ import annotations

import functools
import json
import logging
import time
from dataclasses import dataclass, replace
from pathlib import Path

import click

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.keys import check_swarm

log = logging.getLogger(__name__)

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
DEFAULT_SWARM = "default"
MODES = ("router", "peer", "client")


@dataclass(frozen=True)
class SessionOptions:
    """How to reach the Zenoh network; ``endpoint`` is the embedded hub's address."""

    swarm: str = DEFAULT_SWARM
    endpoint: str = DEFAULT_ENDPOINT
    mode: str | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    zenoh_config: Path | None = None
    zenoh_cfg: tuple[str, ...] = ()

    def to_args(self) -> list[str]:
        """The command-line flags that reproduce these options (for the launcher's children)."""
        args = ["--swarm", self.swarm, "--endpoint", self.endpoint]
        if self.mode:
            args += ["--mode", self.mode]
        for e in self.connect:
            args += ["--connect", e]
        for e in self.listen:
            args += ["--listen", e]
        if self.zenoh_config:
            args += ["--zenoh-config", str(self.zenoh_config)]
        for c in self.zenoh_cfg:
            args += ["--zenoh-cfg", c]
        return args

    def with_(self, **changes) -> SessionOptions:
        return replace(self, **changes)


def config_dict(opts: SessionOptions, role: str) -> dict:
    """The configuration overrides (key path -> value) for ``role`` 'hub' or 'client'."""
    if role not in ("hub", "client"):
        raise ZenswarmError(f"session role must be 'hub' or 'client', got {role!r}")
    if opts.mode is not None and opts.mode not in MODES:
        raise ZenswarmError(f"--mode must be one of {', '.join(MODES)}, got {opts.mode!r}")
    out: dict = {"scouting/multicast/enabled": False}
    if opts.zenoh_config is None:  # embedded default, unless a file says otherwise
        # no shared-memory transport: messages are ~100 bytes over loopback TCP, and its timer thread
        # and per-message checks cost each of 50 processes ~0.1 % of a core (docs/runtime.md)
        out["transport/shared_memory/enabled"] = False
        if role == "hub":
            out["mode"] = "router"
            out["listen/endpoints"] = [opts.endpoint]
        else:
            out["mode"] = "client"
            out["connect/endpoints"] = [opts.endpoint]
    if opts.mode:
        out["mode"] = opts.mode
    if opts.connect:
        out["connect/endpoints"] = list(opts.connect)
    if opts.listen:
        out["listen/endpoints"] = list(opts.listen)
    if out.get("mode") in ("peer", "router") and "listen/endpoints" not in out and opts.zenoh_config is None:
        out["listen/endpoints"] = ["tcp/127.0.0.1:0"]  # peers listen on all interfaces otherwise
    return out


def zenoh_config(opts: SessionOptions, role: str):
    import zenoh

    conf = zenoh.Config.from_file(str(opts.zenoh_config)) if opts.zenoh_config else zenoh.Config()
    for key, value in config_dict(opts, role).items():
        conf.insert_json5(key, json.dumps(value))
    for item in opts.zenoh_cfg:
        key, sep, value = item.partition(":")
        if not sep:
            raise ZenswarmError(f"--zenoh-cfg expects KEY:JSON5, got {item!r}")
        try:
            conf.insert_json5(key, value)
        except Exception as exc:  # noqa: BLE001 - zenoh.ZError
            raise ZenswarmError(f"--zenoh-cfg {item!r}: {exc}") from None
    return conf


def open_session(opts: SessionOptions, role: str = "client", wait_s: float = 30.0):
    """Open a Zenoh session; a client retries until the hub answers or ``wait_s`` passes.

    Clients reconnect by themselves if the hub restarts (measured: about 1 s gap).
    """
    import zenoh

    # zenoh logs only to stdout, where --json output and the processes' JSON summaries are contracts
    # (under load an ERROR line "Received Data for unknown expr_id" landed inside `operator --json`):
    # its log is opt-in, with RUST_LOG=error (or warn, debug) set
    zenoh.try_init_log_from_env()
    deadline = time.monotonic() + wait_s
    delay = 0.05
    while True:
        try:
            return zenoh.open(zenoh_config(opts, role))
        except zenoh.ZError as exc:
            if role == "hub" or time.monotonic() > deadline:
                where = opts.endpoint if role == "hub" else ", ".join(opts.connect or (opts.endpoint,))
                raise ZenswarmError(f"cannot open Zenoh session ({role}) on {where}: {exc}".split(" at /")[0]) from None
            time.sleep(delay)
            delay = min(delay * 2, 0.5)


def session_options(command):
    """Click decorator adding the shared options; the command receives ``session: SessionOptions``."""

    @click.option("--swarm", default=DEFAULT_SWARM, show_default=True, help="Swarm name (key prefix).")
    @click.option("--endpoint", default=DEFAULT_ENDPOINT, show_default=True,
                  help="The embedded hub's endpoint (hub listens, clients connect).")
    @click.option("--mode", type=click.Choice(MODES), default=None, help="Zenoh session mode override.")
    @click.option("--connect", multiple=True, metavar="ENDPOINT", help="Endpoint to connect to (repeatable).")
    @click.option("--listen", multiple=True, metavar="ENDPOINT", help="Endpoint to listen on (repeatable).")
    @click.option("--zenoh-config", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
                  help="A Zenoh JSON5 configuration file, read first.")
    @click.option("--zenoh-cfg", multiple=True, metavar="KEY:JSON5", help="One Zenoh config override.")
    @functools.wraps(command)
    def wrapper(*args, swarm, endpoint, mode, connect, listen, zenoh_config, zenoh_cfg, **kwargs):
        opts = SessionOptions(check_swarm(swarm), endpoint, mode, tuple(connect), tuple(listen),
                              zenoh_config, tuple(zenoh_cfg))
        return command(*args, session=opts, **kwargs)

    return wrapper


def free_port() -> int:
    """A currently free TCP port on loopback (tests and second launches)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_in_use(endpoint: str) -> bool:
    """True if something already listens on a ``tcp/HOST:PORT`` endpoint."""
    import socket

    host, _, port = endpoint.removeprefix("tcp/").rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=0.3):
            return True
    except (OSError, ValueError):
        return False
