"""Densities: d(phi)/dt against central differences in t, dict round trips, bad specs name the field."""

import math

import numpy as np
import pytest

from zenswarm.core.density import (
    ConstantVelocity,
    Density,
    GaussianComponent,
    Keyframes,
    Orbit,
    Static,
    WeightRamp,
    density_from_dict,
)
from zenswarm.core.errors import ZenswarmError

SPEC = {"floor": 0.05, "gaussian": [
    {"name": "cv", "weight": 1.0, "mean": [0.3, 0.4], "sigma": 0.12, "velocity": [0.05, -0.02], "t0": 0.5},
    {"name": "orb", "weight": 0.7, "cov": [[0.02, 0.005], [0.005, 0.01]],
     "orbit": {"center": [0.5, 0.5], "radius": 0.2, "omega": 0.8, "phase": 0.3},
     "weight_ramp": {"t0": 0.0, "t1": 4.0, "to": 1.5}},
    {"name": "key", "weight": 0.5, "sigma": 0.2,
     "keyframes": {"times": [0.0, 1.0, 3.0], "points": [[0.1, 0.1], [0.9, 0.2], [0.5, 0.9]]}},
    {"name": "st", "weight": 0.3, "mean": [0.8, 0.8], "sigma": 0.05},
]}


@pytest.fixture
def density():
    return density_from_dict(SPEC)


@pytest.mark.parametrize("t", [0.2, 0.7, 1.6, 2.5, 3.7, 5.0])
def test_dphi_dt_matches_central_difference(density, t):
    q = np.random.default_rng(1).uniform(0, 1, size=(200, 2))
    h = 1e-5
    fd = (density.phi(q, t + h) - density.phi(q, t - h)) / (2 * h)
    exact = density.dphi_dt(q, t)
    assert np.max(np.abs(exact - fd)) < 1e-6 * np.max(np.abs(exact))


def test_phi_matches_direct_formula(density):
    q = np.array([[0.31, 0.47], [0.9, 0.1]])
    t = 1.3
    expected = np.full(2, 0.05)
    for c in density.components:
        cov = np.array(c.cov)
        d = q - c.mean(t)
        expected += c.weight_at(t) * np.exp(-0.5 * np.einsum("ni,ij,nj->n", d, np.linalg.inv(cov), d)) / (
            2 * math.pi * math.sqrt(np.linalg.det(cov)))
    assert np.allclose(density.phi(q, t), expected, rtol=1e-13)
    assert density.phi(q, t).shape == (2,) and density.phi(np.zeros((3, 4, 2)), t).shape == (3, 4)


def test_motions_and_ramps():
    assert np.allclose(ConstantVelocity((1, 2), (0.5, 0), t0=2).position(4), [2, 2])
    o = Orbit((0, 0), 2.0, 0.5, math.pi / 2)
    assert np.allclose(o.position(0), [0, 2]) and np.allclose(o.velocity(0), [-1, 0])
    k = Keyframes((1.0, 2.0), ((0, 0), (1, 1)))
    assert np.allclose(k.position(0), [0, 0]) and np.allclose(k.position(1.5), [0.5, 0.5])
    assert np.allclose(k.position(9), [1, 1]) and np.allclose(k.velocity(9), 0) and np.allclose(k.velocity(1.0), [1, 1])
    c = GaussianComponent("a", 1.0, ((0.01, 0), (0, 0.01)), Static((0, 0)), WeightRamp(1, 3, 0))
    assert [c.weight_at(t) for t in (0, 2, 5)] == [1.0, 0.5, 0.0] and c.weight_rate(2) == -0.5


def test_round_trip_and_immutable_edits(density):
    assert density_from_dict(density.to_dict()) == density
    again = Density.from_dict(density.to_dict())
    q = np.random.default_rng(2).uniform(0, 1, (20, 2))
    assert np.array_equal(again.phi(q, 1.1), density.phi(q, 1.1))
    moved = density.moved("st", (0.2, 0.2), t_now=2.0, over=4.0)
    assert np.allclose(moved.component("st").mean(2.0), [0.8, 0.8]) and np.allclose(moved.component("st").mean(6), [0.2, 0.2])
    assert density.component("st").motion == Static((0.8, 0.8))            # original unchanged
    assert [c.name for c in density.without("cv").components] == ["orb", "key", "st"]
    new = GaussianComponent("new", 1.0, ((0.01, 0), (0, 0.01)), Static((0.5, 0.5)))
    assert density.with_component(new).components[-1] is new
    assert density_from_dict(moved.to_dict()) == moved
    with pytest.raises(ZenswarmError, match="no component named 'zz'"):
        density.without("zz")


@pytest.mark.parametrize("patch, message", [
    ({"sigma": -0.1}, r"density.gaussian\[1\].sigma must be > 0, got -0.1"),
    ({"sigma": float("nan")}, r"density.gaussian\[1\].sigma must be finite"),
    ({"weight": -1}, r"density.gaussian\[1\].weight must be >= 0"),
    ({"sigma": None, "cov": [[0.01, 0.02], [0.02, 0.01]]}, r"density.gaussian\[1\].cov must be positive definite"),
    ({"sigma": None, "cov": [[0.01, 0.0], [0.001, 0.01]]}, r"density.gaussian\[1\].cov must be symmetric"),
    ({"spiral": {"r": 1}}, r"density.gaussian\[1\]: unknown key 'spiral'"),
    ({"mean": [0.1]}, r"density.gaussian\[1\].mean must be two numbers"),
    ({"velocity": [1, 0], "orbit": {"center": [0, 0], "radius": 1, "omega": 1}}, r"at most one motion"),
    ({"mean": None, "keyframes": {"times": [1, 0], "points": [[0, 0], [1, 1]]}}, r"times must be strictly increasing"),
    ({"sigma": None}, r"give exactly one of sigma or cov"),
])
def test_bad_component_names_the_field(patch, message):
    g = {"weight": 1.0, "mean": [0.5, 0.5], "sigma": 0.1, **patch}
    g = {k: v for k, v in g.items() if v is not None}
    with pytest.raises(ZenswarmError, match=message):
        density_from_dict({"gaussian": [{"mean": [0, 0], "sigma": 0.1}, g]})


def test_bad_floor():
    with pytest.raises(ZenswarmError, match="density.floor must be > 0"):
        density_from_dict({"floor": 0.0})


def test_array_inputs_normalise_to_tuples():
    a = GaussianComponent("a", np.float64(1.0), np.eye(2) * 0.01, Static(np.array([0.2, 0.3])))
    b = GaussianComponent("a", 1.0, ((0.01, 0.0), (0.0, 0.01)), Static((0.2, 0.3)))
    assert a == b and hash(a.motion) == hash(b.motion)
    assert Density(0.1, (a,)).to_dict() == Density(0.1, (b,)).to_dict()
    with pytest.raises(ZenswarmError, match="orbit.radius must be >= 0"):
        Orbit((0, 0), -1.0, 1.0)
    with pytest.raises(ZenswarmError, match="strictly increasing"):
        Keyframes((1.0, 1.0), ((0, 0), (1, 1)))


def test_json_round_trip_for_the_wire(density):
    import json

    import msgspec

    moved = density.moved("cv", (0.9, 0.9), t_now=1.0, over=2.0)
    assert density_from_dict(json.loads(json.dumps(moved.to_dict()))) == moved
    assert density_from_dict(msgspec.json.decode(msgspec.json.encode(moved.to_dict()))) == moved
