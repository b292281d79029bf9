"""``zenswarm coverage cells|run|bench``: the coverage library from the command line.

JSON keys are a contract (tests/test_coverage_cli.py):
- cells: ``{"time": T, "agents": [{"id", "position", "mass", "centroid", "dcdt", "neighbors"}, ...]}``
- run:   ``{"law", "t", "centroid_error", "cost", "final_positions", "projections", "hops", "law_steps",
  "law_counts", "sigma_min", "sigma_guard"}``: ``law_steps`` has one entry per step, the law, or for
  tvd-c ``"tvd-c"`` (eq. 30), ``"guarded"`` or ``"fallback"``; ``sigma_min`` (tvd-c) per recorded time
- bench: ``{"conditions": {...}, "methods": {name: {"median_ms", "p90_ms", "median_centroid_error",
  "max_centroid_error"}}, "step_vs_monte_carlo", "startup": {"cold", "cached", "load_avg"} | null}``
- warm:  ``{"compiled", "seconds", "cache_dir", "kernels"}``
"""

from __future__ import annotations

from pathlib import Path

import click

from zenswarm.cli.common import Progress, emit, json_option, plot_option

scenario_argument = click.argument("scenario", type=click.Path(exists=True, dir_okay=False, path_type=Path))


@click.group("coverage")
def coverage() -> None:
    """Time-varying-density coverage (report section 2.3): cells, runs, benchmark."""


@coverage.command("cells")
@scenario_argument
@click.option("--time", "t", type=float, default=0.0, show_default=True, help="Density time (s).")
@json_option
def cells(scenario: Path, t: float, as_json: bool) -> None:
    """Every agent's cell, mass, centroid, dc/dt and face neighbours at the initial positions."""
    from zenswarm.core.scenario import load_scenario
    from zenswarm.coverage.integrals import global_quantities

    s = load_scenario(scenario)
    positions = s.initial_positions()
    qs = global_quantities(s.domain_polygon(), positions, s.density_field(), t, s.control.tol)
    agents = [{"id": i, "position": positions[i], "mass": q.mass, "centroid": q.centroid, "dcdt": q.dcdt,
               "neighbors": list(q.cell.neighbors)} for i, q in enumerate(qs)]
    human = "\n".join(
        [f"{'id':>3} {'position':>18} {'mass':>10} {'centroid':>18} {'dc/dt':>20}  neighbors"]
        + [f"{a['id']:>3} {_xy(a['position']):>18} {a['mass']:>10.5f} {_xy(a['centroid']):>18} "
           f"{_xy(a['dcdt'], 5):>20}  {a['neighbors']}" for a in agents])
    emit({"time": t, "agents": agents}, as_json, human)


@coverage.command("run")
@scenario_argument
@click.option("--law", type=click.Choice(["lloyd", "tvd-c", "tvd-d1", "khop"]), default=None,
              help="Coverage law (default: the scenario's [control].law).")
