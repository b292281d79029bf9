"""What one web-console scene costs the server (docs/console.md): cells, heat map and contours for
coverage, ZVD cells and the wind grid for pursuit; time (minimum of repeats) and JSON size; and the
look back: a 200-robot run's last 10 minutes at 5 Hz held by the console, and the scene of a moment
10 minutes back (``GET /api/scene?t=``), the history's lookup and the scene recomputed, as JSON.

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


def look_back(domain, density, rng, n: int = 200, span_s: float = 600.0, rate_hz: float = 5.0) -> None:
    """A console's history of an n-robot run (random walks), filled as the live side fills it, and
    the scene of its oldest moment."""
    from zenswarm.operator.web.history import History, scene_at
    from zenswarm.operator.web.live import World

    h = History(density, span_s=span_s, every_s=1.0 / rate_hz)
    pos = rng.uniform(0.05, 0.95, (n, 2))
    t0 = time.perf_counter()
    for k in range(int(span_s * rate_hz) + 1):
        pos = np.clip(pos + rng.normal(0, 0.003, pos.shape), 0.01, 0.99)
        h.record(k / rate_hz, range(n), pos)
        h.record_error(k / rate_hz, 0.1)
    fill_us = 1e6 * (time.perf_counter() - t0) / len(h.times)
    held = sum(s.xy.nbytes + s.ids.nbytes for s in h.snaps)
    world = World("coverage", np.asarray(domain, dtype=float), density)
    oldest = h.span()[0] + 0.1
    ms = best_ms(lambda: json.dumps(scene_at(world, h, oldest, "bench"), separators=(",", ":")))
    size = len(json.dumps(scene_at(world, h, oldest, "bench"), separators=(",", ":")))
    print(f"look back, N = {n}: {len(h.times)} snapshots over {span_s:.0f} s at {rate_hz:g} Hz, "
          f"{held / 2**20:.1f} MiB of positions, {fill_us:.0f} us per snapshot to record; "
          f"the scene {span_s / 60:.0f} min back: {ms:.1f} ms with its JSON ({size / 1024:.0f} KiB)")


def main() -> None:
    from zenswarm.core.scenario import load_scenario
    from zenswarm.core.wind import wind_from_dict
    from zenswarm.operator.web import scene

    scn = load_scenario("scenarios/coverage.toml")
    domain, density = scn.domain_polygon(), scn.density_field()
    rng = np.random.default_rng(1)
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores, shared)")
    scene.coverage_scene(domain, [0, 1, 2], rng.uniform(0, 1, (3, 2)), density, 0.0)    # warm the compiled loops
    for n in (6, 12, 50, 200, 1000):
        pos = rng.uniform(0.02, 0.98, (n, 2))
        ms = best_ms(lambda: scene.coverage_scene(domain, list(range(n)), pos, density, 1.0))
        heat = best_ms(lambda: scene.heat_grid(domain, density, 1.0))
        out = scene.coverage_scene(domain, list(range(n)), pos, density, 1.0)
        dumped = best_ms(lambda: json.dumps(out, separators=(",", ":")))
        size = len(json.dumps(out, separators=(",", ":")))
        print(f"coverage N = {n:4d}: scene {ms:6.1f} ms (heat map + contours {heat:4.1f} ms) + JSON {dumped:4.1f} ms, "
              f"{size / 1024:5.1f} KiB")
    look_back(domain, density, rng)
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
