"""``zenswarm viz``: live Rerun view of a running swarm, or a saved ``.rrd`` recording."""

from __future__ import annotations

import queue
import time
from pathlib import Path

import click

from zenswarm.core.session import SessionOptions, session_options


@click.command("viz")
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="Scenario (domain, initial density) [default: the one the swarm says it runs; given, it must "
                   "be that one, or it is read alone while no simworld answers yet].")
@click.option("--record", type=click.Path(dir_okay=False, path_type=Path), default=None, help="Save a .rrd recording.")
@click.option("--headless", is_flag=True, help="Do not spawn the viewer (use with --record).")
@click.option("--every", type=float, default=0.1, show_default=True, help="Sim seconds between logged frames.")
@click.option("--heat-every", type=float, default=0.5, show_default=True, help="Sim seconds between heat maps.")
@session_options
def viz(scenario: Path, record, headless, every, heat_every, session: SessionOptions) -> None:
    """Show robots, trails, Voronoi cells, the density heat map and contours, and the centroid error."""
    from zenswarm.core import keys, running_scenario, wire
    from zenswarm.core.density import Density
    from zenswarm.core.errors import ZenswarmError
    from zenswarm.core.health import HealthBeat
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.session import open_session
    from zenswarm.core.signals import wait_for_signal
    from zenswarm.operator.rerun_view import RerunView
    from zenswarm.operator.view_model import PixelFrame, contours, frame_model, heat_map
    from zenswarm.simworld.density_keeper import pick

    if headless and record is None:
        raise ZenswarmError("viz --headless needs --record RUN.rrd (nothing would be shown or saved)")
    s = open_session(session.as_identity("viewer"), role="client")
    try:
        scn = load_scenario(running_scenario.resolve(running_scenario.fetch(s, session.swarm), scenario, session.swarm))
    except BaseException:
        s.close()
        raise
    domain = scn.domain_polygon()
    stop = wait_for_signal()
    states = [wire.DensityState(version=0, t_effective_s=0.0, density=scn.density_field().to_dict())]
    densities = {0: scn.density_field()}
    frames: queue.Queue = queue.Queue(maxsize=8)
    alive: set[int] = set()
    next_t = [0.0]

    def on_frame(sample):
        f = wire.decode(sample.payload, wire.Frame)
        if f is not None and f.t_s + 1e-9 >= next_t[0]:
            next_t[0] = f.t_s + every
            try:
                frames.put_nowait(f)
            except queue.Full:
                pass

    def on_density(sample):
        m = wire.decode(sample.payload, wire.DensityState)
        if m is not None and m.version not in densities:
            try:
                densities[m.version] = Density.from_dict(m.density)
                states.append(m)
            except ValueError:
                pass

    def on_alive(sample):
        import zenoh

        kn = keys.alive_of(str(sample.key_expr))
        if kn and kn[0] == "agent" and kn[1].isdigit():
            (alive.add if sample.kind == zenoh.SampleKind.PUT else alive.discard)(int(kn[1]))

    view = RerunView(PixelFrame.for_domain(domain), record=record, spawn=not headless)
    subs = [s.declare_subscriber(keys.sim_frame(session.swarm), on_frame),
            s.declare_subscriber(keys.density_state(session.swarm), on_density),
            s.liveliness().declare_subscriber(keys.alive(session.swarm, "agent"), on_alive, history=True)]
    token = s.liveliness().declare_token(keys.alive(session.swarm, "viz", "0"))  # the launcher waits for it
    subs.append(HealthBeat(s, session.as_identity("viewer"), "viewer").start())
    logged, last_heat = 0, -1e9
    try:
        while not stop.is_set():
            try:
                f = frames.get(timeout=0.2)
            except queue.Empty:
                continue
            import numpy as np

            ids = [i for i in f.ids if i in alive] or list(f.ids)
            pos = np.array([[f.x_m[f.ids.index(i)], f.y_m[f.ids.index(i)]] for i in ids])
            density = densities[pick(states, f.t_s).version]
            view.frame_at(f.t_s)
            if f.t_s - last_heat >= heat_every:
                last_heat = f.t_s
                phi, xs, ys = heat_map(view.frame, density, f.t_s)
                view.log_density(phi, contours(phi, xs, ys))
            try:
                view.log_model(ids, frame_model(domain, pos, density, f.t_s))
            except ValueError:
                continue
            logged += 1
    finally:
        for sub in subs:
            sub.undeclare()
        token.undeclare()
        s.close()
        view.close()
        time.sleep(0.2)
    click.echo(f"viz: logged {logged} frames" + (f" to {record}" if record else ""))
