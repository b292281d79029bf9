"""Benchmark: the reach game's front solve, zenswarm (numpy) vs hj_reachability (JAX), same problem.

    python benchmarks/reach_front.py [--grids 101,201,401] [--cases uniform,vortex] [--no-hj]

For each case (scenarios/reach_uniform.toml: uniform w(t), analytic TTC; scenarios/reach_vortex.toml:
the report's three vortices, error against zenswarm's finest-grid run) and grid, both solvers
advance the same two fronts (eqs. 126-127) from the same start ellipses at t0 with WENO5 + TVD-RK3 at
CFL 0.75; the time to capture is read from both by the same sub-cell set-inclusion test
(reach/capture.py). zenswarm: its default settings (fused WENO5 + local Lax-Friedrichs,
float32, narrow band 24 cells inside and 24 ahead with each front clipped at its flat bottom, each
front its own CFL steps between inclusion tests). hj_reachability: its 'very_high' preset (WENO5,
TVD-RK3, global Lax-Friedrichs; JAX's default float32), one solve per front, outputs every 0.1 s;
timed warm (after a first, compiling run) and cold. Timings are the minimum of ``--repeat`` runs;
CPU time of the process is printed beside wall time.
"""

from __future__ import annotations

import argparse
import math
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime unavailable"


def ours(game, settings, repeat):
    from zenswarm.reach.capture import solve_capture

    best, cpu, result = math.inf, math.inf, None
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        result = solve_capture(game, settings, keep_history=False)
        best, cpu = min(best, time.perf_counter() - t), min(cpu, time.process_time() - c)
    return result.time_to_capture, best, result.steps, result.t0, cpu


def _jax_wind(spec):
    import jax.numpy as jnp

    kind = spec["kind"]
    if kind == "uniform":
        # the shipped uniform scenario's expressions, written for JAX
        return lambda x, t: jnp.array([0.1 - 0.1 * jnp.cos(0.5 * t), -0.05 * jnp.sin(0.3 * t)])
    centers = jnp.array([v["center"] for v in spec["vortices"]])
    radii = jnp.array([v["radius"] for v in spec["vortices"]])
    mats = jnp.array([v["A"] for v in spec["vortices"]])
    w0 = jnp.array(spec.get("w0", [0.0, 0.0]))

    def wind(x, t):
        d = x - centers
        r2 = jnp.sum(d * d, axis=-1)
        omega = 1.0 / jnp.maximum(radii**2, r2)
        return w0 + jnp.einsum("n,nij,nj->i", omega, mats, d)

    return wind