@click.option("--hops", type=click.IntRange(min=1), default=None, help="k of the k-hop law (default: [control].hops).")
@click.option("--duration", type=click.FloatRange(min=0, min_open=True), default=None, help="Seconds to simulate.")
@click.option("--dt", type=click.FloatRange(min=0, min_open=True), default=None, help="Fixed step (s).")
@json_option
@plot_option
def run(scenario: Path, law: str | None, hops: int | None, duration: float | None, dt: float | None,
        as_json: bool, plot: Path | None) -> None:
    """Simulate a law on the scenario; report centroid error ||p - c|| and cost H over time."""
    from zenswarm.agents.user_law import check_scenario_law, is_user_law, offline_velocities
    from zenswarm.core.scenario import load_scenario
    from zenswarm.coverage.laws import SIGMA_GUARD
    from zenswarm.coverage.simulate import simulate_scenario

    s = load_scenario(scenario)
    user = None
    if law is None and is_user_law(s.control.law):   # a law you wrote (agents/user_law.py), called as agents do
        user = offline_velocities(s.control.law, check_scenario_law(s, scenario), s, dt or s.control.dt)
    with Progress("coverage run", duration or s.control.duration, " s") as progress:
        r = simulate_scenario(s, law=law, hops=hops, duration=duration, dt=dt, user_velocities=user, progress=progress)
    counts = {m: r.law_steps.count(m) for m in dict.fromkeys(r.law_steps)}
    result = {"law": r.law, "hops": (hops or s.control.hops) if r.law == "khop" else None, "t": r.t,
              "centroid_error": r.centroid_error, "cost": r.cost, "final_positions": r.positions[-1],
              "projections": r.projections, "law_steps": list(r.law_steps), "law_counts": counts,
              "sigma_min": r.sigma_min, "sigma_guard": SIGMA_GUARD if r.law == "tvd-c" else None}
    if plot is not None:
        from zenswarm.coverage.plot import plot_run

        plot_run(r, s.domain_polygon(), s.density_field(), plot, title=f"{scenario.name}: {r.law}")
    human = (f"law {r.law}: {len(r.t) - 1} steps to t = {r.t[-1]:g} s\n"
             f"centroid error ||p - c||: {r.centroid_error[0]:.4g} -> {r.centroid_error[-1]:.4g} "
             f"(time average {float(r.centroid_error.mean()):.4g})\n"
             f"cost H: {r.cost[0]:.5g} -> {r.cost[-1]:.5g}" + (f"\nplot: {plot}" if plot else ""))
    if r.law == "tvd-c":
        human += (f"\nsteps: {counts.get('tvd-c', 0)} tvd-c (eq. 30), {counts.get('guarded', 0)} guarded "
                  f"(smallest singular value of I - dc/dp < {SIGMA_GUARD:g}), {counts.get('fallback', 0)} fallback "
                  f"(tvd-d1); smallest singular value seen {float(r.sigma_min.min()):.3g}")
    emit(result, as_json, human)


@coverage.command("bench")
@click.option("--agents", type=click.IntRange(min=10), default=60, show_default=True, help="Agents in the domain.")
@click.option("--measured", type=click.IntRange(min=1), default=20, show_default=True,
              help="Agents (with 6-8 neighbours) timed.")
@click.option("--repeats", type=click.IntRange(min=1), default=5, show_default=True, help="Best of this many.")
@click.option("--startup/--no-startup", default=True, show_default=True,
              help="Also time first-use compilation and cached start-up in fresh processes (a cold compile).")
@json_option
def bench(agents: int, measured: int, repeats: int, startup: bool, as_json: bool) -> None:
    """Per-agent step time and centroid error: quadrature vs Monte Carlo 10^4 vs raster 256^2."""
    from zenswarm.coverage.bench import format_bench, run_bench

    result = run_bench(n_agents=agents, measured=measured, repeats=repeats, startup=startup)
    emit(result, as_json, format_bench(result))


@coverage.command("warm")
@click.option("--use", "uses", multiple=True, metavar="USE",
              help="Only the kernels a kind of process calls: host, monitor or stacked (repeatable; default: all).")
@json_option
def warm(uses: tuple[str, ...], as_json: bool) -> None:
    """Compile the coverage kernels into numba's cache now (once per machine; agents then only load them)."""
    import time

    from zenswarm.coverage.compiled import KERNELS, cache_dir, ensure_compiled, kernels_of

    names = kernels_of(*uses) if uses else KERNELS
    t0, cpu0 = time.perf_counter(), time.process_time()
    compiled = False
    for name in names:      # one at a time: a process waiting for one kernel gets it as soon as it is there
        compiled |= ensure_compiled(name)
    seconds, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    result = {"compiled": compiled, "seconds": seconds, "cpu_s": cpu, "cache_dir": str(cache_dir()), "kernels": list(names)}
    emit(result, as_json, f"coverage kernels {'compiled' if compiled else 'already cached'} in {seconds:.2f} s "
                          f"({cpu:.2f} s of CPU; {result['cache_dir']})")


def _xy(v, digits: int = 4) -> str:
    return f"({v[0]:.{digits}f}, {v[1]:.{digits}f})"
