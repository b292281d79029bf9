"""simworld without Zenoh: the unicycle map, contacts, walls; agent pure pieces; region cover."""

import math

import numpy as np
import pytest

from zenswarm.agents.coverage_step import expected_senders, listen_radius
from zenswarm.agents.regions import RegionGrid
from zenswarm.simworld.drive import unicycle_from_velocity
from zenswarm.simworld.world import World

SQUARE = [[0, 0], [1, 0], [1, 1], [0, 1]]


@pytest.mark.parametrize("theta", [0.0, 0.7, -2.5, math.pi])
def test_lookahead_point_moves_exactly_with_the_command(theta):
    l, u = 0.02, np.array([0.03, -0.05])
    v, w = unicycle_from_velocity(*u, theta, l, 0.053, 10.0)
    # d/dt [x + l cos th, y + l sin th] = v (cos, sin) + l w (-sin, cos)
    pdot = v * np.array([math.cos(theta), math.sin(theta)]) + l * w * np.array([-math.sin(theta), math.cos(theta)])
    assert np.allclose(pdot, u, atol=1e-12)


def test_wheel_limit_scales_both_wheels():
    v, w = unicycle_from_velocity(0.0, 1.0, 0.0, 0.02, 0.053, 0.2)
    left, right = v - w * 0.053 / 2, v + w * 0.053 / 2
    assert max(abs(left), abs(right)) == pytest.approx(0.2)


def test_robots_collide_instead_of_overlapping_and_walls_hold():
    w = World(SQUARE, [[0.3, 0.5], [0.7, 0.5]], headings=[0.0, math.pi], radius=0.035)
    for _ in range(100):
        w.step({0: (0.2, 0.0), 1: (-0.2, 0.0)}, 0.05)
    p = w.poses()
    assert np.hypot(*(p[0, :2] - p[1, :2])) >= 2 * 0.035 - 2e-3
    w2 = World(SQUARE, [[0.5, 0.5]], radius=0.035)
    for _ in range(200):
        w2.step({0: (0.3, 0.1)}, 0.05)
    x, y, _ = w2.pose(0)
    assert 0.035 - 2e-3 <= x <= 1 - 0.035 + 2e-3 and 0 <= y <= 1


def test_regions_within_the_listen_disk_contain_every_possible_voronoi_neighbour():
    rng = np.random.default_rng(0)
    from zenswarm.agents.coverage_step import cell_radius
    from zenswarm.core.density import Density
    from zenswarm.coverage.integrals import global_quantities

    grid = RegionGrid.for_domain(SQUARE, 0.125)
    p = rng.uniform(0, 1, (30, 2))
    qs = global_quantities(SQUARE, p, Density(1.0), 0.0, 1e-6)
    for i, q in enumerate(qs):
        regions = grid.regions_in_disk(p[i], listen_radius(cell_radius(q), 0.0))
        for j in q.dcdp:  # every face neighbour publishes into a subscribed region
            assert grid.region_of(p[j]) in regions


def test_expected_senders_skip_dead_and_far_agents_but_wait_for_joiners():
    last = {1: (0.1, 0.1), 2: (0.9, 0.9), 3: (0.2, 0.1)}
    assert expected_senders(0, {0, 1, 2, 4}, last, (0.1, 0.1), 0.3) == {1, 4}
    assert expected_senders(0, {0, 1, 2}, last, (0.1, 0.1), None) == {1, 2}


def test_project_points_equals_projecting_one_by_one():
    from zenswarm.core.geometry import convex_polygon, project_into, project_points

    poly = convex_polygon([[0, 0], [2, 0], [2.5, 1.5], [0.5, 2]])
    pts = np.random.default_rng(1).uniform(-1, 3, (200, 2))
    np.testing.assert_array_equal(project_points(poly, pts), np.array([project_into(poly, q) for q in pts]))