def hj_run(game, wind_spec, t0, T_guess, dt_out, repeat):
    """Both fronts with hj_reachability; returns (ttc, warm seconds, cold seconds)."""
    import hj_reachability as hj
    import jax.numpy as jnp

    from zenswarm.reach.capture import _root, inclusion_gap, initial_front
    from zenswarm.reach.solver import SolverSettings, Workspace

    wind = _jax_wind(wind_spec)

    class Front(hj.ControlAndDisturbanceAffineDynamics):
        def __init__(self, speed):
            super().__init__("max", "min", hj.sets.Ball(jnp.zeros(2), speed), hj.sets.Ball(jnp.zeros(2), 0.0))

        def open_loop_dynamics(self, state, time):
            return wind(state, time)

        def control_jacobian(self, state, time):
            return jnp.eye(2)

        def disturbance_jacobian(self, state, time):
            return jnp.eye(2)

    g = game.grid
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(
        hj.sets.Box(np.array(g.lo), np.array(g.hi)), g.shape)
    ws = Workspace(g, game.wind, SolverSettings(band=None))
    v0p = jnp.array(ws.crop(initial_front(ws, game.pursuer, t0)))
    v0e = jnp.array(ws.crop(initial_front(ws, game.evader, t0)))
    settings = hj.SolverSettings.with_accuracy("very_high")
    times = jnp.array(np.arange(t0, T_guess + dt_out, dt_out))
    dp, de = Front(game.pursuer.speed), Front(game.evader.speed)

    def solve():
        vp = hj.solve(settings, dp, grid, times, v0p, progress_bar=False).block_until_ready()
        ve = hj.solve(settings, de, grid, times, v0e, progress_bar=False).block_until_ready()
        return np.asarray(vp), np.asarray(ve)

    t = time.perf_counter()
    vp, ve = solve()
    cold = time.perf_counter() - t
    warm, cpu = math.inf, math.inf
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        vp, ve = solve()
        warm, cpu = min(warm, time.perf_counter() - t), min(cpu, time.process_time() - c)
    ts, gs = [], []
    for k, tk in enumerate(np.asarray(times)):
        gap, _ = inclusion_gap(g, vp[k], ve[k])
        ts.append(float(tk)), gs.append(gap - game.capture_radius)
        if gs[-1] <= 0:
            return _root(ts, gs), warm, cold, cpu
    return None, warm, cold, cpu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="101,201,401")
    ap.add_argument("--cases", default="uniform,vortex")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--no-hj", action="store_true")
    args = ap.parse_args(argv)
    from zenswarm.reach.scenario import load_problem
    
    grids = [int(n) for n in args.grids.split(",")]
    have_hj = False
    if not args.no_hj:
        try:
            import hj_reachability  # noqa: F401
            import jax

            have_hj = True
            hj_version = f"hj_reachability {hj_reachability.__version__ if hasattr(hj_reachability, '__version__') else '?'}, jax {jax.__version__} ({jax.devices()[0].platform})"
        except ImportError as exc:
            print(f"hj_reachability not importable ({exc}); install the 'bench' extra to compare. Skipping it.")
    print(f"numpy {np.__version__}, python {platform.python_version()}, {platform.machine()}")
    if have_hj:
        print(hj_version)
    print(f"load before: {uptime()}")
    rows = []
    for case in args.cases.split(","):
        path = ROOT / "scenarios" / f"reach_{case}.toml"
        import tomllib

        wind_spec = tomllib.loads(path.read_text())["wind"]
        case_rows = []
        for n in grids:
            prob = load_problem(path, n)
            exact = prob.analytic_ttc() or math.nan  # vortex: filled in below from the finest grid
            ttc, wall, steps, t0, cpu = ours(prob.game, prob.settings, args.repeat)
            row = {"case": case, "n": n, "ours_ttc": ttc, "ours_err": abs(ttc - exact), "ours_s": wall, "ours_cpu": cpu,
                   "steps": steps}
            if have_hj:
                guess = exact if math.isfinite(exact) else ttc
                h_ttc, warm, cold, hcpu = hj_run(prob.game, wind_spec, t0, 1.15 * guess, 0.1, args.repeat)
                row.update(hj_ttc=h_ttc, hj_err=abs(h_ttc - exact) if h_ttc else None, hj_s=warm, hj_cold_s=cold,
                           hj_cpu=hcpu)
            case_rows.append(row)
            print(row, flush=True)
        if case != "uniform":  # no closed form: errors against zenswarm's own finest grid
            ref = case_rows[-1]["ours_ttc"]
            for row in case_rows:
                row["ours_err"] = abs(row["ours_ttc"] - ref)
                if have_hj and row.get("hj_ttc") is not None:
                    row["hj_err"] = abs(row["hj_ttc"] - ref)
        rows.extend(case_rows)
    print(f"load after: {uptime()}")
    print()
    head = "| case | grid | zenswarm TTC error | zenswarm wall s (CPU s) |" + (
        " hj TTC error | hj wall s warm (CPU s) / cold | wall ratio hj/ours |" if have_hj else "")
    print(head)
    print("|" + "|".join(["---"] * (head.count("|") - 1)) + "|")
    for r in rows:
        line = f"| {r['case']} | {r['n']}^2 | {r['ours_err']:.2e} | {r['ours_s']:.2f} ({r['ours_cpu']:.2f}) |"
        if have_hj:
            err = f"{r['hj_err']:.2e}" if r["hj_err"] is not None else "no capture"
            line += (f" {err} | {r['hj_s']:.2f} ({r['hj_cpu']:.2f}) / {r['hj_cold_s']:.2f} |"
                     f" {r['hj_s'] / r['ours_s']:.2f} |")
        print(line)
    print("\nvortex errors are against zenswarm's solution on the finest grid (no closed form; 0 there by definition).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
