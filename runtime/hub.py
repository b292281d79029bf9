"""The embedded Zenoh hub: a router-mode session on loopback and nothing else.

The launcher runs it as a child (``python -m zenswarm.runtime.hub --endpoint tcp/127.0.0.1:7447``)
so that it can watch it and restart it: clients reconnect by themselves. Kept apart from simworld
so that a crashing simulator does not take the network down with it.
"""

from __future__ import annotations

import json
import logging
import os
import threading
from pathlib import Path

import click

from zenswarm.core import keys
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session, session_options
from zenswarm.core.signals import wait_for_signal

log = logging.getLogger(__name__)
#: how long a closing router may take before the process exits anyway
CLOSE_TIMEOUT_S = 3.0


def run_hub(opts: SessionOptions, stop: threading.Event, acl: dict | None = None) -> None:
    session = open_session(opts, role="hub", acl=acl)
    try:
        token = session.liveliness().declare_token(keys.alive(opts.swarm, "hub", "0"))
        beat = HealthBeat(session, opts, "hub").start()
        how = "plain tcp, no access control" if opts.insecure else "mutual TLS, default-deny access control"
        print(f"hub listening on {', '.join(opts.listen or (opts.endpoint,))} ({how})", flush=True)
        while not stop.wait(0.5):
            pass
        beat.close()
        token.undeclare()
    finally:
        _close_or_exit(session)


def _close_or_exit(session) -> None:
    """Close the router session, but never let a hung close keep the hub alive: it holds the
    endpoint's port, and a hub left behind (seen after a SIGKILLed launcher, when its clients die
    at the same moment) would be joined by the next launch as if it were its own."""
    closer = threading.Thread(target=session.close, daemon=True)
    closer.start()
    closer.join(CLOSE_TIMEOUT_S)
    if closer.is_alive():
        log.warning("hub: session close did not finish in %.0f s; exiting anyway", CLOSE_TIMEOUT_S)
        os._exit(0)


@click.command()
@click.option("--acl", "acl_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="The access control to enforce (JSON; a deployment's router) instead of the one built from "
                   "the identities beside its own.")
@session_options
def main(acl_path: Path | None, session: SessionOptions) -> None:
    """Host a router-mode Zenoh session until SIGTERM/SIGINT."""
    acl = json.loads(acl_path.read_text()) if acl_path else None
    run_hub(session.as_identity("hub"), wait_for_signal(), acl)


if __name__ == "__main__":
    from zenswarm.cli.common import run_cli

    raise SystemExit(run_cli(main, None))
