"""The compiled coverage step against independent references: the numpy path it replaced, dense cubature.

Finite differences of the centroid map (dc/dp, dc/dt) are in test_coverage_integrals.py; they run
on the same kernels.
"""

import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from coverage_reference import reference_local_quantities

from zenswarm.core.density import density_from_dict
from zenswarm.coverage import kernels
from zenswarm.coverage.compiled import cache_dir
from zenswarm.coverage.integrals import (
    delaunay_candidates,
    global_quantities,
    local_quantities,
    stacked_quantities,
)
from zenswarm.coverage.laws import LAW_MODES, jacobian, stacked_velocities, velocities
from zenswarm.coverage.quadrature import fan_triangles, fixed_rule_points, split4

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
HEXAGON = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]]) * 0.5 + 0.5
MIXTURE = density_from_dict({"floor": 0.05, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [0.3, 0.4], "sigma": 0.12, "velocity": [0.05, 0.02]},
    {"name": "b", "weight": 0.6, "sigma": 0.09, "orbit": {"center": [0.6, 0.6], "radius": 0.15, "omega": 0.7}},
    {"name": "c", "weight": 0.4, "cov": [[0.02, 0.006], [0.006, 0.01]], "mean": [0.75, 0.25],
     "weight_ramp": {"t0": 0.0, "t1": 2.0, "to": 1.0}},
]})


def configurations():
    for seed, domain in ((0, SQUARE), (1, SQUARE), (2, HEXAGON), (3, SQUARE)):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(4, 25))
        pts = rng.uniform(0.2, 0.8, size=(n, 2)) if domain is HEXAGON else rng.uniform(0, 1, size=(n, 2))
        yield domain, pts, float(rng.uniform(0, 3))


@pytest.mark.parametrize("tol", [1e-8, 1e-10, 1e-12])
def test_kernel_equals_the_numpy_reference(tol):
    """Every agent, every neighbour given (far ones included): the same cells exactly, and the
    integrals within what ``tol`` promises of the reference at 1e-13 (to round-off from 1e-10 on)."""
    close = max(tol, 1e-13)
    for domain, pts, t in configurations():
        for i in range(len(pts)):
            nb = {j + 100: pts[j] for j in range(len(pts)) if j != i}      # ids that are not indices
            q = local_quantities(domain, pts[i], nb, MIXTURE, t, tol)
            ref = reference_local_quantities(domain, pts[i], nb, MIXTURE, t, 1e-13)
            assert np.array_equal(q.cell.polygon, ref["polygon"]), f"agent {i}: the clipping differs"
            assert q.cell.neighbors == tuple(ref["faces"]) == tuple(q.dcdp)
            for j, seg in ref["faces"].items():
                assert np.array_equal(q.cell.faces[j], seg)
            m = ref["mass"]
            assert q.mass == pytest.approx(m, rel=close)
            assert np.allclose(q.centroid, ref["centroid"], rtol=0, atol=close)
            assert np.allclose(q.dcdt, ref["dcdt"], rtol=0, atol=10 * close)
            assert q.cost == pytest.approx(ref["cost"], rel=10 * close)
            assert q.mass_rate == pytest.approx(ref["mass_rate"], rel=0, abs=10 * close * m)   # to tol of m
            assert np.allclose(q.dcdp_self, ref["dcdp_self"], rtol=0, atol=100 * close)
            for j, block in ref["dcdp"].items():
                assert np.allclose(q.dcdp[j], block, rtol=0, atol=100 * close)


def test_kernel_equals_dense_fixed_cubature():
    """No adaptivity at all: a 20 x 20 collapsed rule on each fan triangle split 4^4 times."""
    for domain, pts, t in configurations():
        for i in range(0, len(pts), 3):
            q = local_quantities(domain, pts[i], {j: pts[j] for j in range(len(pts)) if j != i}, MIXTURE, t, 1e-12)
            tris = fan_triangles(q.cell.polygon)
            for _ in range(4):
                tris = split4(tris)
            x, w = fixed_rule_points(tris, 20)
            phi, rate = MIXTURE.phi_and_rate(x, t)
            w = w.ravel()
            m = w @ phi
            c = (w * phi) @ x / m
            assert q.mass == pytest.approx(m, rel=1e-13)
            assert np.allclose(q.centroid, c, rtol=0, atol=1e-13)
            assert np.allclose(q.dcdt, (w * rate) @ (x - c) / m, rtol=0, atol=1e-12)
            assert q.cost == pytest.approx(w @ (phi * ((x - pts[i]) ** 2).sum(axis=1)), rel=1e-12)


