"""The vectorised Zermelo law (games.zermelo.times_to_reach / pursuit_commands) against the scalar
law row by row, and against closed forms."""

import math

import numpy as np
import pytest

from zenswarm.core.errors import ZenswarmError
from zenswarm.core.wind import AffineWind, UniformWind
from zenswarm.games import zermelo as z

REPORT_WIND = UniformWind(("-0.2 - 0.2*cos(t)", "0.3"))
CROSSING_WIND = UniformWind(("0.6*sin(0.7*t)", "-0.3 + 0.2*cos(1.9*t)"))


def scalar_times(own, target, wind, t0, v):
    out = []
    for o, t in zip(own, np.broadcast_to(t0, len(own))):
        try:
            out.append(z.time_to_reach(o, target, wind, float(t), v))
        except ZenswarmError:
            out.append(math.inf)
    return np.array(out)


@pytest.mark.parametrize("wind", [UniformWind((0.3, -0.4)), REPORT_WIND, CROSSING_WIND], ids=["constant", "report", "crossing"])
@pytest.mark.parametrize("seed", range(3))
def test_every_row_is_the_scalar_time_and_heading(wind, seed):
    rng = np.random.default_rng(seed)
    own = rng.uniform(-25, 25, (60, 2))
    own[0] = [3.0, 4.0]                       # at the target: 0 s
    own[1] = [3.0 + 1e-7, 4.0]                # next to it
    target = np.array([3.0, 4.0])
    t0 = rng.uniform(0, 9) + rng.uniform(0, 0.05, len(own))   # every pursuer's own clock
    T = z.times_to_reach(own, target, wind, t0, 1.0)
    np.testing.assert_allclose(T, scalar_times(own, target, wind, t0, 1.0), rtol=0, atol=1e-9)
    assert T[0] == 0.0 and np.all(np.isfinite(T))
    T2, u = z.pursuit_commands(own, target, wind, t0, 1.0)
    np.testing.assert_array_equal(T2, T)
    ref = np.array([z.pursuit_command(o, target, wind, float(t), 1.0) for o, t in zip(own, t0)])
    np.testing.assert_allclose(u, ref, atol=1e-9)


def test_analytic_ramp_wind():
    """w(t) = (c t, 0) from t0 = 0 towards a point L east: v T = L - c T^2 / 2, so
    T = (sqrt(v^2 + 2 c L) - v) / c; and a point L west: v T = L + c T^2 / 2."""
    c, v, L = 0.05, 1.0, 3.0
    wind = UniformWind(("0.05*t", "0.0"))
    T = z.times_to_reach([[0.0, 0.0], [0.0, 0.0]], [[L, 0.0], [-L, 0.0]], wind, 0.0, v)
    assert T[0] == pytest.approx((math.sqrt(v * v + 2 * c * L) - v) / c, abs=1e-12)
    assert T[1] == pytest.approx((v - math.sqrt(v * v - 2 * c * L)) / c, abs=1e-12)


def test_constant_wind_closed_form_and_head_wind():
    T = z.times_to_reach([[0, 0], [6, 0], [3, 2]], [3, 0], UniformWind((0.5, 0.0)), 0.0, 1.0)
    np.testing.assert_allclose(T, [2.0, 6.0, 2 / math.sqrt(0.75)], atol=1e-12)


def test_wind_at_the_airspeed_gives_inf_where_the_scalar_law_raises():
    gusty = UniformWind(("1.2*sin(t)", "0.0"))     # reaches 1.2 > v = 1 within 1 s
    own = np.array([[0.0, 0.0], [30.0, 0.0], [3.0, 4.0]])
    T = z.times_to_reach(own, [3.0, 4.0], gusty, 0.0, 1.0)
    assert T[2] == 0.0 and np.all(np.isinf(T[:2]))
    with pytest.raises(ZenswarmError, match="not below the airspeed"):
        z.time_to_reach(own[0], [3.0, 4.0], gusty, 0.0, 1.0)
    T, u = z.pursuit_commands(own, [3.0, 4.0], UniformWind((1.5, 0.0)), 0.0, 1.0)
    assert np.all(np.isinf(T[:2])) and np.all(u == 0.0)


def test_displacements_match_the_scalar_quadrature_per_row():
    t0 = np.array([0.0, 0.4, 3.7, 10.2])
    T = np.array([0.0, 0.3, 7.5, 31.0])
    W = z.displacements(REPORT_WIND, t0, T)
    ref = np.array([z.displacement(REPORT_WIND, a, b) for a, b in zip(t0, T)])
    np.testing.assert_allclose(W, ref, atol=1e-12)


def test_non_uniform_wind_is_refused():
    with pytest.raises(ZenswarmError, match="not spatially uniform"):
        z.times_to_reach([[0, 0]], [1, 1], AffineWind(np.eye(2) * 0.1, np.zeros(2)), 0.0, 1.0)
