"""``zenswarm reach``: level-set reachability pursuit in dynamic flows (report section 3.5).

    zenswarm reach ttc --scenario scenarios/reach_vortex.toml [--grid N] [--json] [--plot out.png]

JSON keys: captured, time_to_capture, capture_point, pursuer_path, evader_path ([t, x, y] rows),
analytic_time_to_capture (uniform wind), upper_bound (Theorem 3), grid {n, spacing, x, y},
timing {wall_time_s, steps, t0}, solver {...}.
"""

from __future__ import annotations

import click

from zenswarm.cli.common import Progress, emit, json_option, plot_option


@click.group("reach", help="Level-set reachability pursuit in dynamic flows (report section 3.5).")
def reach() -> None:
    pass


@reach.command("ttc")
@click.option("--scenario", "scenario", required=True, type=click.Path(dir_okay=False, path_type=str),
              help="Reach problem TOML (see scenarios/reach_vortex.toml).")
@click.option("--grid", "grid", type=click.IntRange(min=21), default=None, help="Nodes per axis (overrides the file).")
@json_option
@plot_option
def ttc(scenario: str, grid: int | None, as_json: bool, plot) -> None:
    """Time to capture by set inclusion, the capture point and both optimal paths."""
    from zenswarm.reach.capture import solve_capture
    from zenswarm.reach.paths import optimal_paths
    from zenswarm.reach.scenario import load_problem

    problem = load_problem(scenario, grid)
    game = problem.game
    with Progress("reach ttc", game.t_max, " s") as progress:
        result = solve_capture(game, problem.settings, progress=progress)
    paths = optimal_paths(game, result) if result.captured else None

    def rows(path):
        return [[float(t), float(x), float(y)] for t, (x, y) in zip(path.times, path.points)]

    out = {
        "captured": result.captured,
        "time_to_capture": result.time_to_capture,
        "capture_point": None if result.capture_point is None else [float(v) for v in result.capture_point],
        "pursuer_path": rows(paths[0]) if paths else None,
        "evader_path": rows(paths[1]) if paths else None,
        "analytic_time_to_capture": problem.analytic_ttc(),
        "upper_bound": problem.upper_bound(),
        "grid": {"n": game.grid.shape[0], "spacing": list(game.grid.spacing), "x": [game.grid.lo[0], game.grid.hi[0]],
                 "y": [game.grid.lo[1], game.grid.hi[1]]},
        "timing": {"wall_time_s": round(result.wall_time_s, 4), "steps": result.steps, "t0": result.t0},
        "solver": {"scheme": problem.settings.scheme, "hamiltonian": problem.settings.hamiltonian,
                   "time_order": problem.settings.time_order, "cfl": problem.settings.cfl,
                   "band": problem.settings.band},
    }
    if plot is not None:
        from zenswarm.reach.plot import plot_game

        plot_game(game, result, paths, plot, problem.title)
    if as_json:
        emit(out, True)
        return
    if result.captured:
        lines = [f"time to capture: {result.time_to_capture:.4f} s at ({out['capture_point'][0]:.3f}, "
                 f"{out['capture_point'][1]:.3f})"]
    else:
        lines = [f"no capture by t_max = {game.t_max} s"]
    if out["analytic_time_to_capture"] is not None:
        lines.append(f"analytic (uniform wind): {out['analytic_time_to_capture']:.4f} s")
    if out["upper_bound"] is not None:
        lines.append(f"Theorem 3 upper bound: {out['upper_bound']:.4f} s")
    lines.append(f"grid {game.grid.shape[0]}^2, h = {game.grid.spacing[0]:.4g}; {result.steps} steps in "
                 f"{result.wall_time_s:.2f} s")
    if plot is not None:
        lines.append(f"figure: {plot}")
    emit(out, False, "\n".join(lines))
