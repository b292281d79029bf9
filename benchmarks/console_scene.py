"""What one web-console scene costs the server (docs/console.md): cells, heat map and contours for
coverage, ZVD cells and the wind grid for pursuit; time (minimum of repeats) and JSON size.

    python benchmarks/console_scene.py
"""

from __future__ import annotations

import json
import os
import time

import numpy as np


def best_ms(fn, repeats: int = 7) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1000 * min(times)


def main() -> None:
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.wind import wind_from_dict
    from zenswarm.operator.web import scene

    scn = load_scenario("scenarios/coverage.toml")
    domain, density = scn.domain_polygon(), scn.density_field()
    rng = np.random.default_rng(1)
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores, shared)")
    scene.coverage_scene(domain, [0, 1, 2], rng.uniform(0, 1, (3, 2)), density, 0.0)    # warm the compiled loops
    for n in (6, 12, 50):
        pos = rng.uniform(0.02, 0.98, (n, 2))
        ms = best_ms(lambda: scene.coverage_scene(domain, list(range(n)), pos, density, 1.0))
        heat = best_ms(lambda: scene.heat_grid(domain, density, 1.0))
        size = len(json.dumps(scene.coverage_scene(domain, list(range(n)), pos, density, 1.0), separators=(",", ":")))
        print(f"coverage N = {n:3d}: scene {ms:6.1f} ms (heat map + contours {heat:5.1f} ms), {size / 1024:5.1f} KiB JSON")
    pw = load_scenario("scenarios/pursuit_wind.toml")
    P = np.array(pw.agents.positions, dtype=float)
    wind = wind_from_dict(pw.wind)
    ms = best_ms(lambda: scene.pursuit_scene(pw.domain_polygon(), list(range(len(P))), P, [11], (4.0, 4.0), wind, 1.0, 1.0),
                 repeats=3)
    size = len(json.dumps(scene.pursuit_scene(pw.domain_polygon(), list(range(len(P))), P, [11], (4.0, 4.0), wind, 1.0, 1.0)))
    print(f"pursuit {len(P)} UAVs: scene {ms:6.1f} ms, {size / 1024:5.1f} KiB JSON")
    print(f"load average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
