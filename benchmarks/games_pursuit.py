"""Per-call cost of the live pursuit laws and of the Zermelo-Voronoi update (issue 4, item 8).

Run: python benchmarks/games_pursuit.py [--repeats 7]
Each figure is the minimum over repeats of the mean over a batch of calls (pymunk-style), so it
measures the code rather than the machine's other load; the load is printed beside it.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import scipy

from zenswarm.core.wind import REPORT_VORTICES, UniformWind, wind_from_dict
from zenswarm.games import zermelo as z
from zenswarm.games import zvd as Z
from zenswarm.games.problems import DATA, load_zvd_problem
from zenswarm.games.relay import RelaySettings, simulate_relay


def per_call(fn, calls: int, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    r = args.repeats
    print(f"python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
          f"load average {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"on {os.cpu_count()} cores; minimum of {r} repeats")
    rows = []
    own, tgt = np.array([2.52, 0.0]), np.array([-1.0, -1.3])
    const, report = UniformWind((-0.3, 0.3)), UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))
    rows.append(("pursuit_command, constant wind", per_call(lambda: z.pursuit_command(own, tgt, const, 1.0, 1.0), 2000, r)))
    rows.append(("pursuit_command, w(t) of section 3.4", per_call(lambda: z.pursuit_command(own, tgt, report, 1.0, 1.0), 300, r)))
    rows.append(("pursuit_command, w(t), moving target", per_call(
        lambda: z.pursuit_command(own, tgt, report, 1.0, 1.0, [-0.4, -0.5]), 300, r)))
    rows.append(("pure_pursuit_command", per_call(lambda: z.pure_pursuit_command(own, tgt, 1.0), 5000, r)))
    vortex = wind_from_dict(REPORT_VORTICES)
    rows.append(("pursuit_command, 3-vortex wind (shooting)", per_call(
        lambda: z.pursuit_command([0.0, 0.0], [3.0, 1.0], vortex, 0.0, 1.0), 1, max(1, r // 3))))

    prob = load_zvd_problem(DATA / "zvd_report.toml")
    P0 = np.array(prob.pursuers.positions)
    rows.append(("pursuit_command, 3-vortex wind, method=frozen", per_call(
        lambda: z.pursuit_command([0.0, 0.0], [3.0, 1.0], vortex, 0.0, 1.0, method="frozen"), 2000, r)))
    rows.append(("active_pursuer, 12 pursuers, w(t)", per_call(lambda: Z.active_pursuer(P0, tgt, report, 1.0, 1.0), 100, r)))
    rows.append(("active_pursuer, 12 pursuers, constant w", per_call(lambda: Z.active_pursuer(P0, tgt, const, 1.0, 1.0), 1000, r)))
    # the relay's real sequence of diagrams: replay its positions step by step
    relay = simulate_relay(P0, prob.target.position, prob.target.velocity, report, 1.0, RelaySettings(t_max=6.0))
    frames = relay.pursuers

    def incremental():
        d = Z.build_zvd(frames[0], report, 0.0, 1.0)
        for k in range(1, len(frames)):
            d, _ = Z.update_zvd(d, frames[k], relay.times[k], order=[int(relay.active[k - 1])])
        return d

    def rebuild():
        for k in range(1, len(frames)):
            Z.build_zvd(frames[k], report, relay.times[k], 1.0)

    def qhull():
        from scipy.spatial import Delaunay

        for k in range(1, len(frames)):
            Delaunay(frames[k])

    n = len(frames) - 1
    reps = max(1, r // 2)
    rows.append((f"ZVD update, Algorithm 1 (per step, {n} steps)", per_call(incremental, 1, reps) / n))
    rows.append(("ZVD rebuild from scratch (per step)", per_call(rebuild, 1, reps) / n))
    rows.append(("  reference: scipy Delaunay (Qhull) of 12 points", per_call(qhull, 1, reps) / n))
    d = incremental()
    rows.append(("ZVD locate (one root + Delaunay walk), w(t)", per_call(lambda: d.locate(tgt), 200, r)))
    width = max(len(name) for name, _ in rows)
    for name, seconds in rows:
        print(f"{name:<{width}}  {seconds * 1e6:10.1f} us")


if __name__ == "__main__":
    main()
