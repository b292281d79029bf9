"""The TVD-C coordinator: the centralised baseline (eq. 30) in one process.

It hears every mocap frame, computes all cells and the whole Jacobian dc/dp with
``coverage.integrals.stacked_quantities`` (the compiled kernels the agents use) and the guarded
TVD-C of ``coverage.laws.stacked_velocities`` (eq. 30, damped where I - dc/dp is near singular),
and publishes each robot's command; it holds one liveliness token per robot it drives, so simworld's lockstep gate waits for it
like for agents. Run by the launcher when ``control.law = "tvd-c"``.
"""

from __future__ import annotations

import logging
import queue
from pathlib import Path

import click
import numpy as np

from zenswarm.core import keys, wire
from zenswarm.core.density import Density
from zenswarm.core.health import HealthBeat
from zenswarm.core.session import SessionOptions, open_session, session_options
from zenswarm.coverage.integrals import stacked_quantities
from zenswarm.coverage.laws import stacked_velocities
from zenswarm.simworld.density_keeper import pick

log = logging.getLogger(__name__)


def tvd_c_commands(domain, positions: np.ndarray, density: Density, t: float, kappa: float,
                   vmax: float | None, tol: float) -> np.ndarray:
    """(n, 2) saturated TVD-C velocities at time t (guarded near singular configurations)."""
    v, mode = stacked_velocities("tvd-c", stacked_quantities(domain, positions, density, t, tol), kappa, vmax=vmax)
    if mode != "tvd-c":
        log.info("t = %.3f s: tvd-c %s (I - dc/dp near singular)", t, mode)
    return v


def run_coordinator(scenario, opts: SessionOptions, stop) -> int:
    sw, c = opts.swarm, scenario.control
    domain = scenario.domain_polygon()
    n = len(scenario.initial_positions())
    states = [wire.DensityState(version=0, t_effective_s=0.0, density=scenario.density_field().to_dict())]
    densities = {0: scenario.density_field()}
    stats = wire.WireStats()
    frames: queue.Queue = queue.Queue(maxsize=4)

    def on_frame(sample):
        f = wire.decode(sample.payload, wire.Frame, stats)
        if f is not None:
            try:
                frames.put_nowait(f)
            except queue.Full:
                stats.drop("stale", f"frame {f.tick} dropped: coordinator behind")

    def on_density(sample):
        m = wire.decode(sample.payload, wire.DensityState, stats)
        if m is not None and m.version not in densities:
            try:
                densities[m.version] = Density.from_dict(m.density)
                states.append(m)
            except ValueError as exc:
                stats.drop("bad-density", str(exc))

    session = open_session(opts, role="client")
    ticks = 0
    try:
        subs = [session.declare_subscriber(keys.sim_frame(sw), on_frame),
                session.declare_subscriber(keys.density_state(sw), on_density),
                HealthBeat(session, opts, "coordinator", range(n)).start()]
        tokens = [session.liveliness().declare_token(keys.alive(sw, "agent", i)) for i in range(n)]
        token = session.liveliness().declare_token(keys.alive(sw, "coordinator", "0"))
        while not stop.is_set():
            try:
                f = frames.get(timeout=0.2)
            except queue.Empty:
                continue
            p = np.column_stack([f.x_m, f.y_m])[:n]
            try:
                v = tvd_c_commands(domain, p, densities[pick(states, f.t_s).version], f.t_s, c.kappa, c.vmax, max(c.tol, 1e-6))
            except ValueError as exc:
                log.warning("tick %d: %s; holding still", f.tick, exc)
                v = np.zeros_like(p)
            for i in range(len(p)):
                session.put(keys.agent_cmd(sw, i), wire.encode(wire.stamped(
                    wire.Command(tick=f.tick, id=i, vx_m_s=float(v[i, 0]), vy_m_s=float(v[i, 1])))))
            ticks += 1
        for tk in [*tokens, token]:
            tk.undeclare()
        for s in subs:
            s.undeclare()
    finally:
        session.close()
    return ticks


@click.command()
@click.option("--scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path), required=True)
@session_options
def main(scenario: Path, session: SessionOptions) -> None:
    """Drive every robot with TVD-C until SIGTERM."""
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.signals import wait_for_signal

    ticks = run_coordinator(load_scenario(scenario), session.as_identity("coordinator"), wait_for_signal())
    click.echo(f"coordinator: {ticks} ticks")


if __name__ == "__main__":
    from zenswarm.cli.common import run_cli

    raise SystemExit(run_cli(main, None))