@pytest.mark.parametrize("n", [30, 40])           # every other agent a candidate; Delaunay neighbours
def test_all_agents_in_one_call_equal_one_at_a_time(n):
    pts = np.random.default_rng(5).uniform(0, 1, size=(n, 2))
    s = stacked_quantities(SQUARE, pts, MIXTURE, 0.7)
    cand = delaunay_candidates(pts)
    J = jacobian(global_quantities(SQUARE, pts, MIXTURE, 0.7))
    assert np.array_equal(s.jacobian(), J)
    for i in range(len(pts)):
        q = local_quantities(SQUARE, pts[i], {j: pts[j] for j in cand[i]}, MIXTURE, 0.7)
        assert np.array_equal(s.centroid[i], q.centroid) and s.mass[i] == q.mass and s.cost[i] == q.cost
        assert np.array_equal(s.dcdt[i], q.dcdt) and np.array_equal(s.dcdp_self[i], q.dcdp_self)
        for j, block in q.dcdp.items():
            assert np.array_equal(J[2 * i:2 * i + 2, 2 * j:2 * j + 2], block)
        everyone = local_quantities(SQUARE, pts[i], {j: pts[j] for j in range(n) if j != i}, MIXTURE, 0.7)
        assert everyone.cell.neighbors == q.cell.neighbors          # the candidates missed no face neighbour
        assert np.allclose(everyone.cell.polygon, q.cell.polygon, rtol=0, atol=1e-14)  # other clipping order


@pytest.mark.parametrize("law", ["lloyd", "tvd-d1", "khop", "tvd-c"])
def test_stacked_laws_equal_the_per_agent_laws(law):
    pts = np.random.default_rng(6).uniform(0.05, 0.95, size=(9, 2))
    qs = global_quantities(SQUARE, pts, MIXTURE, 0.3)
    v, mode = stacked_velocities(law, stacked_quantities(SQUARE, pts, MIXTURE, 0.3), 1.2, hops=3, vmax=0.2)
    assert np.allclose(v, velocities(law, qs, pts, 1.2, hops=3, vmax=0.2), rtol=0, atol=1e-13)
    assert (mode in LAW_MODES) if law == "tvd-c" else mode is None


def test_khop_row_is_the_block_sum():
    rng = np.random.default_rng(7)
    e, zs, self_block = rng.normal(size=2), rng.normal(size=2), rng.normal(size=(2, 2))
    blocks, z = rng.normal(size=(4, 2, 2)), rng.normal(size=(4, 2))
    heard = np.array([True, False, True, True])
    expected = e + self_block @ zs + sum(blocks[k] @ z[k] for k in (0, 2, 3))
    assert np.allclose(kernels.khop_row(e, self_block, zs, blocks, z, heard), expected, rtol=0, atol=1e-15)


