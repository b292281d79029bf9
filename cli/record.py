"""``zenswarm record RUN.mcap``: every bus message of a running swarm into an MCAP file.

``zenswarm launch ... --record run.mcap`` starts it for the run; alone, it records any swarm it
can reach (as the ``viewer`` identity, which may read every key of the swarm).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


def record_metadata(scn, scenario: Path, swarm: str) -> dict:
    """What a report or a replay needs beside the messages: the scenario's domain, its initial density
    (version 0 is never published: simworld starts with it), the monitor's sampling, the law; and
    for a pursuit the referee's capture radius."""
    return {"scenario": str(scenario), "swarm": swarm, "domain": scn.domain_polygon().tolist(),
            "density": scn.density_field().to_dict(), "sample_every_s": scn.launch.sample_every_s,
            "law": scn.control.law, "robots": len(scn.initial_positions()), "started_wall_s": time.time(),
            "capture_radius_m": scn.pursuit.capture_radius_m}


@click.command("record")
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              default=Path("scenarios/coverage.toml"), show_default=True,
              help="The run's scenario (its domain and initial density go into the recording).")
@click.option("--ros2-domain", type=int, default=None,
              help="Also record this ROS 2 domain's topics (default: the scenario's [ros2] domain when enabled).")
@session_options
def record(out: Path, scenario: Path, ros2_domain, session: SessionOptions) -> None:
    """Record every message on the swarm's keys (and the ROS 2 topics) until stopped."""
    from zenswarm.core import keys
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.scenario_ros2 import domain_id
    from zenswarm.core.session import open_session
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.runtime.recorder import Recorder, RecordWriter

    if out.suffix != ".mcap":
        raise ZenswarmError(f"zenswarm record writes MCAP: name the file RUN.mcap, got {out}")
    scn = load_scenario(scenario)
    if ros2_domain is None and scn.ros2.enabled:
        ros2_domain = domain_id(scn.ros2)
    key_exprs = [keys.swarm_all(session.swarm)] + ([f"{ros2_domain}/**"] if ros2_domain is not None else [])
    stop = wait_for_signal()
    try:
        writer = RecordWriter(out, record_metadata(scn, scenario, session.swarm))
    except OSError as exc:
        raise ZenswarmError(f"cannot write {out}: {exc.strerror}") from None
    s = open_session(session.as_identity("viewer"), role="client")
    rec = Recorder(s, writer, key_exprs, [keys.alive(session.swarm)])
    rec.start()
    token = s.liveliness().declare_token(keys.alive(session.swarm, "viz", "record"))  # the launcher waits for it
    cpu0 = time.process_time()
    try:
        stop.wait()
    finally:
        rec.stop()
        token.undeclare()
        s.close()
    click.echo(json.dumps({"record": str(out), "messages": writer.written, "bytes": os.path.getsize(out),
                           "skipped": dict(writer.skipped), "max_lag_s": round(rec.max_lag_s, 3),
                           "cpu_s": time.process_time() - cpu0}))
