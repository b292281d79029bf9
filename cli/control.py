"""``zenswarm control``: GT-DDP (report 3.6) and FBSDE least-squares Monte Carlo (report 3.7).

    zenswarm control gtddp --problem pendulum|quadrotor|FILE.toml [--mode discrete|continuous]
                           [--iterations N] [--json] [--plot out.png]
    zenswarm control fbsde linear|nonlinear --a A --b B --c C [--state-dependent-adversary]
                           --sigma S --R R --Q Q --terminal-weight G --horizon T --x0 X
                           --paths M --dt DT [--seed K] [--json] [--plot out.png]

JSON keys are a contract: gtddp -> ``cost`` (per iteration, index 0 = initial controls),
``iterations_to_converge``, ``final_state``, ``converged``; fbsde -> ``value_at_x0`` (V(0, x0)),
``y_coefficients`` (one row per time, on ``basis``), plus the extras listed in docs/control.md.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from zenswarm.cli.common import Progress, emit, json_option, plot_option
from zenswarm.core.errors import ZenswarmError

PROBLEMS = ("pendulum", "quadrotor")


@click.group("control", help="Game-theoretic trajectory optimisation: GT-DDP, FBSDE.")
def control():
    pass


def _load_problem(name: str):
    if name == "pendulum":
        from zenswarm.control.ddp.systems.pendulum import pendulum

        return pendulum(), ["theta", "theta_dot"], None, None
    if name == "quadrotor":
        from zenswarm.control.ddp.systems.quadrotor import quadrotor

        q = quadrotor()
        labels = ["x", "y", "z", "phi", "theta", "psi"] + [f"s{j}" for j in range(6, 16)]
        return q, labels, q.meta["target"], None
    path = Path(name)
    if path.suffix != ".toml":
        raise ZenswarmError(f"unknown problem {name!r}; choose pendulum, quadrotor or a FILE.toml")
    from zenswarm.control.ddp.systems.lq import load_lq, lq_discrete, lq_problem

    spec = load_lq(path)
    return lq_problem(spec, name=path.stem), None, None, lq_discrete(spec)


@control.command("gtddp")
@click.option("--problem", "problem_name", required=True, help="pendulum, quadrotor or a linear-quadratic FILE.toml")
@click.option("--mode", type=click.Choice(["discrete", "continuous"]), default="discrete", show_default=True)
@click.option("--iterations", type=click.IntRange(min=1), default=None,
              help="Maximum iterations [default: 30 pendulum, 50 quadrotor, 20 TOML].")
@click.option("--tolerance", type=float, default=1e-6, show_default=True, help="Relative cost change to stop.")
@click.option("--derivatives", type=click.Choice(["complex-step", "finite-difference", "analytic"]),
              default="complex-step", show_default=True, help="analytic: TOML problems only.")
@click.option("--check-derivatives", is_flag=True,
              help="Also compute the other numerical method each iteration; report the worst relative gap.")
@json_option
@plot_option
def gtddp(problem_name, mode, iterations, tolerance, derivatives, check_derivatives, as_json, plot):
    """Min-max differential dynamic programming on a named or TOML problem."""
    from zenswarm.control.ddp.continuous import solve_continuous
    from zenswarm.control.ddp.discrete import solve_discrete
    from zenswarm.control.ddp.problem import discretize
    from zenswarm.control.ddp.settings import DDPSettings

    problem, labels, targets, discrete_game = _load_problem(problem_name)
    default_iterations = {"pendulum": 30, "quadrotor": 50}.get(problem_name, 20)
    settings = DDPSettings(max_iterations=iterations or default_iterations, tolerance=tolerance,
                           derivatives=derivatives, check_derivatives=check_derivatives)
    if derivatives == "analytic" and (mode == "continuous" or discrete_game is None):
        raise ZenswarmError("--derivatives analytic is available for TOML problems in discrete mode only")
    started = time.perf_counter()
    with Progress(f"control gtddp ({mode})", settings.max_iterations, " iterations") as progress:
        if mode == "discrete":
            result = solve_discrete(discrete_game or discretize(problem), settings, progress=progress)
        else:
            result = solve_continuous(problem, settings, progress=progress)
    seconds = time.perf_counter() - started
    out = {
        "problem": problem_name, "mode": mode, "cost": result.costs,
        "iterations_to_converge": result.iterations_to_converge, "final_state": result.xs[-1],
        "converged": result.converged, "iterations": result.iterations, "final_cost": result.costs[-1],
        "seconds": round(seconds, 4), "steps": problem.steps, "dt": problem.dt,
    }
    if result.info.get("stalled"):
        out["note"] = ("stalled: the saddle-point condition (Q_uu > 0, Q_vv < 0) holds only under heavy "
                       "regularisation at this dt; try --mode continuous")
    if "derivative_check" in result.info:
        out["derivative_check"] = result.info["derivative_check"]
    if discrete_game is not None and mode == "discrete":
        from zenswarm.control.ddp.systems.lq import load_lq, lq_discrete_reference

        P = lq_discrete_reference(load_lq(problem_name))[0][0]
        x0 = problem.x0
        out["riccati_value"] = float(0.5 * x0 @ P @ x0)
    if plot:
        from zenswarm.control.ddp.plots import plot_ddp

        plot_ddp({mode: result}, plot, labels, targets, f"GT-DDP {mode}: {problem_name}")
        out["plot"] = str(plot)
    human = None if as_json else (
        f"{problem_name} ({mode}): cost {result.costs[0]:.6g} -> {result.costs[-1]:.6g} in {result.iterations} "
        f"iterations ({'converged' if result.converged else 'NOT converged'}; "
        f"{result.iterations_to_converge} to converge), {seconds:.2f} s\nfinal state: "
        + " ".join(f"{v:.4g}" for v in result.xs[-1]) + (f"\nnote: {out['note']}" if "note" in out else ""))
    emit(out, as_json, human)


def _fbsde_options(f):
    options = [
        click.option("--a", "a", type=float, default=None,
                     help="Drift coefficient: a x (linear, default 0.2) or a cos x (nonlinear, default 4)."),
        click.option("--b", "b", type=float, default=1.0, show_default=True, help="Minimiser gain."),
        click.option("--c", "c", type=float, default=0.5, show_default=True, help="Maximiser gain."),
        click.option("--state-dependent-adversary", is_flag=True, help="Maximiser enters as c x v (the report's)."),
        click.option("--sigma", type=float, default=0.5, show_default=True),
        click.option("--R", "R", type=float, default=2.0, show_default=True, help="Minimiser control weight."),
        click.option("--Q", "Q", type=float, default=5.0, show_default=True, help="Maximiser weight; inf removes it."),
        click.option("--terminal-weight", type=float, default=40.0, show_default=True, help="g in g x_T^2."),
        click.option("--horizon", type=float, default=1.0, show_default=True),
        click.option("--x0", type=float, default=1.0, show_default=True),
        click.option("--paths", type=int, default=2000, show_default=True),
        click.option("--dt", type=float, default=0.004, show_default=True),
        click.option("--seed", type=int, default=0, show_default=True),
        click.option("--basis", type=click.Choice(["poly", "rbf"]), default="poly", show_default=True),
        click.option("--degree", type=int, default=2, show_default=True, help="poly basis degree."),
        click.option("--x0-spread", type=float, default=0.0, show_default=True,
                     help="Start paths at x0 + spread N(0,1) so early coefficients are identifiable."),
        click.option("--solver", type=click.Choice(["lstsq", "normal"]), default="lstsq", show_default=True,
                     help="Regression: SVD, or eq. 192's normal equations by Cholesky (SVD fallback)."),
        click.option("--passes", type=click.IntRange(min=1), default=1, show_default=True,
                     help="1 = the report's scheme; more adds importance-sampled passes along the feedback."),
        json_option, plot_option,
    ]
    for option in reversed(options):
        f = option(f)
    return f


@control.command("fbsde")
@click.argument("system", type=click.Choice(["linear", "nonlinear"]))
@_fbsde_options
def fbsde(system, a, b, c, state_dependent_adversary, sigma, R, Q, terminal_weight, horizon, x0, paths, dt,
          seed, basis, degree, x0_spread, solver, passes, as_json, plot):
    """Stochastic game by FBSDE least-squares Monte Carlo: dx = (f + b u + c v) dt + sigma dW."""
    import numpy as np

    from zenswarm.control.fbsde.bases import make_basis
    from zenswarm.control.fbsde.game import scalar_linear_game
    from zenswarm.control.fbsde.lsmc import LSMCSettings, solve_lsmc_iterated
    from zenswarm.control.fbsde.riccati import scalar_riccati

    a = (0.2 if system == "linear" else 4.0) if a is None else a
    drift = None if system == "linear" else (lambda t, x: a * np.cos(x))
    game = scalar_linear_game(a, b, c, sigma, R, Q, terminal_weight, state_dependent_adversary, drift, system)
    if basis == "rbf":
        centers = np.linspace(x0 - 3.0, x0 + 3.0, 7)
        basis_obj = make_basis("rbf", 1, centers=centers, width=1.0)
    else:
        basis_obj = make_basis("poly", 1, degree)
    settings = LSMCSettings(horizon=horizon, dt=dt, paths=paths, seed=seed, x0_spread=x0_spread, solver=solver)
    started = time.perf_counter()
    runs = solve_lsmc_iterated(game, [x0], basis_obj, settings, passes)
    result = runs[-1]
    seconds = time.perf_counter() - started
    out = {"system": system, "value_at_x0": result.value_at_x0, "value_per_pass": [r.value_at_x0 for r in runs],
           "t": result.ts,
           "basis": basis_obj.labels(), "y_coefficients": result.alphas}
    if basis == "poly":  # Z = sigma V_x on [1, x, ..., x^(d-1)]
        out["z_coefficients"] = sigma * result.alphas[:, 1:] * np.arange(1, degree + 1)
    reference = None
    if system == "linear" and (not state_dependent_adversary or c == 0 or math.isinf(Q)) and basis == "poly" \
            and degree >= 2:
        p, r = scalar_riccati(a, b, c, sigma, R, Q, terminal_weight, result.ts, horizon)
        reference = np.zeros_like(result.alphas)
        reference[:, 0], reference[:, 2] = r, p
        out["riccati_value_at_x0"] = float(p[0] * x0**2 + r[0])
        out["riccati_y_coefficients"] = reference
    elif system == "linear" and basis == "poly" and degree >= 2:
        p, r = scalar_riccati(a, b, 0.0, sigma, R, math.inf, terminal_weight, result.ts, horizon)
        reference = np.zeros_like(result.alphas)
        reference[:, 0], reference[:, 2] = r, p
        out["lqr_y_coefficients"] = reference
    k = b * b / R - (0.0 if math.isinf(Q) else c * c / Q)
    if system == "nonlinear" and (not state_dependent_adversary or c == 0 or math.isinf(Q)) and k > 0:
        from zenswarm.control.fbsde.reference import cole_hopf_value

        out["pde_value_at_x0"] = cole_hopf_value(  # Cole-Hopf reference (control/fbsde/reference.py)
            lambda x: a * np.cos(x), sigma, k, lambda x: terminal_weight * x**2, horizon, x0,
            lo=x0 - 5.0, hi=x0 + 5.0)
    out.update({"paths": paths, "dt": settings.horizon / settings.steps, "seed": seed, "seconds": round(seconds, 4)})
    if plot:
        from zenswarm.control.fbsde.plots import plot_lsmc, plot_value

        title = f"FBSDE {system}: Q = {Q:g}, {paths} paths, dt = {dt:g}"
        if system == "nonlinear":
            plot_value(result, plot, title)
        else:
            plot_lsmc(result, plot, reference, title)
        out["plot"] = str(plot)
    human = None if as_json else (
        f"{system}: V(0, {x0:g}) = {result.value_at_x0:.6g}"
        + (f" (Riccati {out['riccati_value_at_x0']:.6g})" if "riccati_value_at_x0" in out else "")
        + (f" (PDE {out['pde_value_at_x0']:.6g})" if "pde_value_at_x0" in out else "")
        + f"; {paths} paths, {settings.steps} steps, {seconds:.2f} s\n"
        + f"coefficients at t=0 on {basis_obj.labels()}: " + " ".join(f"{v:.4g}" for v in result.alphas[0]))
    emit(out, as_json, human)