@pytest.mark.processes
@pytest.mark.timeout(900)     # one cold compile: ~12 s of CPU, minutes of wall on a loaded machine
def test_a_cold_cache_compiles_each_kernel_in_one_process_and_only_what_is_used(tmp_path):
    """Two hosts and a monitor start at once on an empty cache: each kernel they use is compiled by
    one process (what one compiles, the others compile another part or wait and load it); kernels
    nobody uses are not compiled."""
    code = textwrap.dedent("""
        import json, sys
        import numpy as np
        from zenswarm.core.density import Density
        from zenswarm.coverage import kernels
        from zenswarm.coverage.compiled import load_kernels
        from zenswarm.coverage.integrals import global_quantities, quantities_among
        from zenswarm.coverage.laws import khop_among
        use = sys.argv[1]
        load_kernels(use)
        misses = lambda: {k: sum(getattr(kernels, k).stats.cache_misses.values())
                          for k in ("clip_cell", "area_integrals", "face_integrals", "agent_step", "khop_row",
                                    "agents_among", "khop_among", "khop_all")}
        before = misses()
        square, d = [[0, 0], [1, 0], [1, 1], [0, 1]], Density(1.0)
        pts = np.array([[0.25, 0.5], [0.75, 0.5]])
        if use == "host":       # the calls a host's step makes (agents/host_step.py)
            s, _ = quantities_among(square, pts[:1], pts, [0, 1], [1], d, 0.0, 1e-6)
            khop_among(s.dcdt, s.dcdp_self, s.dcdt, s.indptr, s.indices, s.blocks, s.face_edge, pts, [True, True])
            mass = float(s.mass[0])
        else:                   # the monitor's
            mass = global_quantities(square, pts, d, 0.0, 1e-6)[0].mass
        print(json.dumps({"use": use, "compiled": before, "recompiled": misses() != before, "mass": mass}))
    """)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    procs = [subprocess.Popen([sys.executable, "-c", code, use], env=env, stdout=subprocess.PIPE, text=True)
             for use in ("host", "host", "monitor")]
    outs = [json.loads(p.communicate(timeout=800)[0]) for p in procs]
    compiled = {k: [o["compiled"][k] for o in outs] for k in outs[0]["compiled"]}
    for part in ("clip_cell", "area_integrals", "face_integrals"):   # agent_step's callees: each by one process
        assert sum(compiled[part]) == 1, compiled
    assert sum(compiled["agent_step"]) == 1             # inside agents_among: made first, by one process
    assert sum(compiled["agents_among"]) == 1           # the hosts' and the monitor's, by one of them
    assert compiled["khop_among"][2] == 0 and sum(compiled["khop_among"]) == 1
    assert compiled["khop_row"] == compiled["khop_all"] == [0, 0, 0]
    assert not any(o["recompiled"] for o in outs)       # the real calls have the warmed signatures
    assert all(o["mass"] == pytest.approx(0.5, rel=1e-9) for o in outs)
    stamps = sorted(p.name.rsplit("-", 1)[1] for p in tmp_path.rglob("zenswarm-kernels-*.ok"))
    assert stamps == ["agent_step.ok", "agents_among.ok", "area_integrals.ok", "clip_cell.ok", "face_integrals.ok",
                      "khop_among.ok"]   # not khop_row, khop_all
    assert str(cache_dir()) != str(tmp_path)          # this process's own cache was left alone


@pytest.mark.processes
@pytest.mark.timeout(900)     # two of agent_step's callees compiled: ~4 s of CPU, minutes of wall on a loaded machine
def test_a_process_that_would_wait_compiles_the_parts_no_one_holds(tmp_path):
    """While another process holds clip_cell's lock, a process making agent_step compiles its other
    callees (each stamped) and leaves clip_cell and agent_step, which it cannot make yet, alone."""
    import fcntl
    import time

    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path))
    where = subprocess.run([sys.executable, "-c", "from zenswarm.coverage.compiled import cache_dir; print(cache_dir())"],
                           env=env, capture_output=True, text=True, check=True).stdout.strip()
    lock_path = tmp_path / where / "zenswarm-kernels-clip_cell.lock"
    lock_path.parent.mkdir(parents=True, exist_ok=True)
    stamps = lambda: sorted(p.name.rsplit("-", 1)[1] for p in tmp_path.rglob("zenswarm-kernels-*.ok"))  # noqa: E731
    with open(lock_path, "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)       # "another process" is compiling clip_cell
        child = subprocess.Popen([sys.executable, "-c", "from zenswarm.coverage.compiled import ensure_compiled; "
                                  "ensure_compiled('agent_step')"], env=env)
        try:
            deadline = time.monotonic() + 800
            while stamps() != ["area_integrals.ok", "face_integrals.ok"] and child.poll() is None \
                    and time.monotonic() < deadline:
                time.sleep(0.2)
            assert stamps() == ["area_integrals.ok", "face_integrals.ok"]
            assert child.poll() is None             # waiting for clip_cell, then agent_step
        finally:
            child.kill()
            child.wait()
