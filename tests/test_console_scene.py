"""What the web console paints, checked against independent computations (no processes)."""

import numpy as np

from zenswarm.core.density import Density
from zenswarm.core.wind import wind_from_dict
from zenswarm.operator.web import scene

SQUARE = [[0, 0], [2, 0], [2, 1], [0, 1]]


def _density():
    return Density.from_dict({"floor": 0.05, "gaussian": [
        {"name": "a", "weight": 2.0, "mean": [1.5, 0.25], "sigma": 0.1},
        {"name": "b", "weight": 0.5, "cov": [[0.02, 0.0], [0.0, 0.08]], "mean": [0.2, 0.5], "velocity": [0.1, 0.0]}]})


def test_the_heat_map_is_log_phi_on_the_window_with_row_zero_at_the_top():
    d, t = _density(), 1.0
    h = scene.heat_grid(SQUARE, d, t, cols=41)
    assert (h["cols"], h["rows"]) == (41, 20)                      # the window's aspect, 2:1
    img = np.array(h["values"]).reshape(h["rows"], h["cols"])
    # an independent evaluation at the grid's own points, one by one
    xs, ys = np.linspace(0, 2, 41), np.linspace(1, 0, 20)
    phi = np.array([[float(d.phi([x, y], t)) for x in xs] for y in ys])
    expect = 255 * (np.log(phi) - np.log(phi.min())) / (np.log(phi.max()) - np.log(phi.min()))
    assert np.abs(img - expect).max() <= 0.5
    r, c = np.unravel_index(img.argmax(), img.shape)
    assert abs(xs[c] - 1.5) <= 0.05 and abs(ys[r] - 0.25) <= 0.06    # brightest at a's mean, in the lower half
    assert h["min"] == phi.min() and h["max"] == phi.max()
    assert h["contours"] and all(np.all((np.array(c) >= -1e-9) & (np.array(c) <= [2 + 1e-9, 1 + 1e-9]))
                                 for c in h["contours"])


def test_components_report_where_each_gaussian_is_now():
    comps = scene.components(_density(), 2.0)
    assert [c["name"] for c in comps] == ["a", "b"]
    assert comps[1]["mean_now"] == [0.4, 0.5] and comps[1]["velocity"] == [0.1, 0.0]   # moved 2 s at 0.1 m/s
    assert comps[0]["sigma_now"] == 0.1 and abs(comps[1]["sigma_now"] - (0.02 * 0.08) ** 0.25) < 1e-6


def test_coverage_scene_cells_tile_the_domain_and_centroids_lie_inside_them():
    rng = np.random.default_rng(4)
    pos = rng.uniform([0.05, 0.05], [1.95, 0.95], (7, 2))
    s = scene.coverage_scene(SQUARE, list(range(7)), pos, _density(), 0.0)
    areas = [0.5 * abs(np.dot(x, np.roll(y, 1)) - np.dot(y, np.roll(x, 1))) for x, y in
             (np.array(c).T for c in s["cells"])]
    assert abs(sum(areas) - 2.0) < 1e-3                            # the cells tile the 2 m^2 domain
    c = np.array(s["centroids"])
    for cell, point in zip(s["cells"], c):                         # convex cells: one side of every edge
        poly = np.array(cell)
        edges, rel = np.roll(poly, -1, axis=0) - poly, point - poly
        cross = edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]
        assert np.all(cross >= -1e-9) or np.all(cross <= 1e-9)
    err = float(np.sqrt(((pos - c) ** 2).sum()))
    assert abs(s["centroid_error"] - err) < 1e-3 and s["ids"] == list(range(7))
    assert scene.coverage_scene(SQUARE, [0, 1], [[0.5, 0.5], [0.5, 0.5]], _density(), 0.0)["cells"] == []


def test_pursuit_scene_wind_arrows_are_the_wind_model_at_chase_time():
    wind = wind_from_dict({"kind": "uniform", "velocity": ["-0.2 - 0.2*cos(t)", "0.3"]})
    domain = [[-10, -10], [10, -10], [10, 10], [-10, 10]]
    P = [[-4.7, -6.0], [2.3, -6.4], [-4.9, 0.1], [6.5, 4.9]]
    s = scene.pursuit_scene(domain, [0, 1, 2, 3], P, [3], (4.0, 4.0), wind, 2.0, 1.0)
    assert len(s["wind"]) == 25
    for x, y, wx, wy in s["wind"]:
        assert -10 < x < 10 and -10 < y < 10
        assert abs(wx - (-0.2 - 0.2 * np.cos(2.0))) < 1e-3 and wy == 0.3
    assert len(s["zvd"]) == 4                                       # one Zermelo-Voronoi cell per pursuer
