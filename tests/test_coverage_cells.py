"""Cells by half-plane clipping vs a global construction (scipy Voronoi, mirrored into the square)."""

import numpy as np
import pytest
from scipy.spatial import Voronoi

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.geometry import inside_convex, polygon_area
from zenswarm.coverage.cells import voronoi_cell

SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
HEXAGON = np.array([[np.cos(a), np.sin(a)] for a in np.linspace(0, 2 * np.pi, 7)[:-1]]) * 0.5 + 0.5


def scipy_cells(points):
    """Bounded Voronoi cells in the unit square by reflecting the points across its four edges."""
    n = len(points)
    mirrored = [points]
    for axis, wall in ((0, 0.0), (0, 1.0), (1, 0.0), (1, 1.0)):
        m = points.copy()
        m[:, axis] = 2 * wall - m[:, axis]
        mirrored.append(m)
    vor = Voronoi(np.vstack(mirrored))
    cells, neighbors = [], [set() for _ in range(n)]
    for i in range(n):
        region = vor.regions[vor.point_region[i]]
        cells.append(vor.vertices[region])
    for (a, b), ridge in zip(vor.ridge_points, vor.ridge_vertices):
        if a < n and b < n and -1 not in ridge:
            seg = vor.vertices[ridge]
            if np.hypot(*(seg[1] - seg[0])) > 1e-9:
                neighbors[a].add(b)
                neighbors[b].add(a)
    return cells, neighbors


def same_vertex_set(a, b, tol=1e-9):
    return len(a) == len(b) and all(np.min(np.hypot(*(b - v).T)) < tol for v in a)


@pytest.mark.parametrize("seed", range(6))
def test_cells_match_scipy_on_random_configurations(seed):
    rng = np.random.default_rng(seed)
    points = rng.uniform(0, 1, size=(int(rng.integers(5, 30)), 2))
    cells, neighbors = scipy_cells(points)
    total = 0.0
    for i, p in enumerate(points):
        cell = voronoi_cell(SQUARE, p, {j: points[j] for j in range(len(points)) if j != i})
        assert same_vertex_set(cell.polygon, cells[i]), f"agent {i}"
        assert set(cell.neighbors) == neighbors[i]
        assert polygon_area(cell.polygon) > 0                                  # counter-clockwise
        for j, seg in cell.faces.items():                                      # faces lie on bisectors
            mid = (p + points[j]) / 2
            assert np.allclose((seg - mid) @ (points[j] - p), 0, atol=1e-12)
        total += cell.area
    assert total == pytest.approx(1.0, abs=1e-12)


def test_cells_partition_a_hexagon_by_nearest_agent():
    rng = np.random.default_rng(11)
    points = 0.5 + 0.3 * rng.uniform(-1, 1, size=(9, 2))
    probe = rng.uniform(0, 1, size=(4000, 2))
    probe = probe[inside_convex(HEXAGON, probe)]
    owner = np.argmin(((probe[:, None] - points[None]) ** 2).sum(-1), axis=1)
    area = 0.0
    for i, p in enumerate(points):
        cell = voronoi_cell(HEXAGON, p, {j: points[j] for j in range(9) if j != i})
        assert np.array_equal(inside_convex(cell.polygon, probe, 1e-12) | (owner != i), np.ones(len(probe), bool))
        area += cell.area
    assert area == pytest.approx(polygon_area(HEXAGON), rel=1e-12)


def test_single_agent_owns_the_domain():
    cell = voronoi_cell(HEXAGON, [0.5, 0.5], {})
    assert same_vertex_set(cell.polygon, HEXAGON, 1e-15) and cell.neighbors == () and cell.faces == {}


def test_collinear_agents_make_strips():
    xs = [0.1, 0.3, 0.6, 0.9]
    pts = {k: np.array([x, 0.5]) for k, x in enumerate(xs)}
    cell = voronoi_cell(SQUARE, pts[1], {k: v for k, v in pts.items() if k != 1})
    assert same_vertex_set(cell.polygon, np.array([[0.2, 0], [0.45, 0], [0.45, 1], [0.2, 1]]))
    assert cell.neighbors == (0, 2)


def test_vertex_contact_is_not_a_face():
    pts = {0: [0.25, 0.25], 1: [0.75, 0.25], 2: [0.25, 0.75], 3: [0.75, 0.75]}
    cell = voronoi_cell(SQUARE, pts[0], {k: v for k, v in pts.items() if k != 0})
    assert cell.neighbors == (1, 2) and cell.area == pytest.approx(0.25)


def test_neighbors_outside_the_domain_still_clip():
    cell = voronoi_cell(SQUARE, [0.9, 0.5], {5: [1.3, 0.5]})
    assert same_vertex_set(cell.polygon, np.array([[0, 0], [1, 0], [1, 1], [0, 1]]))   # bisector x=1.1 misses
    cell = voronoi_cell(SQUARE, [0.9, 0.5], {5: [1.1, 0.5]})            # bisector on the wall: no face
    assert cell.neighbors == () and cell.area == pytest.approx(1.0)
    cell = voronoi_cell(SQUARE, [0.9, 0.5], {5: [1.05, 0.5]})
    assert cell.neighbors == (5,) and np.allclose(cell.faces[5][:, 0], 0.975)


def test_degenerate_inputs_are_errors():
    with pytest.raises(ZenswarmError, match="neighbor 4 coincides with p_i"):
        voronoi_cell(SQUARE, [0.5, 0.5], {1: [0.2, 0.2], 4: [0.5, 0.5]})
    with pytest.raises(ZenswarmError, match="outside the domain"):
        voronoi_cell(SQUARE, [1.5, 0.5], {})
    with pytest.raises(ZenswarmError, match="strictly convex"):
        voronoi_cell([[0, 0], [1, 0], [0.5, 0.2], [1, 1], [0, 1]], [0.5, 0.5], {})
    with pytest.raises(ZenswarmError, match="neighbor 2: position"):
        voronoi_cell(SQUARE, [0.5, 0.5], {2: [np.nan, 0.1]})
