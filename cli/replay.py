"""``zenswarm replay RUN.mcap``: a recorded run back onto a swarm's bus, for the console, the viewer
and ROS 2 tools to watch (runtime/replay.py).

Onto a running hub it connects as the ``replay`` identity (the secure default; it may publish on
every key of the swarm); with no hub on the endpoint it hosts one, as ``zenswarm sim`` does alone.
It refuses a swarm whose simworld is alive: two sources of truth would fight over every key.
"""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("replay")
@click.argument("recording", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--speed", type=float, default=1.0, show_default=True, help="Replay speed (2: twice as fast).")
@click.option("--from", "from_s", type=float, default=None, metavar="T",
              help="Start T seconds after the recording's first message.")
@click.option("--to", "to_s", type=float, default=None, metavar="T",
              help="Stop T seconds after the recording's first message.")
@session_options
@click.pass_context
def replay(ctx, recording: Path, speed: float, from_s, to_s, session: SessionOptions) -> None:
    """Publish RECORDING's messages on their original keys, paced by their recorded times."""
    from zenswarm.cli.common import Progress
    from zenswarm.core import keys
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.session import open_session, port_in_use
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.runtime import records
    from zenswarm.runtime.replay import SETTLE_S, Publishers
    from zenswarm.runtime.replay import replay as run_replay

    if not speed > 0:
        raise ZenswarmError(f"--speed must be > 0, got {speed:g}")
    if from_s is not None and to_s is not None and to_s < from_s:
        raise ZenswarmError(f"--to {to_s:g} is before --from {from_s:g}")
    meta = records.read_metadata(recording)
    recorded = meta.get("swarm")
    if recorded and ctx.get_parameter_source("swarm").name == "DEFAULT":
        session = session.with_(swarm=recorded)
    elif recorded and recorded != session.swarm:
        raise ZenswarmError(f"{recording} is a run of swarm '{recorded}' and its keys name it: pass --swarm "
                            f"{recorded} (or leave --swarm out)")
    first_ns, last_ns, count = records.span_ns(recording)
    if count == 0:
        raise ZenswarmError(f"{recording} holds no messages")
    host = not (session.connect or session.mode or session.zenoh_config) and not port_in_use(session.endpoint)
    if host and not session.insecure and session.credentials is None:
        from zenswarm.runtime.credentials import ensure_swarm_credentials

        folder, _ = ensure_swarm_credentials(session.swarm, [[i] for i in range(int(meta.get("robots", 0)))])
        session = session.with_(credentials=folder / "hub")
    s = open_session(session.as_identity("hub" if host else "replay"), role="hub" if host else "client")
    stop = wait_for_signal()
    try:
        if any(r.ok is not None for r in s.liveliness().get(keys.alive(session.swarm, "sim"), timeout=1.0)):
            raise ZenswarmError(f"swarm '{session.swarm}' is live (its simworld answers): replay onto a swarm "
                                f"with no simworld, e.g. --swarm NAME of its own, or stop the run")
        token = s.liveliness().declare_token(keys.alive(session.swarm, "replay", "0"))
        publishers = Publishers(s, records.channels(recording))     # ROS 2 topics' tokens before any sample
        where = f"hosting the hub on {session.endpoint}" if host else f"on {session.endpoint}"
        click.echo(f"replay: {count} messages, {(last_ns - first_ns) / 1e9:.1f} s of swarm '{session.swarm}' "
                   f"{where}, speed {speed:g}", err=True)
        stop.wait(SETTLE_S)
        total = (last_ns - first_ns) / 1e9 if to_s is None else min(to_s, (last_ns - first_ns) / 1e9)
        with Progress("replay", total, unit=" s") as progress:
            result = run_replay(publishers, records.read_samples(recording), speed, stop, progress, from_s, to_s)
        publishers.close()
        token.undeclare()
    finally:
        s.close()
    click.echo(f"replay: {result.messages} messages, t = {result.first_s:.2f} .. {result.last_s:.2f} s of the "
               f"recording in {result.wall_s:.1f} s wall (latest {result.late_max_s * 1e3:.0f} ms behind its time)")
    if stop.is_set():
        raise SystemExit(130)
