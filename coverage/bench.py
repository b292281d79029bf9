"""Per-agent step benchmark (``zenswarm coverage bench``, ``benchmarks/coverage_step.py``).

One agent's whole step (cell from 6-8 neighbours + area integrals + dc/dt + dc/dp blocks) by the
adaptive quadrature, against two centroid-only baselines on the same cells:

- Monte Carlo: 10^4 uniform samples in the cell's bounding box, kept if inside the cell, weighted
  by phi (what the public research script does, per cell);
- Monte Carlo over the domain: 10^4 uniform samples of the whole domain, each given to the nearest
  of the agent and its neighbours (the research script's estimator: ~10^4 / n samples per cell);
- raster: the 256^2 pixel centres of the domain's bounding box, each given to the nearest of the
  agent and its neighbours, weighted by phi.

Errors are max-norm centroid errors, divided by the domain size, against an independent reference:
the same cell split into 4^3 sub-triangles per fan triangle with a fixed 20 x 20 collapsed rule
(other points, no adaptivity); its own spread is reported against a 4^4-split 16 x 16 version. Times are medians over agents of the
minimum over repeats. The quadrature rows are the compiled kernels (``coverage.kernels``) called
through ``local_quantities``, Python wrapping included.

``startup`` times fresh processes on an empty numba cache of their own (``NUMBA_CACHE_DIR``): the
first one compiles the kernels (first-use compile time), the second finds them cached (cached
start-up: import, cache load and the first step, what each agent process pays).
"""

from __future__ import annotations

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

import numba
import numpy as np

from zenswarm.core.density import density_from_dict
from zenswarm.coverage.cells import voronoi_cell
from zenswarm.coverage.integrals import local_quantities
from zenswarm.coverage.quadrature import fan_triangles, fixed_rule_points, split4

DOMAIN = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
DENSITY = {"floor": 0.05, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [0.3, 0.4], "sigma": 0.12, "velocity": [0.02, 0.0]},
    {"name": "b", "weight": 0.6, "cov": [[0.02, 0.006], [0.006, 0.01]],
     "orbit": {"center": [0.6, 0.6], "radius": 0.1, "omega": 0.5}},
    {"name": "c", "weight": 0.4, "mean": [0.7, 0.2], "sigma": 0.08},
]}


def _best_of(fn, repeats: int) -> tuple[float, object]:
    best, out = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def reference_centroid(cell, density, t, splits: int = 3, order: int = 20) -> np.ndarray:
    tris = fan_triangles(cell.polygon)
    for _ in range(splits):
        tris = split4(tris)
    pts, w = fixed_rule_points(tris, order)
    w = w.ravel() * density.phi(pts, t)
    return (w @ pts) / w.sum()


def monte_carlo_centroid(cell, density, t, rng, samples: int = 10_000) -> np.ndarray:
    lo, hi = cell.polygon.min(axis=0), cell.polygon.max(axis=0)
    q = rng.uniform(lo, hi, size=(samples, 2))
    e = np.roll(cell.polygon, -1, axis=0) - cell.polygon
    d = q[:, None, :] - cell.polygon[None]
    inside = np.all(e[:, 0] * d[..., 1] - e[:, 1] * d[..., 0] >= 0, axis=1)
    q = q[inside]
    w = density.phi(q, t)
    return (w @ q) / w.sum()


def domain_monte_carlo_centroid(p_i, neighbor_positions: np.ndarray, density, t, rng,
                                samples: int = 10_000) -> np.ndarray:
    lo, hi = DOMAIN.min(axis=0), DOMAIN.max(axis=0)
    q = rng.uniform(lo, hi, size=(samples, 2))
    agents = np.vstack([p_i, neighbor_positions])
    d2 = ((q[:, None, :] - agents[None]) ** 2).sum(axis=2)
    q = q[np.argmin(d2, axis=1) == 0]
    w = density.phi(q, t)
    return (w @ q) / w.sum()


