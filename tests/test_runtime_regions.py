"""A host hears every entry its agents need: the batch regions it subscribes to (agents/host.py).

Brute force: the true Voronoi cells of random swarms (every agent's cell from everyone) say who
must hear whom; the regions a host subscribes to for an agent, from its last tick's cell radius
(``Step.listen`` of the coverage stepper), must hold every true face neighbour after a tick of
motion, and the cell from what those regions carry must be the cell from everyone.
"""

import math

import numpy as np
import pytest

from zenswarm.agents.coverage_step import listen_radius
from zenswarm.agents.host_exchange import RegionGrid, regions_meeting
from zenswarm.core.density import Density
from zenswarm.coverage.cells import voronoi_cell
from zenswarm.coverage.integrals import local_quantities

SQUARE = [[0, 0], [2, 0], [2, 2], [0, 2]]


def cells(pos):
    return [voronoi_cell(SQUARE, pos[i], {j: pos[j] for j in range(len(pos)) if j != i}) for i in range(len(pos))]


def radius_of(cell, p):
    return float(np.sqrt(((cell.polygon - p) ** 2).sum(axis=1)).max())


def heard_by(grid, p, r_cell, step):
    """The regions a host hears for an agent at p whose last cell radius was r_cell (Step.listen)."""
    regions = grid.regions()
    hit = regions_meeting(grid.boxes(), np.array([p]), np.array([listen_radius(r_cell, step) + step]))
    return {regions[m] for m in np.flatnonzero(hit)}


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("size", [0.125, 0.4])
def test_every_true_face_neighbour_publishes_into_a_region_the_host_hears(seed, size):
    rng = np.random.default_rng(seed)
    n, step = 40, 0.015
    grid = RegionGrid.for_domain(SQUARE, size)
    old = rng.uniform(0.05, 1.95, (n, 2))
    radii = [radius_of(c, old[i]) for i, c in enumerate(cells(old))]
    angle = rng.uniform(0, 2 * math.pi, n)                 # everyone moves up to one step in the tick
    new = np.clip(old + step * rng.uniform(0, 1, (n, 1)) * np.stack([np.cos(angle), np.sin(angle)], axis=1), 0.01, 1.99)
    missed = []
    for j, cell in enumerate(cells(new)):
        heard = heard_by(grid, new[j], radii[j], step)
        missed += [(i, j) for i in cell.neighbors if tuple(grid.of(new[i])[0].tolist()) not in heard]
    assert not missed


def test_the_rule_can_fail_a_stale_radius_misses_a_neighbour():
    grid = RegionGrid.for_domain(SQUARE, 0.125)
    true = voronoi_cell(SQUARE, (1.0, 1.0), {0: (1.6, 1.0)})
    assert 0 in true.neighbors
    assert tuple(grid.of(np.array([1.6, 1.0]))[0].tolist()) not in heard_by(grid, (1.0, 1.0), 0.05, 0.01)


def test_the_cell_from_the_regions_heard_is_the_cell_from_everyone():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0.05, 1.95, (30, 2))
    dens = Density.from_dict({"floor": 0.1, "gaussian": [{"name": "g", "sigma": 0.4, "mean": [1.0, 1.2]}]})
    grid = RegionGrid.for_domain(SQUARE, 0.25)
    region_of = [tuple(r) for r in grid.of(pos).tolist()]
    for i in range(30):
        full = local_quantities(SQUARE, pos[i], {j: pos[j] for j in range(30) if j != i}, dens, 0.0)
        heard = heard_by(grid, pos[i], radius_of(full.cell, pos[i]), 0.0)
        part = local_quantities(SQUARE, pos[i], {j: pos[j] for j in range(30) if j != i and region_of[j] in heard},
                                dens, 0.0)
        assert len(heard) < len(grid.regions())
        assert set(full.dcdp) == set(part.dcdp)
        np.testing.assert_allclose(part.centroid, full.centroid, rtol=0, atol=1e-12)
