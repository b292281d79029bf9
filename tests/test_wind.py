import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wind import REPORT_VORTICES, AffineWind, UniformWind, VortexWind, wind_from_dict


def central_jacobian(wind, x, t, h=1e-6):
    cols = []
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        cols.append((wind.velocity(x + e, t) - wind.velocity(x - e, t)) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("spec", [
    REPORT_VORTICES,
    {"kind": "affine", "A": [[1.4020, -1.0772], [1.4770, 0.7756]], "b": [0.1, -0.2]},
    {"kind": "uniform", "velocity": ["-0.2 - 0.2*cos(t)", 0.3]},
])
def test_jacobian_matches_finite_differences(spec):
    wind = wind_from_dict(spec)
    rng = np.random.default_rng(0)
    for x in rng.uniform(-8, 8, size=(200, 2)):
        np.testing.assert_allclose(wind.jacobian(x, 0.7), central_jacobian(wind, x, 0.7), atol=1e-7)


def test_vortex_is_linear_inside_and_continuous_at_the_radius():
    w = VortexWind(centers=[[0, 0]], radii=[2.0], matrices=[[[0, 1], [-1, 0]]])
    np.testing.assert_allclose(w.velocity([1.0, 0.0]), [0.0, -0.25])
    inner, outer = w.velocity([2 - 1e-9, 0.0]), w.velocity([2 + 1e-9, 0.0])
    np.testing.assert_allclose(inner, outer, atol=1e-8)
    np.testing.assert_allclose(w.velocity([4.0, 0.0]), [0.0, -0.25])  # |d| * |A d| / |d|^2 = 1/4


def test_vectorised_shapes():
    w = wind_from_dict(REPORT_VORTICES)
    x = np.zeros((5, 7, 2))
    assert w.velocity(x).shape == (5, 7, 2) and w.jacobian(x).shape == (5, 7, 2, 2)


def test_uniform_displacement_matches_closed_form():
    w = UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))
    t = 2.6
    np.testing.assert_allclose(w.displacement(0.0, t), [-0.2 * t - 0.2 * np.sin(t), 0.3 * t], rtol=1e-10)
    c = UniformWind((0.5, -0.1))
    np.testing.assert_allclose(c.displacement(1.0, 3.0), [1.0, -0.2])


def test_round_trip_and_equality():
    for spec in (REPORT_VORTICES, {"kind": "affine", "A": [[1, 2], [2, 1]], "b": [0, 0]}):
        w = wind_from_dict(spec)
        assert wind_from_dict(w.to_dict()) == w
    assert AffineWind([[1, 0], [0, 1]]) != AffineWind([[1, 0], [0, 2]])


@pytest.mark.parametrize("spec, words", [
    ({"kind": "hurricane"}, "unknown kind 'hurricane'"),
    ({"kind": "affine"}, "missing key 'A'"),
    ({"kind": "affine", "A": [[1, 2], [2, float("nan")]]}, "finite 2x2"),
    ({"kind": "uniform", "velocity": ["sin(t", 0]}, "syntax error"),
    ({"kind": "uniform", "velocity": ["open('x')", 0]}, "call of 'open' is not allowed"),
    ({"kind": "uniform", "velcity": [0, 0]}, "unknown key 'velcity'"),
    ({"kind": "vortex", "vortices": [{"center": [0, 0], "radius": 0.0, "A": [[0, 1], [1, 0]]}]}, "radius must be positive"),
])
def test_bad_specs_name_the_problem(spec, words):
    with pytest.raises(ZenswarmError, match=words.replace("(", r"\(").replace("[", r"\[")):
        wind_from_dict(spec)


def test_uniform_at_many_matches_at():
    w = UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))
    ts = np.linspace(0, 7, 11)
    np.testing.assert_allclose(w.at_many(ts), np.array([w.at(t) for t in ts]))
    assert UniformWind((0.1, -0.2)).at_many([0.0, 1.0]).tolist() == [[0.1, -0.2], [0.1, -0.2]]