def raster_centroid(p_i, neighbor_positions: np.ndarray, density, t, pixels: int = 256) -> np.ndarray:
    lo, hi = DOMAIN.min(axis=0), DOMAIN.max(axis=0)
    xs = lo[0] + (np.arange(pixels) + 0.5) * (hi[0] - lo[0]) / pixels
    ys = lo[1] + (np.arange(pixels) + 0.5) * (hi[1] - lo[1]) / pixels
    q = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    agents = np.vstack([p_i, neighbor_positions])
    d2 = ((q[:, None, :] - agents[None]) ** 2).sum(axis=2)
    q = q[np.argmin(d2, axis=1) == 0]
    w = density.phi(q, t)
    return (w @ q) / w.sum()


_STARTUP = """
import json, time
t0 = time.perf_counter()
from zenswarm.core.density import Density
from zenswarm.coverage.compiled import ensure_compiled
from zenswarm.coverage.integrals import local_quantities
t1 = time.perf_counter()
compiled = ensure_compiled()
t2 = time.perf_counter()
local_quantities([[0, 0], [1, 0], [1, 1], [0, 1]], [0.25, 0.5], {1: [0.75, 0.5]}, Density(1.0), 0.0)
t3 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "compile_s": t2 - t1, "first_step_s": t3 - t2, "to_first_step_s": t3 - t0,
                  "compiled": compiled}))
"""


def measure_startup() -> dict:
    """First use on a cold cache, then a fresh process on the warm cache (module docstring)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for name in ("cold", "cached"):
            t0, before = time.perf_counter(), resource.getrusage(resource.RUSAGE_CHILDREN)
            proc = subprocess.run([sys.executable, "-c", _STARTUP], env=env, capture_output=True, text=True, check=True)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
            out[name] = {**json.loads(proc.stdout), "process_s": time.perf_counter() - t0, "process_cpu_s": cpu}
    out["load_avg"] = [round(x, 2) for x in os.getloadavg()]
    return out


def run_bench(n_agents: int = 60, measured: int = 20, repeats: int = 5, tols=(1e-8, 1e-10), seed: int = 7,
              t: float = 1.0, startup: bool = True) -> dict:
    density = density_from_dict(DENSITY)
    rng = np.random.default_rng(seed)
    positions = rng.uniform(0.02, 0.98, size=(n_agents, 2))
    cand = _delaunay_neighbours(positions)
    chosen = [i for i in range(n_agents) if 6 <= len(cand[i]) <= 8][:measured]
    size = float(np.ptp(DOMAIN, axis=0).max())
    neigh = {i: {j: positions[j] for j in cand[i]} for i in chosen}
    cells = {i: voronoi_cell(DOMAIN, positions[i], neigh[i]) for i in chosen}
    ref = {i: reference_centroid(cells[i], density, t) for i in chosen}
    ref_spread = max(float(np.abs(ref[i] - reference_centroid(cells[i], density, t, 4, 16)).max())
                     for i in chosen) / size

    rows = {}
    for tol in tols:
        times, errs = [], []
        for i in chosen:
            dt, q = _best_of(lambda: local_quantities(DOMAIN, positions[i], neigh[i], density, t, tol), repeats)
            times.append(dt)
            errs.append(float(np.abs(q.centroid - ref[i]).max()) / size)
        rows[f"quadrature tol={tol:g} (cell+integrals+dc/dt+dc/dp)"] = _row(times, errs)
    times, errs = [], []
    for i in chosen:
        def mc():
            cell = voronoi_cell(DOMAIN, positions[i], neigh[i])
            return monte_carlo_centroid(cell, density, t, rng)
        dt, c = _best_of(mc, repeats)
        times.append(dt)
        errs.append(float(np.abs(c - ref[i]).max()) / size)
    rows["monte carlo 1e4 samples (cell+centroid)"] = _row(times, errs)
    times, errs = [], []
    for i in chosen:
        nb = np.array(list(neigh[i].values()))
        dt, c = _best_of(lambda: domain_monte_carlo_centroid(positions[i], nb, density, t, rng), repeats)
        times.append(dt)
        errs.append(float(np.abs(c - ref[i]).max()) / size)
    rows["monte carlo 1e4 over the domain (nearest agent)"] = _row(times, errs)
    times, errs = [], []
    for i in chosen:
        nb = np.array(list(neigh[i].values()))
        dt, c = _best_of(lambda: raster_centroid(positions[i], nb, density, t), repeats)
        times.append(dt)
        errs.append(float(np.abs(c - ref[i]).max()) / size)
    rows["raster 256^2 (centroid only)"] = _row(times, errs)
    counts = [len(cand[i]) for i in chosen]
    step = rows[f"quadrature tol={tols[0]:g} (cell+integrals+dc/dt+dc/dp)"]
    monte_carlo = rows["monte carlo 1e4 samples (cell+centroid)"]
    return {
        "conditions": {
            "agents_total": n_agents, "agents_measured": len(chosen), "neighbors_min": min(counts),
            "neighbors_max": max(counts), "gaussians": len(density.components), "t": t, "repeats": repeats, "tols": list(tols),
            "reference_spread": ref_spread, "numpy": np.__version__,
            "python": platform.python_version(), "load_avg": [round(x, 2) for x in os.getloadavg()],
            "cpu_count": os.cpu_count(), "numba": numba.__version__,
        },
        "methods": rows,
        "step_vs_monte_carlo": monte_carlo["median_ms"] / step["median_ms"],
        "startup": measure_startup() if startup else None,
    }


def _delaunay_neighbours(positions: np.ndarray) -> list[list[int]]:
    """Each agent's Delaunay neighbours: what an agent hears of (6-8 for most) and passes to its step."""
    from scipy.spatial import Delaunay

    indptr, indices = Delaunay(positions).vertex_neighbor_vertices
    return [indices[indptr[i]:indptr[i + 1]].tolist() for i in range(len(positions))]


