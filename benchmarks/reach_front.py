"""Benchmark: the reach game's front solve, zenswarm (numba) vs hj_reachability (JAX), same problem.

    python benchmarks/reach_front.py [--grids 101,201,401] [--cases uniform,vortex] [--repeat 2]
                                     [--reference-grid 401] [--no-hj] [--no-compile-time] [--json]

For each case (scenarios/reach_uniform.toml: uniform w(t), analytic time to capture;
scenarios/reach_vortex.toml: the report's three vortices, error against zenswarm on the finest grid,
``--reference-grid`` or the finest of ``--grids``) and grid, both solvers advance the same two fronts
(eqs. 126-127) from the same start ellipses at t0 with WENO5 + TVD-RK3 at CFL 0.75; the time to
capture is read from both by the same sub-cell set-inclusion test (reach/capture.py). zenswarm: its
default settings (compiled WENO5 + local Lax-Friedrichs stages, float32, narrow band 24 cells inside
and 24 ahead with each front clipped at its flat bottom, each front its own CFL steps between
inclusion tests; one thread). hj_reachability: its 'very_high' preset (WENO5,
TVD-RK3, global Lax-Friedrichs; JAX's default float32), one solve per front, outputs every 0.1 s.
Both timed warm, as the minimum of ``--repeat`` runs in this one invocation; zenswarm's compile
time (first use with an empty numba cache) and cached first use are measured apart, in fresh
processes, and hj's cold run (with its JIT compilation) is printed beside its warm one.

``--json`` prints only a JSON list on stdout, one object per case and grid (``case``, ``grid``,
``zenswarm_wall_s``, ``hj_wall_s``, ``zenswarm_error``, ``hj_error`` and the conditions); the
conditions and a table go to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
#: first use in a fresh process: import, compile (or load from the cache) and one small solve,
#: then the same solve again warm; prints both (wall, CPU) pairs
FIRST_USE = """
import time
t, c = time.perf_counter(), time.process_time()
from zenswarm.reach.capture import solve_capture
from zenswarm.reach.scenario import load_problem
prob = load_problem(%r, 41)
solve_capture(prob.game, prob.settings, keep_history=False)
first, first_cpu = time.perf_counter() - t, time.process_time() - c
t, c = time.perf_counter(), time.process_time()
solve_capture(prob.game, prob.settings, keep_history=False)
print(first, first_cpu, time.perf_counter() - t, time.process_time() - c)
"""


def load() -> float:
    return round(os.getloadavg()[0], 2)


def first_use(scenario: Path) -> dict:
    """Compile time (empty numba cache) and cached first use, each less a warm run of the same solve."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        out = {}
        for key in ("zenswarm_compile", "zenswarm_cached_load"):
            run = subprocess.run([sys.executable, "-c", FIRST_USE % str(scenario)], capture_output=True, text=True,
                                 env=env, check=True)
            first, first_cpu, warm, warm_cpu = map(float, run.stdout.split())
            out[f"{key}_s"], out[f"{key}_cpu_s"] = round(first - warm, 3), round(first_cpu - warm_cpu, 3)
    return out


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

    if spec["kind"] == "uniform":
        # the shipped uniform scenario's expressions, written for JAX
        return lambda x, t: jnp.array([0.1 - 0.1 * jnp.cos(0.5 * t), -0.05 * jnp.sin(0.3 * t)])
    centers = jnp.array([v["center"] for v in spec["vortices"]])
    radii = jnp.array([v["radius"] for v in spec["vortices"]])
    mats = jnp.array([v["A"] for v in spec["vortices"]])
    w0 = jnp.array(spec.get("w0", [0.0, 0.0]))

    def wind(x, t):
        d = x - centers
        omega = 1.0 / jnp.maximum(radii**2, jnp.sum(d * d, axis=-1))
        return w0 + jnp.einsum("n,nij,nj->i", omega, mats, d)

    return wind


def hj_run(game, wind_spec, t0, T_guess, dt_out, repeat):
    """Both fronts with hj_reachability; returns (ttc, warm s, cold s, warm CPU s)."""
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
    grid = hj.Grid.from_lattice_parameters_and_boundary_conditions(hj.sets.Box(np.array(g.lo), np.array(g.hi)), g.shape)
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


