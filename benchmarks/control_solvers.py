"""Benchmark: time per GT-DDP iteration (pendulum, quadrotor; discrete and continuous) and per
FBSDE least-squares Monte Carlo solve against the number of paths.

    python benchmarks/control_solvers.py [--quick]

Each figure is the minimum over repeats (the machine may be shared; the load is printed).
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time

import numpy as np
import scipy


def conditions() -> str:
    load = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    cpu = next((line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name")),
               platform.processor()) if os.path.exists("/proc/cpuinfo") else platform.processor()
    return (f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
            f"{os.cpu_count()} cpus ({cpu})\nuptime: {load}")


def per_iteration(solve, problem, settings, repeats):
    best = np.inf
    for _ in range(repeats):
        result = solve(problem, settings)
        secs = result.info["seconds"]
        if secs:
            best = min(best, min(secs))
    return best, result


def main(quick: bool = False) -> None:
    from zenswarm.control.ddp.continuous import solve_continuous
    from zenswarm.control.ddp.discrete import solve_discrete
    from zenswarm.control.ddp.problem import discretize
    from zenswarm.control.ddp.settings import DDPSettings
    from zenswarm.control.ddp.systems.pendulum import pendulum
    from zenswarm.control.ddp.systems.quadrotor import quadrotor
    from zenswarm.control.fbsde.examples import report_linear

    print("# control solvers benchmark")
    print(conditions())
    repeats = 1 if quick else 3
    print("\n## GT-DDP: seconds per iteration (min over iterations and repeats; complex-step derivatives)")
    print(f"{'case':38s} {'steps':>5s} {'s/iter':>9s} {'iters':>5s} {'final cost':>12s}")
    cases = [
        ("pendulum discrete", solve_discrete, discretize(pendulum()), DDPSettings(max_iterations=30)),
        ("pendulum continuous (gamma 0.8)", solve_continuous, pendulum(), DDPSettings(max_iterations=30)),
        ("quadrotor continuous (gamma 0.5)", solve_continuous, quadrotor(),
         DDPSettings(max_iterations=3 if quick else 10)),
        ("quadrotor discrete, dt 0.005", solve_discrete, discretize(quadrotor(steps=400)),
         DDPSettings(max_iterations=2 if quick else 4)),
    ]
    for name, solve, problem, settings in cases:
        best, result = per_iteration(solve, problem, settings, repeats)
        print(f"{name:38s} {problem.steps:5d} {best:9.4f} {result.iterations:5d} {result.costs[-1]:12.6g}")
    print("\n## FBSDE LSMC: report linear example (Q = 50,000, dt = 0.004, 250 steps, basis [1, x, x^2])")
    print(f"{'paths':>7s} {'s/solve':>9s} {'us/path/step':>13s} {'V(0, x0)':>10s}")
    paths_list = [500, 1000, 2000, 4000] if quick else [500, 1000, 2000, 4000, 8000, 16000, 32000]
    times = []
    for paths in paths_list:
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = report_linear(50_000.0, paths=paths, dt=0.004, seed=0)
            best = min(best, time.perf_counter() - t0)
        times.append(best)
        print(f"{paths:7d} {best:9.4f} {1e6 * best / paths / 250:13.3f} {result.value_at_x0:10.4f}")
    slope = np.polyfit(np.log(paths_list), np.log(times), 1)[0]
    print(f"log-log slope of time vs paths: {slope:.2f} (1 = linear; below 1 while per-step overhead dominates)")
    print("\n## FBSDE LSMC, 2-D linear game, 6 basis functions, 100 steps: regression solver")
    from zenswarm.control.fbsde.bases import make_basis
    from zenswarm.control.fbsde.game import linear_game
    from zenswarm.control.fbsde.lsmc import LSMCSettings, solve_lsmc

    game = linear_game(np.array([[0.0, 1.0], [-0.5, -0.2]]), np.array([[0.0], [1.0]]), np.array([[0.3], [0.5]]),
                       0.5 * np.eye(2), [[1.0]], [[5.0]], np.diag([2.0, 1.0]))
    for solver in ("lstsq", "normal"):
        for paths in (2000, 8000):
            best = np.inf
            for _ in range(repeats):
                t0 = time.perf_counter()
                solve_lsmc(game, [1.0, 0.5], make_basis("poly", 2, 2),
                           LSMCSettings(dt=0.01, paths=paths, seed=0, x0_spread=0.5, solver=solver))
                best = min(best, time.perf_counter() - t0)
            print(f"  {solver:7s} {paths:6d} paths: {best:.4f} s")
    print("  (OPENBLAS_NUM_THREADS =", os.environ.get("OPENBLAS_NUM_THREADS", "unset"),
          "; on a loaded machine the multi-threaded SVD in lstsq can be several times slower)")
    print(f"\nuptime after: {subprocess.run(['uptime'], capture_output=True, text=True).stdout.strip()}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