def _row(times, errs) -> dict:
    return {"median_ms": 1e3 * float(np.median(times)), "p90_ms": 1e3 * float(np.percentile(times, 90)),
            "median_centroid_error": float(np.median(errs)), "max_centroid_error": float(np.max(errs))}


def format_bench(result: dict) -> str:
    c = result["conditions"]
    lines = [f"per-agent coverage step: {c['agents_measured']} agents of {c['agents_total']} "
             f"({c['neighbors_min']}-{c['neighbors_max']} neighbours), {c['gaussians']} Gaussians, t = {c['t']}",
             f"numpy {c['numpy']}, python {c['python']}, {c['cpu_count']} cpus, load {c['load_avg']}, "
             f"best of {c['repeats']}; reference spread {c['reference_spread']:.1e}",
             f"{'method':<52} {'median ms':>10} {'p90 ms':>8} {'median err':>11} {'max err':>9}"]
    for name, r in result["methods"].items():
        lines.append(f"{name:<52} {r['median_ms']:>10.3f} {r['p90_ms']:>8.3f} "
                     f"{r['median_centroid_error']:>11.1e} {r['max_centroid_error']:>9.1e}")
    lines.append(f"compiled step (tol {c['tols'][0]:g}) vs Monte Carlo 1e4 in the cell: "
                 f"{result['step_vs_monte_carlo']:.1f}x faster")
    st = result["startup"]
    if st is not None:
        cold, cached = st["cold"], st["cached"]
        lines.append(f"first use, cold cache: compile {cold['compile_s']:.2f} s wall (to first step "
                     f"{cold['to_first_step_s']:.2f} s; process {cold['process_s']:.2f} s wall, {cold['process_cpu_s']:.2f} s CPU)")
        lines.append(f"cached start-up: to first step {cached['to_first_step_s']:.3f} s wall (import {cached['import_s']:.3f} s, "
                     f"cache load + first step {cached['compile_s'] + cached['first_step_s']:.3f} s; process "
                     f"{cached['process_s']:.2f} s wall, {cached['process_cpu_s']:.2f} s CPU); load {st['load_avg']}")
    return "\n".join(lines)
