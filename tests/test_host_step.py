"""A host's batched step against the per-agent step it replaces, agent by agent.

The reference is what one agent computes on its own (the per-agent loop the host replaced): its
neighbours are the heard positions within its listen radius (``local_quantities``), then Lloyd's
velocity or e_i (``coverage.laws``) and one ``khop_round`` per round. The host does the K agents in one compiled call each; the two
must agree to round-off (same kernels, same candidates; only the order of the candidates differs,
which changes the clipping order and so the last bits).
"""

import numpy as np
import pytest

from zenswarm.agents import host_step as host_step_module
from zenswarm.agents.coverage_step import listen_radius
from zenswarm.agents.host_step import candidates, host_step
from zenswarm.core.density import density_from_dict
from zenswarm.coverage import kernels
from zenswarm.coverage.integrals import local_quantities
from zenswarm.coverage.laws import khop_round, lloyd, tvd_d1_error

DOMAIN = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 3.0], [0.0, 3.0]])
DENSITY = density_from_dict({"floor": 0.05, "gaussian": [
    {"name": "a", "weight": 1.0, "mean": [1.0, 1.2], "sigma": 0.4, "velocity": [0.05, 0.02]},
    {"name": "b", "weight": 0.6, "sigma": 0.3, "orbit": {"center": [2.0, 2.0], "radius": 0.4, "omega": 0.7}},
]})
TOL = 1e-10


def configuration(seed, n=60, k=25):
    """n robots heard (uniform in the domain), the host's k of them, radii from a previous step."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.05, 2.95, size=(n, 2))
    heard_ids = rng.permutation(200)[:n]              # robot ids need not be 0..n-1 nor sorted
    rows = np.sort(rng.choice(n, size=k, replace=False))
    radius = rng.uniform(0.3, 0.8, size=k)
    has_cell = rng.uniform(size=k) > 0.2              # some agents without a cell yet: they hear everyone
    listen = np.where(has_cell, listen_radius(radius, 0.015), np.inf)
    return pts, heard_ids, rows, listen


def reference(pts, heard_ids, rows, listen, law, rounds, t):
    """Agent by agent, as one process per robot does it."""
    qs, es = [], []
    for r, rad in zip(rows, listen):
        p = pts[r]
        d = np.hypot(*(pts - p).T)
        nb = {int(j): pts[m] for m, j in enumerate(heard_ids) if m != r and d[m] <= rad and d[m] > 1e-9}
        q = local_quantities(DOMAIN, p, nb, DENSITY, t, TOL)
        qs.append(q)
        es.append(lloyd(q, p, 1.0) if law == "lloyd" else tvd_d1_error(q, p, 1.0))
    z = list(es)
    for _ in range(rounds):   # every robot's z is "heard": the host's agents' own, the rest as zero
        by_id = {int(heard_ids[r]): z[n] for n, r in enumerate(rows)}
        z = [khop_round(q, es[n], z[n], {j: by_id[j] for j in q.dcdp if j in by_id}) for n, q in enumerate(qs)]
    return qs, np.array(es), np.array(z)


@pytest.fixture(params=["dense", "tree"])
def neighbour_search(request, monkeypatch):
    """Candidates from the dense distance matrix (small hosts) and from the k-d tree (large ones)."""
    if request.param == "tree":
        monkeypatch.setattr(host_step_module, "DENSE_PAIRS", 0)
    return request.param


@pytest.mark.parametrize("seed,law,rounds", [(0, "tvd-d1", 1), (1, "khop", 3), (2, "lloyd", 0)])
def test_the_host_step_equals_the_per_agent_step_for_every_agent(seed, law, rounds, neighbour_search):
    pts, heard_ids, rows, listen = configuration(seed)
    t = 0.7
    qs, e_ref, z_ref = reference(pts, heard_ids, rows, listen, law, rounds, t)
    st = host_step(DOMAIN, heard_ids[rows], pts[rows], listen, heard_ids, pts, DENSITY, t, TOL)
    assert st.ok.all()
    for n, q in enumerate(qs):
        assert st.face_neighbours(n) == sorted(q.dcdp), n
        assert st.s.mass[n] == pytest.approx(q.mass, rel=1e-12)
        np.testing.assert_allclose(st.s.centroid[n], q.centroid, rtol=0, atol=1e-12)
        np.testing.assert_allclose(st.s.dcdt[n], q.dcdt, rtol=0, atol=1e-12)
        np.testing.assert_allclose(st.s.dcdp_self[n], q.dcdp_self, rtol=0, atol=1e-12)
        lo = st.indptr[n]
        for c, j in enumerate(st.nbr_ids[lo:st.indptr[n + 1]].tolist()):
            want = q.dcdp.get(j, np.zeros((2, 2)))
            np.testing.assert_allclose(st.s.blocks[lo + c], want, rtol=0, atol=1e-12)
        r_ref = np.hypot(*(q.cell.polygon - q.position).T).max()
        assert st.radius()[n] == pytest.approx(r_ref, rel=1e-12)
    e = st.first_vectors(law, 1.0)
    np.testing.assert_allclose(e, e_ref, rtol=0, atol=1e-12)
    z = e
    for _ in range(rounds):
        z_by_id, heard = np.zeros((200, 2)), np.zeros(200, bool)
        z_by_id[heard_ids[rows]], heard[heard_ids[rows]] = z, True
        z = st.next_vectors(e, z, z_by_id, heard)
    np.testing.assert_allclose(z, z_ref, rtol=0, atol=1e-11)


def test_candidates_are_the_heard_positions_in_the_listen_disk_without_self_or_echoes(neighbour_search):
    rng = np.random.default_rng(5)
    heard = rng.uniform(0, 3, size=(40, 2))
    heard[7] = heard[3] + 1e-12              # another robot's echo of robot 3's position
    heard_ids = np.arange(100, 140)
    xy, ids, listen = heard[[3, 10, 20]], heard_ids[[3, 10, 20]], np.array([0.9, np.inf, 0.0])
    indptr, idx = candidates(xy, listen, ids, heard_ids, heard)
    for n in range(3):
        d = np.hypot(*(heard - xy[n]).T)
        brute = {m for m in range(40) if d[m] <= listen[n] and d[m] > 1e-9 and heard_ids[m] != ids[n]}
        assert set(idx[indptr[n]:indptr[n + 1]].tolist()) == brute
    assert 7 not in idx[indptr[0]:indptr[1]] and indptr[2] == indptr[3]   # radius 0: nobody
    assert indptr[2] - indptr[1] == 39


def test_an_agent_without_a_cell_is_reported_alone_and_the_others_go_on():
    pts = np.array([[0.5, 0.5], [1.5, 1.5], [4.0, 1.0], [2.5, 2.5]])   # robot 2 stands outside the domain
    ids = np.arange(4)
    st = host_step(DOMAIN, ids, pts, np.full(4, np.inf), ids, pts, DENSITY, 0.0, TOL)
    assert st.status.tolist() == [kernels.OK, kernels.OK, kernels.OUTSIDE, kernels.OK]
    assert "outside the domain" in st.error(2) and st.error(0) == "ok"
    assert (st.first_vectors("tvd-d1", 1.0)[2] == 0).all() and st.radius()[2] == 0.0
    alone = host_step(DOMAIN, ids[[0, 1, 3]], pts[[0, 1, 3]], np.full(3, np.inf), ids, pts, DENSITY, 0.0, TOL)
    np.testing.assert_allclose(st.s.centroid[[0, 1, 3]], alone.s.centroid, atol=1e-12)
