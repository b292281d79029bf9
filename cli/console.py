"""``zenswarm console``: the operator's web console for a running swarm.

    zenswarm console [--port 8765] [--host 127.0.0.1] [--scenario FILE] [--rate 5] [--name NAME] [session options]
    zenswarm console --replay RUN.json|RUN.mcap [--port 8765] [--host 127.0.0.1]

Serves the page on loopback by default and prints its URL with this run's token (every API call
needs it). The swarm says which scenario it runs (``core/running_scenario.py``): its domain and
what kind of run it is (coverage, leader-follower, pursuit); the swarm itself is joined as an
operator client. ``--name`` is how the other consoles' edit logs name this one's edits (with the
session's identity); ``--replay`` opens a run's launch summary or MCAP recording instead of a
running swarm (``operator/web/replay.py``).
"""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("console")
@click.option("--port", type=click.IntRange(0, 65535), default=8765, show_default=True,
              help="HTTP port (0: any free port).")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address to serve on (loopback by default; the token is required anyway).")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="The running scenario [default: the one the swarm says it runs; given, it must be that one].")
@click.option("--rate", "rate_hz", type=click.FloatRange(0.5, 30), default=5.0, show_default=True,
              help="Scene updates per second (cells, heat map) sent to the page.")
@click.option("--name", default=None, help="This console's name on its edits, beside the identity [default: user@host].")
@click.option("--replay", "recording", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Open a recorded run (launch --summary RUN.json or --record RUN.mcap) instead of a running swarm.")
@session_options
def console(port, host, scenario, rate_hz, name, recording, session: SessionOptions) -> None:
    """Web console: live map, click to add a density, drag to move it, drive a leader, watch a chase."""
    import threading

    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.operator.client import OperatorClient
    from zenswarm.operator.web.live import Live, World
    from zenswarm.operator.web.server import ConsoleServer, new_token

    stop = wait_for_signal()
    client = None if recording is not None else OperatorClient(session.as_identity("operator"), name)
    try:
        if recording is not None:
            from zenswarm.operator.web.replay import Replay

            live = Replay.open(recording)
            world = live.world
        else:
            world = World.from_scenario(client.scenario(scenario))
            live = Live(client, world, rate_hz=rate_hz)
        server = ConsoleServer((host, port), live, new_token())
    except OSError as exc:
        if client is not None:
            client.close()
        raise ZenswarmError(f"console: cannot serve on {host}:{port}: {exc.strerror}") from None
    except BaseException:
        if client is not None:
            client.close()
        raise
    serving = None
    try:
        live.start()
        serving = threading.Thread(target=server.serve_forever, name="console-http", daemon=True)
        serving.start()
        what = f"replay of {recording}" if recording is not None else f"swarm '{session.swarm}'"
        click.echo(f"console: {world.kind} view of {what} at {server.url()}", err=False)
        stop.wait()
    finally:
        if serving is not None:     # shutdown() waits for serve_forever: never call it if that never ran
            server.shutdown()
        server.server_close()
        live.close()
        if client is not None:
            client.close()