def conditions(have_hj: bool) -> str:
    import numba

    text = f"numpy {np.__version__}, numba {numba.__version__}, python " \
           f"{platform.python_version()}, {platform.machine()}, {os.cpu_count()} cores"
    if have_hj:
        import hj_reachability
        import jax

        text += f"; hj_reachability {getattr(hj_reachability, '__version__', '?')}, jax {jax.__version__} " \
                f"({jax.devices()[0].platform})"
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grids", default="101,201,401")
    ap.add_argument("--cases", default="uniform,vortex")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--reference-grid", type=int, default=401, help="vortex: zenswarm's grid taken as the truth")
    ap.add_argument("--no-hj", action="store_true")
    ap.add_argument("--no-compile-time", action="store_true", help="skip the two fresh-process first-use runs")
    ap.add_argument("--json", action="store_true", help="only a JSON list on stdout; the rest on stderr")
    args = ap.parse_args(argv)
    from zenswarm.reach.scenario import load_problem

    info = sys.stderr if args.json else sys.stdout
    say = lambda *a: print(*a, file=info, flush=True)  # noqa: E731
    grids = [int(n) for n in args.grids.split(",")]
    have_hj = False
    if not args.no_hj:
        try:
            import hj_reachability  # noqa: F401

            have_hj = True
        except ImportError as exc:
            say(f"hj_reachability not importable ({exc}); install the 'bench' extra to compare. Skipping it.")
    say(conditions(have_hj))
    compile_times = dict.fromkeys(["zenswarm_compile_s", "zenswarm_compile_cpu_s", "zenswarm_cached_load_s",
                                   "zenswarm_cached_load_cpu_s"])
    if not args.no_compile_time:
        compile_times = first_use(ROOT / "scenarios" / "reach_uniform.toml")
        say("zenswarm first use in a fresh process (import and a 41^2 solve, less the solve's warm time): "
            f"{compile_times['zenswarm_compile_s']:.2f} s ({compile_times['zenswarm_compile_cpu_s']:.2f} s CPU) with "
            f"an empty numba cache (compiling), {compile_times['zenswarm_cached_load_s']:.2f} s "
            f"({compile_times['zenswarm_cached_load_cpu_s']:.2f} s CPU) from the cache")
    say(f"load average before: {os.getloadavg()}")
    rows = []
    for case in args.cases.split(","):
        path = ROOT / "scenarios" / f"reach_{case}.toml"
        wind_spec = tomllib.loads(path.read_text())["wind"]
        warm_prob = load_problem(path, 41)
        ours(warm_prob.game, warm_prob.settings, 1)  # first use in this process: untimed
        exact, ref_grid = math.nan, None
        if case == "uniform":
            exact = load_problem(path, grids[0]).analytic_ttc()
        else:  # no closed form: zenswarm's own finest grid
            ref_grid = max(grids + [args.reference_grid])
            if ref_grid not in grids:
                prob = load_problem(path, ref_grid)
                exact = ours(prob.game, prob.settings, 1)[0]
        case_rows = []
        for n in sorted(grids):
            prob = load_problem(path, n)
            ttc, wall, steps, t0, cpu = ours(prob.game, prob.settings, args.repeat)
            row = {"case": case, "grid": n, "zenswarm_wall_s": round(wall, 4), "zenswarm_cpu_s": round(cpu, 4),
                   "zenswarm_ttc": ttc, "zenswarm_steps": steps, "reference_grid": ref_grid, "hj_wall_s": None,
                   "hj_error": None}  # hj's keys stay (null) without hj_reachability
            if have_hj:
                guess = exact if math.isfinite(exact) else ttc
                h_ttc, warm, cold, hcpu = hj_run(prob.game, wind_spec, t0, 1.15 * guess, 0.1, args.repeat)
                row.update(hj_wall_s=round(warm, 4), hj_cpu_s=round(hcpu, 4), hj_cold_s=round(cold, 4),
                           hj_ttc=None if h_ttc is None else float(h_ttc), wall_ratio_hj_over_zenswarm=round(warm / wall, 3))
            row.update(load_avg=load(), **compile_times)
            case_rows.append(row)
        if ref_grid in grids:
            exact = case_rows[-1]["zenswarm_ttc"]
        for row in case_rows:
            row["zenswarm_error"] = abs(row["zenswarm_ttc"] - exact)
            if have_hj:
                row["hj_error"] = None if row["hj_ttc"] is None else abs(row["hj_ttc"] - exact)
            say(row)
        rows.extend(case_rows)
    say(f"load average after: {os.getloadavg()}")
    say("\n| case | grid | zenswarm error | zenswarm wall s (CPU s) |"
        + (" hj error | hj wall s warm (CPU s) / cold | wall ratio hj/zenswarm |" if have_hj else ""))
    say("|---" * (7 if have_hj else 4) + "|")
    for r in rows:
        line = f"| {r['case']} | {r['grid']}^2 | {r['zenswarm_error']:.2e} | {r['zenswarm_wall_s']:.2f} ({r['zenswarm_cpu_s']:.2f}) |"
        if have_hj:
            err = f"{r['hj_error']:.2e}" if r["hj_error"] is not None else "no capture"
            line += f" {err} | {r['hj_wall_s']:.2f} ({r['hj_cpu_s']:.2f}) / {r['hj_cold_s']:.2f} | " \
                    f"{r['wall_ratio_hj_over_zenswarm']:.2f} |"
        say(line)
    say("uniform errors: against the analytic time to capture; vortex: against zenswarm on the reference grid.")
    if args.json:
        print(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
