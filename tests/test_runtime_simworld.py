"""simworld without Zenoh: the unicycle map, contacts, walls; agent pure pieces; region cover."""

import math

import numpy as np
import pytest

from zenswarm.agents.coverage_step import expected_senders, listen_radius
from zenswarm.agents.host_exchange import RegionGrid, regions_meeting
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
    from zenswarm.core.density import Density
    from zenswarm.coverage.integrals import global_quantities

    grid = RegionGrid.for_domain(SQUARE, 0.125)
    regions, boxes = grid.regions(), grid.boxes()
    p = rng.uniform(0, 1, (30, 2))
    qs = global_quantities(SQUARE, p, Density(1.0), 0.0, 1e-6)
    for i, q in enumerate(qs):
        r_cell = float(np.sqrt(((q.cell.polygon - q.position) ** 2).sum(axis=1)).max())
        hit = regions_meeting(boxes, p[i:i + 1], np.array([listen_radius(r_cell, 0.0)]))
        heard = {regions[m] for m in np.flatnonzero(hit)}
        assert len(heard) < len(regions)
        for j in q.dcdp:  # every face neighbour publishes into a subscribed region
            assert tuple(grid.of(p[j])[0].tolist()) in heard


def test_regions_meeting_is_the_nearest_point_test_region_by_region():
    grid = RegionGrid.for_domain([[0, 0], [1, 0], [1, 1], [0, 1]], 0.25)
    hit = regions_meeting(grid.boxes(), np.array([[0.1, 0.1]]), np.array([0.2]))
    assert sorted(r for r, h in zip(grid.regions(), hit) if h) == [(0, 0), (0, 1), (1, 0)]
    assert regions_meeting(grid.boxes(), np.array([[0.5, 0.5]]), np.array([np.inf])).all()


def test_expected_senders_are_the_robots_heard_near_some_agent_or_everyone_at_first():
    # the host's agents at (0.1, 0.1) and (0.9, 0.1); robots heard last tick: 1, 2 near, 3 far
    heard = (np.array([1, 2, 3]), np.array([[0.15, 0.1], [0.9, 0.3], [0.5, 0.9]]))
    xy, need = np.array([[0.1, 0.1], [0.9, 0.1]]), np.array([0.3, 0.3])
    assert expected_senders(xy, need, heard, 6).nonzero()[0].tolist() == [1, 2]
    assert expected_senders(xy, need, None, 6).all()    # nothing heard yet: wait for every live robot
    # (the stepper masks these with liveliness: a dead robot is never waited for, agents/coverage_step.py)


def test_project_points_equals_projecting_one_by_one():
    from zenswarm.core.geometry import convex_polygon, project_into, project_points

    poly = convex_polygon([[0, 0], [2, 0], [2.5, 1.5], [0.5, 2]])
    pts = np.random.default_rng(1).uniform(-1, 3, (200, 2))
    np.testing.assert_array_equal(project_points(poly, pts), np.array([project_into(poly, q) for q in pts]))
